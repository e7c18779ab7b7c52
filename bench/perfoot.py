"""Issue 29 item 2: one slip model shared by the four feet, against the default's robot model.

The same logs as ``bench/train.py`` (its cached data set in bench/out/train-bench: 222
training minutes of both controllers, 50 unseen minutes), labelled from the truth files, the
same features (the fast preset's spec: 12 log-spaced lags of the 36 joint signals, the four
departure speeds and the 12 pooled contact-point cues) and the same model (the fast preset's
boosting, its one grid point), so that only the row layout differs:

* ``robot``: one row per tick, y = any foot slips (what the default trains);
* ``per foot``: one row per foot and tick, that foot's channels first, then its lateral,
  fore-aft and diagonal neighbours', mirrored left to right for the right legs (hip x
  position, velocity and effort change sign; hip y, knee, speeds and loads do not), with a
  front/hind input; y = that foot slips. The robot's p_slip is the highest over its feet.
  The row budget is the robot model's (100 rows per labelled minute), in foot-rows, and once
  more at 4x (as many ticks as the robot model sees, four feet each).

Judged as issue 29 asks, by the grouped out-of-fold (5 folds of whole runs) event F at the
robot level, at each layout's own best threshold; the unseen figures at that threshold are
printed beside it. Truth labels name their feet; real spans with no legs would need the
"foot whose contact-point speed peaks" rule, which is not built unless this layout wins.

Run: ``.venv/bin/python bench/perfoot.py [robot] [foot] [foot4] [robot4]`` (after
``bench/train.py`` has built its data set; default: all four).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault(
    "MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" / "menagerie")
)
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
N_CHANNELS = 52  # 36 signals, 4 departures, 12 cues (the fast spec's channel order)


def leg_channels(leg: int) -> list[int]:
    """A leg's channels in the fast spec: 3 positions, 3 velocities, 3 efforts, its
    departure, then slide max, slide mean and load max."""
    j = [3 * leg + p for p in range(3)]
    return [
        *j,
        *(12 + x for x in j),
        *(24 + x for x in j),
        36 + leg,
        *(40 + 4 * c + leg for c in range(3)),
    ]


def foot_view(foot: int) -> tuple[np.ndarray, np.ndarray]:
    """(channel index, sign) of foot ``foot``'s view: itself, lateral (k^1), fore-aft (k^2)
    and diagonal (k^3) neighbours; the right legs mirrored (hip x flips sign)."""
    idx, sign = [], []
    mirror = foot % 2 == 1  # fr, hr
    for leg in (foot, foot ^ 1, foot ^ 2, foot ^ 3):
        ch = leg_channels(leg)
        idx += ch
        sign += [-1.0 if mirror and k in (0, 3, 6) else 1.0 for k in range(len(ch))]
    return np.asarray(idx), np.asarray(sign)


def run_data(spec, settings, run, truth_path):
    """ticks, valid, channels (M, 52), robot labels (M,) and per-foot labels (M, 4)."""
    from prepare.detect import events
    from prepare.ingest import load_arrays
    from prepare.simulate import load_truth
    from prepare.train import run_channels, tick_labels

    t, valid, chans = run_channels(spec, load_arrays(settings.data_dir, run))
    truth = load_truth(truth_path)
    stamp = np.asarray(truth["stamp_ns"])
    spans = lambda m: [(a, b + 1) for a, b in events(stamp, m)]
    y = tick_labels(t, [], spans(truth["slip"]))
    feet = np.column_stack(
        [tick_labels(t, [], spans(np.asarray(truth["foot_slip"])[:, k])) for k in range(4)]
    )
    return t, valid, chans, y, feet


def rows(spec, chans, ends, foot: int | None) -> np.ndarray:
    """The spec's embedding of the robot's channels, or of one foot's view (+ front/hind)."""
    from prepare.features import embed

    if foot is None:
        return embed(spec, chans, ends)
    idx, sign = foot_view(foot)
    X = embed(spec, chans[:, idx] * sign, ends)
    return np.column_stack([X, np.full(len(X), float(foot >= 2), np.float32)])


def sample(data, budget: int, per_foot: bool, seed: int):
    """Training rows under ``budget`` with the default's strata (train/_dataset.py)."""
    from prepare.features import history_intact
    from prepare.train._dataset import _keep, _near, _rates

    units = []  # (run index, foot or None, y, usable)
    for k, (spec, t, valid, _chans, y, feet) in enumerate(data):
        ok = history_intact(valid, spec.history) & valid
        for foot in range(4) if per_foot else [None]:
            units.append((k, foot, (y if foot is None else feet[:, foot]), ok, t))
    pos = sum(int((u[2][u[3]] == 1).sum()) for u in units)
    near = [_near(t, yy, ok) for _, _, yy, ok, t in units]
    n_near = sum(int(n.sum()) for n in near)
    usable = sum(int(u[3].sum()) for u in units)
    rates = _rates(pos, n_near, usable - pos - n_near, budget)
    rng = np.random.default_rng(seed)
    X, Y, G = [], [], []
    for (k, foot, yy, ok, _), nr in zip(units, near):
        ends, _ = _keep(yy, ok, nr, rates, rng)
        X.append(rows(data[k][0], data[k][3], ends, foot))
        Y.append(yy[ends])
        G.append(np.full(len(ends), k))
    X, Y, G = np.concatenate(X), np.concatenate(Y), np.concatenate(G)
    good = ~np.isnan(X).any(axis=1)
    return X[good], Y[good].astype(int), G[good]


