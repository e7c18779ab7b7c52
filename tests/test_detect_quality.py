"""On the simulator's ground truth: the default detector covers at least as many slip events
as the paper's isolation forest, at no lower effort reduction."""

import pytest

from prepare.detect import DEFAULT_DETECTOR, events, score_arrays
from prepare.detect._evaluate import curve, matched
from prepare.ingest import ingest_file, load_arrays
from prepare.simulate import load_truth, simulate

GRID = [0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1, 0.12, 0.15, 0.2]
LOGS = [(21, "mixed"), (25, "mixed"), (23, "ice"), (26, "mud")]
PAPER_CONTAMINATION = 0.05


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("quality")
    return [simulate(minutes=2, seed=seed, out_dir=folder, terrain=terrain, jobs=2)
            for seed, terrain in LOGS]


def test_default_covers_at_least_the_papers_slips_at_no_lower_effort(db, settings, logs):
    paper_hits = default_hits = total = 0
    report = []
    for log in logs:
        run = ingest_file(db, settings, log.mcap).run
        arrays = load_arrays(settings.data_dir, run.sha256)
        truth = load_truth(log.truth)
        slips = events(truth["stamp_ns"], truth["slip"])
        common = dict(start_ns=run.start_ns, end_ns=run.end_ns)
        sig, paper_scores = score_arrays(arrays, "paper", run.model_clock_ns)
        paper = curve(sig, paper_scores, slips, grid=[PAPER_CONTAMINATION], **common)[0]
        _, ours = score_arrays(arrays, DEFAULT_DETECTOR, run.model_clock_ns)
        best = matched(curve(sig, ours, slips, grid=GRID, **common), paper["effort_reduction"])
        assert best["effort_reduction"] >= paper["effort_reduction"]
        paper_hits += round(paper["coverage"] * len(slips))
        default_hits += round(best["coverage"] * len(slips))
        total += len(slips)
        report.append((log.mcap.name, len(slips), paper, best))
    print("\n".join(f"{n}: {k} slips; paper ER {p['effort_reduction']:.2f} cov {p['coverage']:.2f};"
                    f" default ER {b['effort_reduction']:.2f} cov {b['coverage']:.2f}"
                    for n, k, p, b in report))
    assert total > 40
    assert default_hits >= paper_hits, report
