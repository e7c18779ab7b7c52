"""The labelled data set: per tick, y from the confirmed labels.

y = 1 at the ticks whose period overlaps a confirmed slip's onset-offset; y = 0 inside items
confirmed as no slip (or the rest of a slip item), in audited normal windows and wherever the
detector saw nothing; ticks of unreviewed, unsure or disputed items are left out. The row of tick t
predicts y at t + lookahead from the history ending at t.

For event metrics (:mod:`prepare.train._events`) the data also holds *evaluation ticks*:
every tick of whole 20 s blocks, in tick order, with its own label and, where a row can be
made, its feature row. Blocks are taken at random up to a budget of feature values.

Rows are subsampled to a budget to bound memory and SVMSMOTE's time: positives to at most
40% of it, negatives near a slip (hard ones) at a higher rate than the rest; each kept row
carries the weight 1 / keep-rate of its stratum, so metrics computed with the weights
estimate the natural class balance of the whole data (test folds are never rebalanced).
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import json
from collections.abc import Sequence

import numpy as np
import sqlite_utils

from prepare.errors import Conflict
from prepare.features import FeatureSpec, channels, embed, history_intact, spec_geometry
from prepare.footcue import tick_cues
from prepare.ingest import StoredArrays, get_run, load_arrays
from prepare.review import confirmed_spans, item_states
from prepare.settings import Settings
from prepare.train._gate import GATE_MIN_NS, gate_spans, speed_flags

BLOCK_NS = 20_000_000_000  # time blocks of the grouped split (history is 3.6 s)
NEAR_NS = 2_000_000_000  # negatives this close to a slip are all kept
EVAL_VALUES = 100_000_000  # evaluation ticks x features (float32: 400 MB at most)


@dataclasses.dataclass
class EvalTicks:
    """Every tick of the evaluation blocks, sorted by (run, tick). ``X`` (N, F) float32 is
    NaN where no row can be made; ``target`` (N,) the label the row predicts (-1 unusable);
    ``label`` (N,) the tick's own label (1 slip, 0 no slip, -1 unknown)."""

    X: np.ndarray
    target: np.ndarray
    label: np.ndarray
    run: np.ndarray
    tick: np.ndarray
    block: np.ndarray

    @property
    def usable(self) -> np.ndarray:
        return (self.target >= 0) & ~np.isnan(self.X).any(axis=1)


@dataclasses.dataclass
class LabelledData:
    """Rows of the time-delay embedding. X (N, F) float32; y, weight, run, block (N,)."""

    X: np.ndarray
    y: np.ndarray
    weight: np.ndarray
    run: np.ndarray
    block: np.ndarray
    t_ns: np.ndarray
    sites: dict[int, str]
    snapshot: str
    counts: dict[str, float]  # row counts, and the keep rates
    eval: EvalTicks | None = None

    @property
    def site(self) -> np.ndarray:
        return np.array([self.sites.get(int(r), "") for r in self.run], dtype=object)


def tick_labels(
    t_ns: np.ndarray, items: list[dict], slips: Sequence[tuple[int, int]]
) -> np.ndarray:
    """(M,) int8 per tick: 1 slip, 0 no slip, -1 not usable (unreviewed, unsure, disputed).

    ``slips`` are the slip spans ``(onset_ns, offset_ns)``: each is y = 1, and it wins over
    a neighbouring item's no slip on the ticks they share.

    A tick stands for the raw samples of ``(t - clock, t]`` (the pooled foot cues read
    them), so it is a slip when that period overlaps the slip: every slip has a tick, even
    one of 30 ms between two ticks of the 60 ms clock."""
    y = np.zeros(len(t_ns), np.int8)
    clock = int(np.median(np.diff(t_ns))) if len(t_ns) > 1 else 0
    for it in items:
        lo, hi = np.searchsorted(t_ns, [it["start_ns"], it["end_ns"]])
        y[lo:hi] = 0 if it["verdict"] in ("slip", "no_slip") else -1
    for a, b in slips:
        lo, hi = np.searchsorted(t_ns, [a, b + clock])
        y[lo:hi] = 1
    return y


def label_snapshot(db: sqlite_utils.Database) -> str:
    """A hash of the label events in force: equal snapshots, equal labels."""
    ids = [r["id"] for r in db.query("SELECT id FROM current_labels ORDER BY id")]
    top = db.execute("SELECT COALESCE(MAX(id), 0) FROM label_events").fetchone()[0]
    return hashlib.sha256(json.dumps([ids, top]).encode()).hexdigest()[:16]


