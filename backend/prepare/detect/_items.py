"""From per-tick scores to review items: flag, centre a window on each flag, merge.

Times are int64 ns on the log's clock; every range is half-open ``[start, end)``.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

import numpy as np

from prepare.detect._scorers import PEAKED
from prepare.errors import BadRequest

WINDOW_NS = 1_000_000_000  # the paper's contingency window: 1 s centred on each flag
MAX_CONTAMINATION = 0.5  # over half the ticks flagged is no anomaly detection


def check_operating_point(contamination: float | None, threshold: float | None) -> None:
    """The one check of a detection's operating point, wherever it comes from (API, CLI,
    job): a contamination in [0, MAX_CONTAMINATION] or a score threshold, not both."""
    if contamination is not None and threshold is not None:
        raise BadRequest(
            "give a contamination or a threshold, not both",
            contamination=contamination,
            threshold=threshold,
        )
    if contamination is not None and not 0.0 <= contamination <= MAX_CONTAMINATION:
        raise BadRequest(
            f"contamination must be in [0, {MAX_CONTAMINATION}], got {contamination}",
            contamination=contamination,
        )


def flag(
    scores: np.ndarray,
    valid: np.ndarray,
    *,
    contamination: float | None = None,
    threshold: float | None = None,
) -> np.ndarray:
    """Which ticks are anomalous: the top ``contamination`` share of valid ticks, or those
    scoring above ``threshold`` (exactly one of the two)."""
    check_operating_point(contamination, threshold)
    if contamination is None and threshold is None:
        raise BadRequest("give exactly one of contamination and threshold")
    if contamination is not None:
        n = int(round(contamination * int(valid.sum())))
        if n == 0:
            return np.zeros(len(scores), bool)
        threshold = float(np.sort(scores[valid])[-n])
    return valid & (scores >= threshold)


def peaks(
    t_ns: np.ndarray, scores: np.ndarray, flags: np.ndarray, radius_ns: int = WINDOW_NS // 2
) -> np.ndarray:
    """The candidates among ``flags`` (M,) bool: one per local maximum of the score, highest
    first, each dropped when a kept one lies within ``radius_ns`` (non-maximum suppression).

    A box sum ranks stretches by their total and hands a long slide the whole budget; a peak
    is one event. With the default radius, half the review window, every flagged local maximum
    lies inside the window of a kept candidate at least as high: keeping only the peaks of a
    threshold's flags covers every peak above it, with far fewer candidates than flagged ticks.
    """
    s = np.where(flags, scores, -np.inf)
    left = np.concatenate([[-np.inf], s[:-1]])
    right = np.concatenate([s[1:], [-np.inf]])
    idx = np.flatnonzero(flags & (s >= left) & (s > right))  # a plateau: its last tick
    kept: list[int] = []  # sorted times of kept candidates
    out = np.zeros(len(scores), bool)
    for i in idx[np.argsort(-s[idx], kind="stable")].tolist():
        t = int(t_ns[i])
        k = bisect.bisect_left(kept, t)
        near = (k < len(kept) and kept[k] - t <= radius_ns) or (k and t - kept[k - 1] <= radius_ns)
        if not near:
            kept.insert(k, t)
            out[i] = True
    return out


def merge_items(
    t_ns: np.ndarray,
    flags: np.ndarray,
    scores: np.ndarray,
    *,
    start_ns: int,
    end_ns: int,
    window_ns: int = WINDOW_NS,
    max_item_ns: int | None = None,
) -> list[tuple[int, int, float]]:
    """Review items ``(start_ns, end_ns, max score)``: the 1 s windows of the flags merged,
    sorted, disjoint, inside the run.

    With ``max_item_ns``, a merged region longer than that is split into consecutive items
    (:func:`split_long`); the ticks covered stay the same.
    """
    centres = t_ns[flags]
    if centres.size == 0:
        return []
    lo = np.maximum(centres - window_ns // 2, start_ns)
    hi = np.minimum(centres + window_ns // 2, end_ns)
    # centres are sorted, so a window starts a new item when it begins after every earlier end
    reach = np.maximum.accumulate(hi)
    new = np.concatenate([[True], lo[1:] > reach[:-1]])
    first = np.flatnonzero(new)
    starts = lo[first]
    ends = np.maximum.reduceat(hi, first)
    if max_item_ns is not None:
        parts = [
            p
            for a, b in zip(starts.tolist(), ends.tolist())
            for p in split_long(t_ns, flags, scores, a, b, max_item_ns)
        ]
        starts = np.array([a for a, _ in parts], np.int64)
        ends = np.array([b for _, b in parts], np.int64)
    a = np.searchsorted(t_ns, starts)
    b = np.searchsorted(t_ns, ends)
    padded = np.concatenate([scores, [0.0]])
    bounds = np.minimum(np.column_stack([a, b]).ravel(), len(scores))  # a0 b0 a1 b1 ...
    best = np.where(b > a, np.maximum.reduceat(padded, bounds)[::2], 0.0)
    return list(zip(starts.tolist(), ends.tolist(), best.astype(float).tolist()))


def split_long(
    t_ns: np.ndarray, flags: np.ndarray, scores: np.ndarray, start: int, end: int, max_ns: int
) -> list[tuple[int, int]]:
    """``[start, end)`` cut into consecutive ranges of at most ``max_ns`` where it can be.

    Each cut is at the lowest-scoring unflagged tick between two flagged ticks, never inside
    a run of flagged ticks; a flagged run longer than ``max_ns`` stays whole.
    """
    if end - start <= max_ns:
        return [(start, end)]
    lo, hi = np.searchsorted(t_ns, [start, end])
    flagged = np.flatnonzero(flags[lo:hi])
    if flagged.size < 2:
        return [(start, end)]
    between = np.arange(flagged[0] + 1, flagged[-1])
    between = between[~flags[lo + between]]
    if between.size == 0:
        return [(start, end)]
    cut = int(t_ns[lo + between[np.argmin(scores[lo + between])]])
    return split_long(t_ns, flags, scores, start, cut, max_ns) + split_long(
        t_ns, flags, scores, cut, end, max_ns
    )


def candidates(
    t_ns: np.ndarray,
    valid: np.ndarray,
    scores: np.ndarray,
    detector: str,
    *,
    contamination: float | None = None,
    threshold: float | None = None,
) -> np.ndarray:
    """The ticks items are centred on: flagged by the operating point, and for a detector of
    :data:`~prepare.detect._scorers.PEAKED` only the peaks among them."""
    flags = flag(scores, valid, contamination=contamination, threshold=threshold)
    return peaks(t_ns, scores, flags) if detector in PEAKED else flags


def detector_items(
    t_ns: np.ndarray,
    valid: np.ndarray,
    scores: np.ndarray,
    detector: str,
    *,
    start_ns: int,
    end_ns: int,
    max_item_ns: int | None = None,
    contamination: float | None = None,
    threshold: float | None = None,
) -> list[tuple[int, int, float]]:
    """The review items ``detector``'s scores make at one operating point: the one path of
    detection, its trade-off curve, the evaluation and the benches."""
    centres = candidates(
        t_ns, valid, scores, detector, contamination=contamination, threshold=threshold
    )
    return merge_items(
        t_ns, centres, scores, start_ns=start_ns, end_ns=end_ns, max_item_ns=max_item_ns
    )


def inside(t_ns: np.ndarray, ranges: Sequence[tuple] | np.ndarray) -> np.ndarray:
    """Which times fall inside any of the sorted, disjoint half-open ranges (tuples that
    start with ``(start_ns, end_ns)``)."""
    if len(ranges) == 0:
        return np.zeros(len(t_ns), bool)
    r = np.asarray([(a, b) for a, b, *_ in ranges], np.int64)
    k = np.searchsorted(r[:, 0], t_ns, side="right") - 1
    return (k >= 0) & (t_ns < r[np.clip(k, 0, None), 1])


def effort_reduction(t_ns: np.ndarray, ranges) -> float:
    """Share of ticks outside every review item, in [0, 1]."""
    if len(t_ns) == 0:
        return 1.0
    return float(1.0 - inside(t_ns, ranges).mean())


def events(t_ns: np.ndarray, flags: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True as ``[first, last]`` stamp pairs (for ground-truth slip events)."""
    padded = np.concatenate([[False], flags.astype(bool), [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(t_ns[a]), int(t_ns[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


def covered(slip_events: list[tuple[int, int]], ranges) -> np.ndarray:
    """Which slip events ``[first, last]`` (stamps, both ends in the event) overlap a review
    item ``[start, end)``: the annotator sees at least part of each of those."""
    if not slip_events:
        return np.zeros(0, bool)
    if len(ranges) == 0:
        return np.zeros(len(slip_events), bool)
    r = np.asarray([(a, b) for a, b, *_ in ranges], np.int64)
    ev = np.asarray(slip_events, np.int64)
    # the last item starting at or before the event's end is the only one that can overlap it
    k = np.searchsorted(r[:, 0], ev[:, 1], side="right") - 1
    return (k >= 0) & (r[np.clip(k, 0, None), 1] > ev[:, 0])


def overlapping(slip_events: list[tuple[int, int]], ranges) -> np.ndarray:
    """For each slip event ``[first, last]``, the index of the first of the sorted, disjoint
    ranges ``[start, end)`` it overlaps, or -1 (M,) int."""
    if not slip_events or len(ranges) == 0:
        return np.full(len(slip_events), -1, np.int64)
    r = np.asarray([(a, b) for a, b, *_ in ranges], np.int64)
    ev = np.asarray(slip_events, np.int64)
    k = np.searchsorted(r[:, 1], ev[:, 0], side="right")  # first range ending after the start
    ok = (k < len(r)) & (r[np.clip(k, 0, len(r) - 1), 0] <= ev[:, 1])
    return np.where(ok, k, -1)


def coverage(slip_events: list[tuple[int, int]], ranges) -> float:
    """Share of slip events that overlap a review item (1.0 when there are none)."""
    if not slip_events:
        return 1.0
    return float(covered(slip_events, ranges).mean())


windows = merge_items
"""The name :func:`merge_items` had before items were called items everywhere (kept public)."""
