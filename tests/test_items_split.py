"""Long merged regions become review items an annotator can finish (PREPARE_MAX_ITEM_S)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from prepare.detect import covered, flag, inside, merge_items

PERIOD = 60_000_000
MAX_NS = 3_000_000_000


@st.composite
def busy_run(draw):
    n = draw(st.integers(2, 600))
    t = np.arange(n, dtype=np.int64) * PERIOD
    scores = np.array(draw(st.lists(st.floats(0, 10), min_size=n, max_size=n)))
    return t, scores, draw(st.floats(0.01, 0.5))


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(run=busy_run())
def test_splitting_keeps_the_frames_and_cuts_only_between_flagged_runs(run):
    t, scores, c = run
    flags = flag(scores, np.ones(len(t), bool), contamination=c)
    end = int(t[-1]) + PERIOD
    whole = merge_items(t, flags, scores, start_ns=0, end_ns=end)
    split = merge_items(t, flags, scores, start_ns=0, end_ns=end, max_item_ns=MAX_NS)
    assert np.array_equal(inside(t, whole), inside(t, split))  # the same frames for review
    for (_, b1, _), (a2, _, _) in zip(split, split[1:]):
        assert b1 <= a2
    cuts = {b1 for (_, b1, _), (a2, _, _) in zip(split, split[1:]) if b1 == a2}
    for cut in cuts:
        k = int(np.searchsorted(t, cut))
        assert t[k] == cut and not flags[k]  # never inside a flagged run
        assert flags[:k].any() and flags[k:].any()  # flags on both sides
    for a, b, s in split:
        lo, hi = np.searchsorted(t, [a, b])
        between = ~flags[lo:hi]
        flagged = np.flatnonzero(flags[lo:hi])
        if b - a > MAX_NS and flagged.size >= 2:
            # still long only when no unflagged tick lies between its flagged ticks
            assert not between[flagged[0] + 1 : flagged[-1]].any()
        assert s == scores[lo:hi].max(initial=0.0)


def test_a_long_region_is_cut_at_its_quietest_tick():
    t = np.arange(0, 10_000_000_000, 100_000_000, dtype=np.int64)  # 10 s at 10 Hz
    flags = np.zeros(len(t), bool)
    flags[[10, 15, 20, 25, 30, 35, 40, 45]] = True  # flags every 0.5 s from 1 s to 4.5 s
    scores = np.ones(len(t))
    scores[32] = 0.1  # the quietest tick between two flags
    items = merge_items(
        t, flags, scores, start_ns=0, end_ns=10_000_000_000, max_item_ns=3_000_000_000
    )
    assert [(a, b) for a, b, _ in items] == [
        (500_000_000, 3_200_000_000),
        (3_200_000_000, 5_000_000_000),
    ]


def test_a_flagged_run_longer_than_the_cap_stays_whole():
    t = np.arange(0, 10_000_000_000, 100_000_000, dtype=np.int64)
    flags = np.zeros(len(t), bool)
    flags[10:50] = True  # 4 s of consecutive flags
    items = merge_items(
        t, flags, np.ones(len(t)), start_ns=0, end_ns=10_000_000_000, max_item_ns=3_000_000_000
    )
    assert len(items) == 1 and items[0][1] - items[0][0] > 3_000_000_000


@settings(max_examples=200, deadline=None)
@given(
    run=busy_run(),
    spans=st.lists(
        st.tuples(st.integers(0, 40_000_000_000), st.integers(0, 2_000_000_000)), max_size=30
    ),
)
@pytest.mark.slow
def test_an_event_is_covered_when_it_overlaps_an_item(run, spans):
    t, scores, c = run
    items = merge_items(
        t,
        flag(scores, np.ones(len(t), bool), contamination=c),
        scores,
        start_ns=0,
        end_ns=int(t[-1]) + PERIOD,
    )
    events = [(a, a + d) for a, d in spans]
    brute = [any(a <= last and b > first for a, b, _ in items) for first, last in events]
    assert covered(events, items).tolist() == brute