def model_sequence(
    a: StoredArrays, ticks: slice = slice(None)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A run's tick clock from its arrays (:func:`~prepare.ingest.load_arrays`): ticks (M,)
    ns, valid (M,) and the (M, 36) sequence with NaN rows where the clock falls in a gap, as
    :func:`prepare.features.channels` expects; ``ticks`` takes a part of the run (the arrays
    are memory-mapped: only that part is read)."""
    t, valid = np.asarray(a.tick_t_ns[ticks]), np.asarray(a.tick_valid[ticks], bool)
    return t, valid, np.where(valid[:, None], np.asarray(a.tick_values[ticks], float), np.nan)


def run_channels(
    spec: FeatureSpec, a: StoredArrays, ticks: slice = slice(None)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ticks (M,), valid (M,) and the spec's channels (M, C) of a run (or a part of it):
    :func:`model_sequence` plus, for a spec with foot cues, the cues pooled from the raw
    samples onto those ticks."""
    t, valid, seq = model_sequence(a, ticks)
    cues = None
    if spec.foot_cues:
        cues = tick_cues(
            spec_geometry(spec), a.raw_t_ns, a.raw_values, t, spec.clock_ns, spec.cue_version
        )
    return t, valid, channels(spec, seq, cues=cues)


def _run_rows(db, settings: Settings, run_id: int, spec: FeatureSpec, items, slips, gated):
    """A run's ticks, channels, targets, usable ticks and labels; with ``gated`` (a list),
    long slip spans narrowed, and the ticks that left out appended to it."""
    run = get_run(db, run_id)
    t, valid, chans = run_channels(spec, load_arrays(settings.data_dir, run))
    lab = tick_labels(t, items, slips)
    if gated is not None:
        lab, n = gate_spans(t, lab, slips, speed_flags(db, settings, run_id), spec.clock_ns)
        gated.append(n)
    target = np.full(len(t), -1, np.int8)
    n = spec.lookahead
    target[: len(t) - n] = np.where(valid[n:], lab[n:], -1)
    usable = history_intact(valid, spec.history) & (target >= 0)
    return run, t, chans, target, usable, lab


def _near(t: np.ndarray, y: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """(M,) bool: usable negatives within NEAR_NS of a usable positive tick."""
    pos_t = t[usable & (y == 1)]
    if not len(pos_t):
        return np.zeros(len(t), bool)
    j = np.searchsorted(pos_t, t)
    d_next = np.abs(pos_t[np.clip(j, 0, len(pos_t) - 1)] - t)
    d_prev = np.abs(t - pos_t[np.clip(j - 1, 0, len(pos_t) - 1)])
    return usable & (y == 0) & (np.minimum(d_next, d_prev) <= NEAR_NS)


def _rates(n_pos: int, n_near: int, n_far: int, max_rows: int) -> tuple[float, float, float]:
    """Keep rates of positives (at most 40% of the rows), near and far negatives (40% and
    60% of the room the positives leave)."""
    pos = min(1.0, 0.4 * max_rows / max(n_pos, 1))
    room = max_rows - pos * n_pos
    near = min(1.0, 0.4 * room / max(n_near, 1))
    far = min(1.0, (room - near * n_near) / max(n_far, 1))
    return max(near, 0.01), max(far, 0.01), pos


def _keep(y, usable, near, rates, rng) -> tuple[np.ndarray, np.ndarray]:
    """Ticks to keep and their weights (1 / keep rate of their stratum)."""
    far = usable & (y == 0) & ~near
    rate = np.where(near, rates[0], np.where(far, rates[1], rates[2]))
    keep = usable & (rng.random(len(y)) < rate)
    return np.flatnonzero(keep), (1.0 / rate)[keep]


def build(
    db: sqlite_utils.Database,
    settings: Settings,
    spec: FeatureSpec,
    *,
    max_rows: int = 20_000,
    rows_per_minute: int = 0,
    seed: int = 0,
    run_ids: list[int] | None = None,
    span_gate: bool = False,
    progress=None,
) -> LabelledData:
    """Rows of every detected run (or ``run_ids``) from the confirmed labels: at most
    ``max(max_rows, rows_per_minute x the usable minutes)`` of them. ``span_gate``: long
    slip spans narrowed to where detection's cue slid (:mod:`prepare.train._gate`)."""
    gated: list[int] = []  # per run, the slip ticks the gate left out
    per_run = _labelled_runs(db, settings, spec, run_ids, gated if span_gate else None)
    usable = sum(int(u.sum()) for *_, u, _ in per_run)
    positives = sum(int((u & (y == 1)).sum()) for *_, y, u, _ in per_run)
    if positives < 10:
        raise Conflict(
            f"{positives} confirmed slip ticks; training needs at least 10", positives=positives
        )
    near = [_near(t, y, u) for _, t, _, y, u, _ in per_run]
    n_near = sum(int(n.sum()) for n in near)
    minutes = usable * spec.clock_ns / 60e9
    budget = max(max_rows, int(rows_per_minute * minutes))
    rates = _rates(positives, n_near, usable - positives - n_near, budget)
    X, y, w, r, t, b, ev = _sample(spec, per_run, near, rates, seed, progress)
    good = ~np.isnan(X).any(axis=1)
    counts = {
        "rows": int(good.sum()),
        "row_budget": budget,
        "positive": int(y[good].sum()),
        "negative": int((y[good] == 0).sum()),
        "usable_minutes": round(minutes, 2),
        "usable_ticks": usable,
        "eval_ticks": int(ev.usable.sum()),
        "near_keep_rate": round(rates[0], 4),
        "far_keep_rate": round(rates[1], 4),
        "positive_keep_rate": round(rates[2], 4),
        # how slip spans became rows, for the card (prepare.train._gate)
        "span_gate_min_ms": GATE_MIN_NS // 1_000_000 if span_gate else 0,
        "span_ticks_gated": sum(gated),
    }
    sites = {run.id: run.site or "" for run, *_ in per_run}
    return LabelledData(
        X[good],
        y[good].astype(np.int8),
        w[good],
        r[good],
        b[good],
        t[good],
        sites,
        label_snapshot(db),
        counts,
        ev,
    )


def _labelled_runs(db, settings, spec, run_ids, gated: list[int] | None) -> list[tuple]:
    """Each run's ticks, channels and labels (:func:`_run_rows`), for every detected run or
    ``run_ids``."""
    states = item_states(db)
    items: dict[int, list] = collections.defaultdict(list)
    for i in states:
        items[i["run_id"]].append(i)
    spans = collections.defaultdict(list, confirmed_spans(db, states))  # one pass, not one a run
    runs = run_ids or sorted(items)
    if not runs:
        raise Conflict("no run has been through detection yet: nothing to train on")
    return [_run_rows(db, settings, r, spec, items[r], spans[r], gated) for r in runs]


def _sample(spec, per_run, near, rates, seed: int, progress) -> tuple:
    """The rows kept at ``rates``, pooled over the runs (X, y, weight, run, time, block), and
    the evaluation ticks: one seeded draw for the rows, another for the evaluation blocks."""
    rng = np.random.default_rng(seed)
    parts = []
    chosen = _eval_blocks(per_run, len(spec.columns), np.random.default_rng([seed, 17]))
    evals = []
    for k, ((run, t, chans, y, ok, lab), nr) in enumerate(zip(per_run, near)):
        ends, w = _keep(y, ok, nr, rates, rng)
        X = embed(spec, chans, ends)
        evals.append(_eval_ticks(spec, chans, run, t, y, ok, lab, chosen))
        parts.append(
            (
                X,
                y[ends],
                w,
                np.full(len(ends), run.id),
                t[ends],
                _block_of(run.id, t[ends], run.start_ns),
            )
        )
        if progress:
            progress((k + 1) / len(per_run), f"features of run {run.id}")
    pooled = tuple(np.concatenate(p) for p in zip(*parts))
    return (*pooled, EvalTicks(*(np.concatenate(p) for p in zip(*evals))))


def _block_of(run_id: int, t: np.ndarray, start_ns: int) -> np.ndarray:
    return run_id * 100_000 + (t - start_ns) // BLOCK_NS


def _eval_blocks(per_run, n_features: int, rng) -> set[int]:
    """Whole blocks with usable ticks, at random, up to EVAL_VALUES feature values."""
    sizes: dict[int, int] = {}
    for run, t, _, _, ok, _ in per_run:
        ids, n = np.unique(_block_of(run.id, t, run.start_ns)[ok], return_counts=True)
        sizes.update(zip(ids.tolist(), n.tolist()))
    budget, chosen = EVAL_VALUES // max(n_features, 1), set()
    for blk in rng.permutation(sorted(sizes)).tolist():
        if budget < sizes[blk]:
            break
        budget -= sizes[blk]
        chosen.add(blk)
    return chosen


def _eval_ticks(spec, chans, run, t, y, ok, lab, chosen: set[int]) -> tuple:
    block = _block_of(run.id, t, run.start_ns)
    idx = np.flatnonzero(np.isin(block, list(chosen)))
    X = np.full((len(idx), len(spec.columns)), np.nan, np.float32)
    X[ok[idx]] = embed(spec, chans, idx[ok[idx]])
    return (
        X,
        np.where(ok[idx], y[idx], -1).astype(np.int8),
        lab[idx].astype(np.int8),
        np.full(len(idx), run.id),
        idx.astype(np.int64),
        block[idx],
    )
