"""Detection: windows and their invariants, detectors, re-detection keeping labels."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from prepare.detect import (
    DETECTORS,
    detect_run,
    effort_reduction,
    flag,
    get_detection,
    inside,
    merge_items,
    windows,
)
from prepare.errors import BadRequest
from prepare.ingest import ingest_file
from prepare.jobs import detect_and_queue
from prepare.review import LabelIn, current_labels, item_states, submit


@st.composite
def scored_run(draw):
    n = draw(st.integers(2, 400))
    period = 60_000_000
    start = draw(st.integers(0, 10**12))
    t = start + np.arange(n, dtype=np.int64) * period
    scores = np.array(draw(st.lists(st.floats(0, 10), min_size=n, max_size=n)))
    valid = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    return t, scores, valid, start, int(t[-1]) + 1


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(run=scored_run(), c=st.floats(0, 0.5))
def test_items_are_inside_the_run_sorted_and_disjoint(run, c):
    t, scores, valid, start, end = run
    flags = flag(scores, valid, contamination=c)
    assert not (flags & ~valid).any()
    items = merge_items(t, flags, scores, start_ns=start, end_ns=end)
    for a, b, s in items:
        assert start <= a < b <= end
        assert s == scores[(t >= a) & (t < b)].max(initial=0.0)
    for (_, b1, _), (a2, _, _) in zip(items, items[1:]):
        assert b1 < a2
    er = effort_reduction(t, items)
    assert 0.0 <= er <= 1.0
    assert np.all(inside(t[flags], items))  # every flagged sample is in an item
    if not flags.any():
        assert items == [] and er == 1.0


def test_contamination_flags_that_share_of_valid_samples():
    scores = np.arange(100.0)
    flags = flag(scores, np.ones(100, bool), contamination=0.05)
    assert flags.sum() == 5 and flags[-5:].all()


def test_threshold_and_contamination_are_exclusive():
    with pytest.raises(ValueError, match="not both"):
        flag(np.zeros(3), np.ones(3, bool), contamination=0.1, threshold=1.0)
    with pytest.raises(ValueError, match="exactly one"):
        flag(np.zeros(3), np.ones(3, bool))
    with pytest.raises(BadRequest, match=r"contamination must be in \[0, 0.5\], got 0.7"):
        flag(np.zeros(3), np.ones(3, bool), contamination=0.7)


def test_items_are_one_second_windows_centred_and_merged():
    t = np.arange(0, 10_000_000_000, 100_000_000, dtype=np.int64)
    flags = np.zeros(len(t), bool)
    flags[[20, 25, 80]] = True  # 2.0 s and 2.5 s merge; 8.0 s alone
    items = merge_items(t, flags, np.ones(len(t)), start_ns=0, end_ns=10_000_000_000)
    assert [(a, b) for a, b, _ in items] == [
        (1_500_000_000, 3_000_000_000),
        (7_500_000_000, 8_500_000_000),
    ]
    assert windows is merge_items  # the name of before, kept public


@pytest.fixture
def sim_run(db, settings, tmp_path_factory):
    from prepare.simulate import simulate

    res = simulate(minutes=1, seed=4, out_dir=tmp_path_factory.mktemp("det"), jobs=1)
    return ingest_file(db, settings, res.mcap).run


@pytest.mark.slow
@pytest.mark.parametrize("detector", sorted(DETECTORS))
def test_each_detector_makes_items(db, settings, sim_run, detector):
    det = detect_run(db, settings, sim_run.id, detector=detector, contamination=0.03)
    assert det.detector == detector and len(det.items) > 0
    assert 0.5 < det.effort_reduction < 1.0
    assert (
        det.params["tradeoff"][0]["effort_reduction"]
        >= det.params["tradeoff"][-1]["effort_reduction"]
    )
    at_own = next(p for p in det.params["tradeoff"] if p["contamination"] == 0.03)
    assert at_own["items"] == len(det.items)  # the curve splits items as stored
    assert at_own["effort_reduction"] == pytest.approx(det.effort_reduction)
    assert get_detection(db, sim_run.id).id == det.id


@pytest.mark.slow
def test_a_label_survives_redetection(db, settings, sim_run):
    first = detect_and_queue(db, settings, sim_run.id, contamination=0.03)
    item = next(i for i in item_states(db) if i["kind"] == "anomaly")
    submit(db, LabelIn(verdict="slip", item_id=item["id"]), annotator="ann")
    second = detect_and_queue(db, settings, sim_run.id, detector="paper", contamination=0.05)
    assert second["detection_id"] != first["detection_id"]
    assert len(current_labels(db)) == 1
    now = item_states(db)
    assert all(i["detection_id"] == second["detection_id"] for i in now if i["kind"] == "anomaly")
    # the blind audits of the first detection stay, with the share they were drawn with
    audits = [i for i in now if i["kind"] == "audit"]
    assert audits and all(i["detection_id"] == first["detection_id"] for i in audits)
    assert all(i["sample_share"] == settings.audit_share for i in audits)
    assert second["audits"] == 0 and second["audits_kept"] == len(audits)
    overlapping = [
        i for i in now if i["start_ns"] < item["end_ns"] and i["end_ns"] > item["start_ns"]
    ]
    assert overlapping and all(i["reviewed"] or i["needs_labels"] == 2 for i in overlapping)
