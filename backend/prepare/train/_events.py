"""Event-level metrics: which slips were caught, which alarms were false, how early.

Per-sample scores reward a model for the long middle of one slip and punish it for a
false alarm one tick wide as much as for one a second long; a lead asks about events.
All inputs are per tick, sorted by (run, tick), and cover every usable tick
of the runs they come from (not a subsample: events and alarms are runs of ticks):

* ``run`` (N,) run ids; ``tick`` (N,) the tick's index on its run's clock, so that two
  rows are neighbours when their ticks differ by one (a gap or an unusable tick splits);
* ``y`` (N,) the label *at the tick itself* (1 slip); ``p`` (N,) p_slip predicted at it.

Definitions (issue 17): a slip event is a run of slip ticks; an alarm a run of ticks with
p at or above the threshold. An event is caught when an alarm overlaps it or the
``lookahead`` ticks before it; an alarm that overlaps no event (with its look-ahead) is
false. Recall is caught events / events, precision alarms that catch an event / alarms.
A caught event's lead is its onset minus its first alarm tick (positive: warned early).

One refinement of those definitions: an alarm longer than ``ALARM_MAX_NS`` (1 s) counts as
one alarm per second begun. Without it a threshold low enough to keep p_slip above it for
minutes makes one alarm that "catches" every slip with precision 1 (a first benchmark picked
a threshold of 0.02 that way); a slip lasts tens of milliseconds, and the review window is
1 s. The share of walking time in alarm is reported too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

THRESHOLDS = np.round(np.arange(0.02, 0.99, 0.02), 2)  # the candidates a model's tau picks from
ALARM_MAX_NS = 1_000_000_000
LEAD_BINS_MS = (-1000, -500, -250, -120, 0, 120, 250, 500, 1000, 2000)


def segments(run: np.ndarray, tick: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(K, 3) int64: run, first tick, end tick (half-open) of each run of True rows that
    are neighbours on one run's clock."""
    idx = np.flatnonzero(mask)
    if not len(idx):
        return np.zeros((0, 3), np.int64)
    r, t = run[idx], tick[idx]
    new = np.ones(len(idx), bool)
    new[1:] = (r[1:] != r[:-1]) | (t[1:] != t[:-1] + 1)
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], len(idx)) - 1
    return np.column_stack([r[starts], t[starts], t[ends] + 1]).astype(np.int64)


def split_long(seg: np.ndarray, max_ticks: int) -> np.ndarray:
    """Segments longer than ``max_ticks`` cut into consecutive pieces of at most that."""
    if not len(seg) or (seg[:, 2] - seg[:, 1] <= max_ticks).all():
        return seg
    out: list[list[int]] = []
    for r, a, b in seg.tolist():
        out.extend([r, s, min(s + max_ticks, b)] for s in range(a, b, max_ticks))
    return np.asarray(out, np.int64)


