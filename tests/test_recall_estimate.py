"""The one estimator of detector recall (the dashboard's and the recall rule's): both sides
scaled to the whole run in slips, an interval with the uncertainty of both, checked against
the simulator's truth over many redrawn audits."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from prepare.review import StratumCounts, stratified_recall


def test_three_audit_windows_give_a_wide_interval_not_a_narrow_wrong_one():
    """The dashboard once said "3.2% (2.3-9.7%)" after 3 audits (2 with a slip) with most
    items not reviewed yet; the truth was 0.40. Scaled alike, both sides agree with it."""
    strata = [
        StratumCounts(units=120, reviewed=6, caught=9, missed=0, kind="anomaly"),
        StratumCounts(units=150, reviewed=3, caught=0, missed=2, kind="audit"),
    ]
    est = stratified_recall(strata)
    assert est.estimate == pytest.approx((9 * 20) / (9 * 20 + 2 * 50))
    assert est.lower < 0.40 < est.upper
    assert est.upper - est.lower > 0.4  # three windows cannot say more


@settings(max_examples=40, deadline=None)
@given(
    units=st.integers(1, 50),
    caught=st.integers(0, 40),
    windows=st.integers(1, 80),
    missed=st.integers(0, 40),
)
def test_everything_reviewed_is_the_exact_share(units, caught, windows, missed):
    est = stratified_recall(
        [
            StratumCounts(units, units, caught, 0, "anomaly"),
            StratumCounts(windows, windows, 0, missed, "audit"),
        ]
    )
    if caught + missed == 0:
        assert est.estimate is None
        return
    exact = caught / (caught + missed)
    assert est.estimate == pytest.approx(exact)
    assert est.lower == pytest.approx(exact) and est.upper == pytest.approx(exact)


def test_no_audit_slip_still_leaves_room_for_misses():
    est = stratified_recall(
        [StratumCounts(40, 40, 30, 0, "anomaly"), StratumCounts(200, 10, 0, 0, "audit")]
    )
    assert est.estimate == 1.0 and est.lower < 0.9


@pytest.mark.slow
def test_the_interval_covers_the_truth_over_redrawn_audits(labelled, labelled_template):
    """On the simulated ice walk detected strictly (so that slips lie outside the items too),
    200 audit draws at 10% of the normal windows and half the anomaly items, each reviewed
    by the truth file: the 95% interval holds the true share of slips in items in at least
    90% of the draws. The truth is over the slips the units can hold: audits sample whole
    windows, so a slip in a gap between items shorter than a window is in none; there are
    few here (12 of 186), and the bench reports the interval against every slip too."""
    from prepare.detect import detector_items, events, overlapping, score_arrays
    from prepare.ingest import get_run, load_arrays
    from prepare.review import normal_windows, sampled_strata
    from prepare.simulate import load_truth

    s, db = labelled
    run = get_run(db, 1)
    a = load_arrays(s.data_dir, run.sha256)
    signals, scores = score_arrays(a, "stance", run.model_clock_ns)
    items = detector_items(
        signals.t_ns,
        signals.valid,
        scores,
        "stance",
        start_ns=run.start_ns,
        end_ns=run.end_ns,
        threshold=0.35,
    )
    normal = normal_windows(run.start_ns, run.end_ns, items)
    truth = load_truth(labelled_template.parent / "spot_sim_ice_seed31.truth.npz")
    slips = events(truth["stamp_ns"], truth["slip"])
    in_item, in_window = overlapping(slips, items), overlapping(slips, normal)
    seen = (in_item >= 0) | (in_window >= 0)  # a slip in a gap shorter than a window: unseen
    true = float((in_item >= 0).sum() / seen.sum())
    assert 0.3 < true < 0.95 and seen.sum() > 60, (true, seen.sum())
    assert (~seen).sum() <= 0.08 * len(slips)  # out of every unit's reach: a few
    per_item = np.bincount(in_item[in_item >= 0], minlength=len(items))
    per_window = np.bincount(in_window[(in_item < 0) & (in_window >= 0)], minlength=len(normal))
    held = 0
    for seed in range(200):
        rng = np.random.default_rng(seed)
        audits = rng.choice(len(normal), max(1, round(0.1 * len(normal))), replace=False)
        reviewed = rng.choice(len(items), len(items) // 2, replace=False)
        est = stratified_recall(sampled_strata(per_item, reviewed, per_window, audits))
        held += est.lower <= true <= est.upper
    assert held >= 180, f"the interval held the truth ({true:.3f}) in {held} of 200 draws"
