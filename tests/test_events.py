"""Event-level metrics: slips caught, alarms false, lead times, the threshold by event F."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from prepare.train._events import best_threshold, event_metrics, segments

CLOCK = 60_000_000


def timeline(n, slips, alarms, run=1):
    y, p = np.zeros(n, int), np.zeros(n)
    for a, b in slips:
        y[a:b] = 1
    for a, b in alarms:
        p[a:b] = 0.9
    return np.full(n, run), np.arange(n), y, p


def test_segments_split_at_gaps_and_runs():
    run = np.array([1, 1, 1, 1, 2, 2])
    tick = np.array([0, 1, 3, 4, 5, 6])
    seg = segments(run, tick, np.ones(6, bool))
    assert seg.tolist() == [[1, 0, 2], [1, 3, 5], [2, 5, 7]]


def test_caught_false_and_lead():
    run, tick, y, p = timeline(
        100, slips=[(10, 12), (50, 53), (80, 81)], alarms=[(11, 13), (30, 32), (47, 48)]
    )
    m = event_metrics(run, tick, y, p, threshold=0.5, lookahead=0, clock_ns=CLOCK)
    assert (m["events"], m["caught"], m["alarms"], m["false_alarms"]) == (3, 1, 3, 2)
    assert m["recall"] == 1 / 3 and m["precision"] == 1 / 3
    assert m["median_lead_ms"] == -60.0  # one tick after the onset
    assert m["false_alarms_per_min"] == 2 / (100 * CLOCK / 60e9)
    ahead = event_metrics(run, tick, y, p, threshold=0.5, lookahead=3, clock_ns=CLOCK)
    assert ahead["caught"] == 2 and ahead["false_alarms"] == 1  # 47 is within 3 ticks of 50
    assert ahead["median_lead_ms"] == np.median([-60.0, 180.0])  # 180: warned 3 ticks early


def test_nan_predictions_raise_no_alarm():
    run, tick, y, p = timeline(20, slips=[(5, 7)], alarms=[(5, 7)])
    p[5:7] = np.nan
    m = event_metrics(run, tick, y, p, threshold=0.5, clock_ns=CLOCK)
    assert m["alarms"] == 0 and m["recall"] == 0 and m["f"] == 0


def test_best_threshold_maximises_event_f():
    rng = np.random.default_rng(4)
    run, tick, y, _ = timeline(400, slips=[(40, 43), (120, 122), (300, 304)], alarms=[])
    p = np.clip(0.3 * y + rng.random(400) * 0.5, 0, 1)
    tau, curve = best_threshold(run, tick, y, p, lookahead=0, clock_ns=CLOCK)
    best = event_metrics(run, tick, y, p, threshold=tau, clock_ns=CLOCK)["f"]
    assert all(c["f"] <= round(best, 4) for c in curve) and best > 0.5


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.booleans(), min_size=5, max_size=80),
    st.lists(st.booleans(), min_size=5, max_size=80),
)
def test_counts_are_consistent(slip, alarm):
    n = min(len(slip), len(alarm))
    y, p = np.array(slip[:n], int), np.array(alarm[:n], float)
    m = event_metrics(np.ones(n, int), np.arange(n), y, p, threshold=0.5, clock_ns=CLOCK)
    assert m["caught"] <= m["events"] and m["false_alarms"] <= m["alarms"]
    assert m["events"] == len(segments(np.ones(n), np.arange(n), y == 1))
    # an alarm on every slip tick catches every event, and alarms only there are all true
    exact = event_metrics(
        np.ones(n, int), np.arange(n), y, y.astype(float), threshold=0.5, clock_ns=CLOCK
    )
    assert exact["recall"] == (1.0 if m["events"] else 0.0) and exact["false_alarms"] == 0


def test_a_long_alarm_counts_once_per_second():
    run, tick, y, p = timeline(1000, slips=[(100, 102), (600, 603)], alarms=[(0, 1000)])
    m = event_metrics(run, tick, y, p, threshold=0.5, clock_ns=CLOCK)  # 60 s of alarm
    per_s = 1_000_000_000 // CLOCK  # 16 ticks
    assert m["alarms"] == -(-1000 // per_s) and m["recall"] == 1.0
    assert m["precision"] == 2 / m["alarms"] and m["alarm_time_share"] == 1.0


def test_ticks_without_a_prediction_are_no_walking_time():
    run, tick, y, p = timeline(200, slips=[(50, 52)], alarms=[(150, 152)])
    p[:100] = np.nan  # the history was not full yet
    m = event_metrics(run, tick, y, p, threshold=0.5, clock_ns=CLOCK)
    assert m["minutes"] == round(100 * CLOCK / 60e9, 3) and m["alarm_time_share"] == 2 / 100
    assert m["events"] == 1 and m["caught"] == 0  # a slip it could not see: missed


def test_long_slides_are_scored_apart_the_short_ones_counting_neither_way():
    """Issue 44 item 3: a 60 ms slide (one tick) caught by its own alarm, a 240 ms one
    caught, and a false alarm. All events: 2 of 2 caught, 2 of 3 alarms useful. Events of
    100 ms or more: the short slide and the alarm on it alone are left out: 1 of 1, 1 of 2."""
    from prepare.train._events import event_metrics, long_event_metrics

    run, tick = np.ones(100, np.int64), np.arange(100)
    y = np.zeros(100, int)
    y[10] = 1
    y[50:54] = 1
    p = np.zeros(100)
    p[[10, 50, 80]] = 0.9
    every = event_metrics(run, tick, y, p, threshold=0.5, clock_ns=60_000_000)
    long = long_event_metrics(run, tick, y, p, threshold=0.5, clock_ns=60_000_000)
    assert (every["events"], every["caught"], every["alarms"]) == (2, 2, 3)
    assert (long["events"], long["caught"], long["alarms"], long["false_alarms"]) == (1, 1, 2, 1)
    assert long["precision"] == 0.5 and long["recall"] == 1.0 and long["short_events_left_out"] == 1
    assert long["minutes"] == round(99 * 0.06 / 60, 3)  # the short slide's tick is no walking