def _match(
    events: np.ndarray, alarms: np.ndarray, lookahead: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per event: caught, first alarm tick in its reach (or -1); per alarm: catches one."""
    caught = np.zeros(len(events), bool)
    first = np.full(len(events), -1, np.int64)
    useful = np.zeros(len(alarms), bool)
    for run_id in np.unique(events[:, 0]) if len(events) else []:
        ev = np.flatnonzero(events[:, 0] == run_id)
        al = np.flatnonzero(alarms[:, 0] == run_id)
        if not len(al):
            continue
        a0, a1 = alarms[al, 1], alarms[al, 2]
        for e in ev:
            lo, hi = events[e, 1] - lookahead, events[e, 2]  # the event's reach
            hit = (a0 < hi) & (a1 > lo)
            if hit.any():
                caught[e], useful[al[hit]] = True, True
                first[e] = max(int(a0[hit].min()), int(lo))
    return caught, first, useful


def event_metrics(
    run: np.ndarray,
    tick: np.ndarray,
    y: np.ndarray,
    p: np.ndarray,
    *,
    threshold: float,
    lookahead: int = 0,
    clock_ns: int,
) -> dict[str, Any]:
    """Event precision, recall and F, lead times and false alarms per minute of walking
    (a minute of ticks with a prediction). Rows with NaN p are no alarm and no walking time;
    their slip ticks still make events (a slip the model could not see is missed)."""
    events = segments(run, tick, y == 1)
    high, alarms = _alarms(run, tick, p, threshold, clock_ns)
    caught, first, useful = _match(events, alarms, lookahead)
    counted = np.ones(len(alarms), bool)
    walking = np.isfinite(p)  # walking time: the ticks with a prediction
    return _scores(events, caught, first, useful, counted, high, walking, threshold, clock_ns)


def _alarms(run, tick, p, threshold: float, clock_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """Per row whether p is at or above ``threshold``, and the alarms: those rows' runs,
    cut at ``ALARM_MAX_NS``."""
    high = np.nan_to_num(p, nan=-1.0) >= threshold
    return high, split_long(segments(run, tick, high), max(1, ALARM_MAX_NS // clock_ns))


LONG_MS = 100  # events this long or longer are scored apart (what an annotator sees)


def long_event_metrics(
    run: np.ndarray,
    tick: np.ndarray,
    y: np.ndarray,
    p: np.ndarray,
    *,
    threshold: float,
    lookahead: int = 0,
    clock_ns: int,
    min_ms: float = LONG_MS,
) -> dict[str, Any]:
    """:func:`event_metrics` of the events of ``min_ms`` or more alone. The shorter events
    are left out of the scoring: their ticks are no walking time, and an alarm that
    overlaps only them counts neither way. What a replay shows is mostly the long slides;
    what a model misses is mostly the short ones, so both are said."""
    every = segments(run, tick, y == 1)
    long = (every[:, 2] - every[:, 1]) * clock_ns / 1e6 >= min_ms
    high, alarms = _alarms(run, tick, p, threshold, clock_ns)
    caught, first, useful = _match(every[long], alarms, lookahead)
    _, _, on_short = _match(every[~long], alarms, lookahead)
    walking = np.isfinite(p)
    for r, a, b in every[~long].tolist():
        walking &= ~((run == r) & (tick >= a) & (tick < b))
    out = _scores(
        every[long], caught, first, useful, useful | ~on_short, high, walking, threshold, clock_ns
    )
    return {**out, "min_event_ms": min_ms, "short_events_left_out": int((~long).sum())}


def _scores(events, caught, first, useful, counted, high, walking, threshold, clock_ns):
    """The event metrics' record: ``counted`` the alarms that count (caught or false)."""
    n_ev, n_al = len(events), int(counted.sum())
    rec = float(caught.mean()) if n_ev else 0.0
    prec = float(useful[counted].mean()) if n_al else 0.0
    f = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    lead = (events[caught, 1] - first[caught]) * clock_ns / 1e6
    minutes = int(walking.sum()) * clock_ns / 60e9
    false = int(n_al - useful[counted].sum())
    hist, _ = np.histogram(lead, bins=[-np.inf, *LEAD_BINS_MS, np.inf])
    return {
        "threshold": float(threshold),
        "events": n_ev,
        "caught": int(caught.sum()),
        "alarms": n_al,
        "false_alarms": false,
        "precision": prec,
        "recall": rec,
        "f": f,
        "false_alarms_per_min": false / minutes if minutes else 0.0,
        "median_lead_ms": float(np.median(lead)) if len(lead) else None,
        "lead_ms_histogram": {"edges_ms": list(LEAD_BINS_MS), "counts": hist.tolist()},
        "alarm_time_share": float(high[walking].mean()) if walking.any() else 0.0,
        "minutes": round(minutes, 3),
    }


def best_threshold(
    run: np.ndarray,
    tick: np.ndarray,
    y: np.ndarray,
    p: np.ndarray,
    *,
    lookahead: int,
    clock_ns: int,
) -> tuple[float, list[dict[str, float]]]:
    """The threshold of :data:`THRESHOLDS` with the highest event F (ties: the higher, so
    fewer alarms), and the event precision-recall curve over all of them."""
    curve = []
    for tau in THRESHOLDS:
        m = event_metrics(
            run, tick, y, p, threshold=float(tau), lookahead=lookahead, clock_ns=clock_ns
        )
        curve.append(
            {
                "threshold": float(tau),
                "precision": round(m["precision"], 4),
                "recall": round(m["recall"], 4),
                "f": round(m["f"], 4),
                "false_alarms_per_min": round(m["false_alarms_per_min"], 4),
            }
        )
    best = max(curve, key=lambda c: (c["f"], c["threshold"]))
    return best["threshold"], curve
