"""On the simulator's ground truth with realistic sensors: the default detector covers more
slip events than the paper's isolation forest, at no lower effort reduction, on a log with
noisy odometry and on one with none. (bench/detect.py measures this on 60 held-out minutes;
these two short logs only guard against regressions.)"""

import dataclasses

import pytest

from prepare.detect import DEFAULT_DETECTOR, events, score_arrays
from prepare.detect._evaluate import curve, matched
from prepare.ingest import ingest_file, load_arrays
from prepare.simulate import load_truth, simulate

GRID = [
    0.002,
    0.004,
    0.006,
    0.008,
    0.01,
    0.015,
    0.02,
    0.03,
    0.04,
    0.05,
    0.06,
    0.08,
    0.1,
    0.12,
    0.15,
    0.2,
]
EFFORTS = (0.7, 0.8, 0.85)  # effort reductions at which both are compared


@pytest.fixture(scope="module", params=["noisy", "none"])
def log(request, tmp_path_factory):
    return simulate(
        minutes=3,
        seed=21,
        out_dir=tmp_path_factory.mktemp(request.param),
        jobs=2,
        odometry=request.param,
    )


@pytest.mark.slow
def test_default_beats_the_paper_at_no_lower_effort(db, settings, log):
    run = ingest_file(db, settings, log.mcap).run
    arrays = load_arrays(settings.data_dir, run.sha256)
    truth = load_truth(log.truth)
    slips = events(truth["stamp_ns"], truth["slip"])
    common = dict(start_ns=run.start_ns, end_ns=run.end_ns)
    sig, paper_scores = score_arrays(arrays, "paper", run.model_clock_ns)
    _, ours = score_arrays(arrays, DEFAULT_DETECTOR, run.model_clock_ns)
    paper = curve(sig, paper_scores, slips, grid=GRID, **common)
    default = curve(sig, ours, slips, grid=GRID, detector=DEFAULT_DETECTOR, **common)
    pairs = [(matched(paper, e), matched(default, e)) for e in EFFORTS]
    print(
        f"{log.sensors.odometry}: {len(slips)} slips; coverage paper/default at ER "
        + ", ".join(
            f">={e}: {p['coverage']:.2f}/{d['coverage']:.2f}" for e, (p, d) in zip(EFFORTS, pairs)
        )
    )
    assert len(slips) >= 15
    assert all(d["coverage"] >= p["coverage"] for p, d in pairs)
    assert any(d["coverage"] > p["coverage"] for p, d in pairs)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo's 4.5-minute part (seed 1, drawn without odometry; an IMU since issue 41)."""
    from prepare.jobs import DEMO_PARTS

    minutes, seed = DEMO_PARTS[1]
    return simulate(minutes=minutes, seed=seed, out_dir=tmp_path_factory.mktemp("demo"), jobs=2)


def _demo_figures(db, settings, demo, budget: float) -> tuple[int, float, float]:
    from prepare.detect import covered, detect_run

    run = ingest_file(db, settings, demo.mcap).run
    truth = load_truth(demo.truth)
    slips = events(truth["stamp_ns"], truth["slip"])
    det = detect_run(db, dataclasses.replace(settings, min_effort_reduction=budget), run.id)
    share = float(covered(slips, det.spans).mean())
    print(
        f"demo part 2, budget {budget}: {len(slips)} slips, {share:.3f} in items, ER "
        f"{det.effort_reduction:.3f}, {len(det.held)} held, {det.params['cue']['reference']}"
    )
    assert truth["meta"]["sensors"]["odometry"] == "none" and len(slips) >= 60
    assert det.params["cue"]["reference"].startswith("imu gyro")
    return len(slips), share, det.effort_reduction


@pytest.mark.slow
def test_the_demos_default_items_against_its_truth(db, settings, demo):
    """What a newcomer's first run gets, against its truth file. Measured 2026-12-24 (second
    session): against the IMU's whole motion (gyro and accelerometer) the items hold all of
    its 75 slips at effort reduction 0.24 without the review budget (87% at 0.21 against the
    gyro alone); the default budget (0.6) keeps ER 0.60 and 89% of the slips (71% before).
    The floors guard those."""
    _n, share, er = _demo_figures(db, settings, demo, 0.0)
    assert share >= 0.95 and er >= 0.2
    _n, share, er = _demo_figures(db, settings, demo, settings.min_effort_reduction)
    assert er >= 0.60 and share >= 0.85


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="issue 41's demo target (0.90 of slips at ER 0.60 or more) is not met: 0.893 (67 of "
    "75) at 0.601 with the default budget, one slip short; the demo never stands, so the "
    "gyro's bias is not estimated (bench/README.md)",
)
def test_the_demos_target(db, settings, demo):
    _n, share, er = _demo_figures(db, settings, demo, settings.min_effort_reduction)
    assert share >= 0.90 and er >= 0.60