def predict(model, data, k: int, per_foot: bool) -> tuple[np.ndarray, np.ndarray]:
    """Robot p_slip on every tick of run ``k`` (NaN without a whole history), and the foot."""
    from prepare.features import history_intact

    spec, t, valid, chans, _, _ = data[k]
    ok = np.flatnonzero(history_intact(valid, spec.history))
    ps = []
    for foot in range(4) if per_foot else [None]:
        X = rows(spec, chans, ok, foot)
        p = np.full(len(X), np.nan)
        good = ~np.isnan(X).any(axis=1)
        p[good] = model.predict_proba(X[good])[:, 1]
        ps.append(p)
    P = np.column_stack(ps)
    out, which = np.full(len(t), np.nan), np.full(len(t), -1)
    out[ok] = np.max(np.nan_to_num(P, nan=-1.0), axis=1)
    out[out < 0] = np.nan
    which[ok] = np.argmax(np.nan_to_num(P, nan=-1.0), axis=1)
    return out, which


def score(data, ks, ps, clock: int, tau: float | None):
    from prepare.train import event_metrics
    from prepare.train._events import best_threshold

    run = np.concatenate([np.full(len(data[k][1]), k) for k in ks])
    tick = np.concatenate([np.arange(len(data[k][1])) for k in ks])
    y = np.concatenate([np.where(data[k][4] == 1, 1, 0) for k in ks])
    p = np.concatenate(ps)
    keep = np.isfinite(p)
    run, tick, y, p = run[keep], tick[keep], y[keep], p[keep]
    if tau is None:
        tau, _ = best_threshold(run, tick, y, p, lookahead=0, clock_ns=clock)
    return tau, event_metrics(run, tick, y, p, threshold=tau, clock_ns=clock)


def fit(X, y):
    from prepare.train import get_preset, make_pipeline

    params = {k: v[0] for k, v in get_preset("fast").grid.items()}
    return make_pipeline(model="hgb").set_params(**params).fit(X, y)


def evaluate(name, train, unseen, budget, per_foot, clock):
    from prepare.train import folds

    t0 = time.perf_counter()
    X, y, g = sample(train, budget, per_foot, seed=0)
    oof = [None] * len(train)
    for tr, te in folds("grouped", y, g, n_splits=5, seed=0):
        model = fit(X[tr], y[tr])
        for k in np.unique(g[te]).tolist():
            oof[k] = predict(model, train, k, per_foot)[0]
    missing = [k for k in range(len(train)) if oof[k] is None]  # runs with no kept row
    ks = [k for k in range(len(train)) if oof[k] is not None]
    tau, m = score(train, ks, [oof[k] for k in ks], clock, None)
    model = fit(X, y)
    preds = [predict(model, unseen, k, per_foot) for k in range(len(unseen))]
    _, u = score(unseen, range(len(unseen)), [p for p, _ in preds], clock, tau)
    right = _foot_right(unseen, preds, tau) if per_foot else "-"
    print(
        f"{name:30s} {len(X):7d} {int(y.sum()):6d} {tau:5.2f} {m['precision']:5.2f} "
        f"{m['recall']:5.2f} {m['f']:5.3f} {u['precision']:5.2f} {u['recall']:5.2f} "
        f"{u['f']:5.3f} {u['false_alarms_per_min']:6.1f} {time.perf_counter() - t0:6.0f}  "
        f"{right}" + (f" (runs without rows: {missing})" if missing else ""),
        flush=True,
    )


def _foot_right(data, preds, tau: float) -> str:
    """Of the unseen slip ticks in alarm, the share where the foot named slips."""
    hit = tot = 0
    for (_, _, _, _, y, feet), (p, which) in zip(data, preds):
        sel = (y == 1) & (np.nan_to_num(p, nan=-1) >= tau) & (which >= 0)
        tot += int(sel.sum())
        hit += int(feet[sel, which[sel]].sum())
    return f"foot named right on {hit}/{tot} caught slip ticks"


def main() -> None:
    from train import DATA, _runs_of, train_logs

    from prepare.db import connect
    from prepare.robot.spot import spot_geometry
    from prepare.settings import Settings
    from prepare.train import feature_spec, get_preset

    settings = Settings(data_dir=DATA)
    db = connect(settings, migrate=True)
    clock = settings.tick_ns
    spec = feature_spec(
        get_preset("fast"),
        clock_ns=clock,
        history=60,
        lookahead=0,
        geometry=spot_geometry(),
    )
    assert len(spec.channel_names()) == N_CHANNELS, spec.channel_names()
    train_l, unseen_l = train_logs()
    load = lambda logs: [
        (spec, *run_data(spec, settings, run, tr))
        for run, (_, tr) in zip(_runs_of(db, [m for m, _ in logs]), logs)
    ]
    train, unseen = load(train_l), load(unseen_l)
    minutes = sum(len(d[1]) for d in train) * clock / 60e9
    budget = max(6_000, int(100 * minutes))
    print(
        f"training {len(train)} runs, {minutes:.0f} min; unseen {len(unseen)} runs; "
        f"row budget {budget}"
    )
    print(
        f"{'layout':30s} {'rows':>7s} {'slip':>6s} {'tau':>5s} {'oofP':>5s} {'oofR':>5s} "
        f"{'oofF':>5s} {'eP':>5s} {'eR':>5s} {'eF':>5s} {'FA/min':>6s} {'wall':>6s}"
    )
    only = sys.argv[1:] or ["robot", "foot", "foot4", "robot4"]
    runs = {
        "robot": ("robot (the default's layout)", budget, False),
        "foot": ("per foot, same budget", budget, True),
        "foot4": ("per foot, 4x budget", 4 * budget, True),
        "robot4": ("robot, 4x budget", 4 * budget, False),
    }
    for key in only:
        name, rows_, per_foot = runs[key]
        evaluate(name, train, unseen, rows_, per_foot, clock)


if __name__ == "__main__":
    main()
