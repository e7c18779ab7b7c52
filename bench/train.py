"""Training benchmark: slip models judged on simulated logs they never saw, per event.

Logs (realistic sensors, cached in bench/out):
* training, 222 min: trot seeds 7101-7157 (2.5 min each, terrain mixed / ice / mixed / mud in
  turn), the detection benchmark's held-out trot seeds 7001-7016 (mixed ground) and, for the
  second walking controller, walk seeds 8301-8316 (drawn for issue 29, never used before),
  mixed in so that every prefix of the learning curve holds both. Labelled by an oracle
  from the simulator's ground truth: every detector item is reviewed (no slip) and every
  true slip is imported as a slip label, so detection plays no part in what is learnt;
* unseen: trot seeds 7017-7024 and walk seeds 8101-8112 (detection's held-out walk logs; no
  model was ever trained on them), other seeds and other sensor, gait and world draws. No
  model or threshold here was chosen on them: each model's threshold is its own, picked by
  event F on its grouped out-of-fold (calibrated) predictions in training.

In one run, at look-ahead 0 and 720 ms, the same rows and folds for every configuration:
the default (the fast preset: histogram gradient boosting on its features, which include
the pooled foot cues), the two forest families on the same features (random forest with
SVMSMOTE; the same forest with class weights), the forest without the foot cues (the fast
preset before issue 17) and the paper's configuration (the full 3.6 s embedding of the 36
signals, SVMSMOTE + forest, one grid point of its 5 x 5 grid, no ablation), and the default
with cue version 2 (the cues before each planted foot's friction use was added). For each:
per-sample and per-event precision, recall and F on the unseen logs, false alarms per
minute, the median lead, caught events by the friction under the slipping foot, the
out-of-fold event F training chose the threshold by, and the wall time.

Run: ``.venv/bin/python bench/train.py [--quick] [--only 0,3] [--curve] [--loop]
[--loop-dev] [--fresh] [--dask] [--base-rate]`` (``--quick``: look-ahead 0 only; ``--only``: those
configurations, ``none`` for none; ``--fresh``: score on fresh logs, :data:`FRESH_UNSEEN`,
instead of the unseen ones; ``--curve``: then the learning curve of the default at 20, 40,
80, 160 and all minutes, in the same run; ``--loop``: then the real loop, the default
trained on what an annotator would label of the default detection's items, and nothing
outside them (one span an item, narrowed by training and not, and one span a slip);
``--loop-dev``: the same rows trained on every other training log and scored on the rest,
where the loop's choices are made; ``--dask``: instead, the wall time of one grid of the
default preset (2 points, 20 min of logs) on a local Dask cluster of one worker process and
of two, against local processes; ``--base-rate``: instead, how often each cause of the false
alarms' table applies in random slip-free windows of the unseen logs).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from _errors import base_rate, breakdown

os.environ.setdefault(
    "MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" / "menagerie")
)
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))  # helpers.label_from_truth: the annotator's labels
CACHE = ROOT / "bench" / "out"
TRAIN_SEEDS = tuple(range(7101, 7158))  # 142.5 min; with HELD_OUT_TRAIN over 3 h
TERRAINS = ("mixed", "ice", "mixed", "mud")
HELD_OUT_TRAIN = tuple(range(7001, 7017))  # detection's held-out logs: new to any model
UNSEEN = tuple(range(7017, 7025))
# the second walking controller (issue 29): training logs drawn for it, never used before,
# and detection's held-out walk logs as unseen (no model was ever trained on them)
WALK_TRAIN_SEEDS = tuple(range(8301, 8317))  # 40 min
WALK_UNSEEN = tuple(range(8101, 8113))  # 30 min
# drawn at issue 29's review (2026-12-22), simulated after every choice above was made and
# used for nothing else: --fresh scores on them instead of the unseen logs, which many
# rounds of development have printed (never chosen by), so are no longer wholly unseen
FRESH_UNSEEN = {"trot": tuple(range(7201, 7213)), "walk": tuple(range(8401, 8407))}
PAPER_POINT = {"forest__n_estimators": [200], "forest__max_depth": [20]}
FRICTION_BINS = (0.0, 0.3, 0.6, 10.0)
CURVE_AT = (0.3, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95)  # thresholds of the printed PR curve


def train_logs() -> tuple[list[tuple[Path, Path]], list[tuple[Path, Path]]]:
    """(training logs, unseen logs) as (mcap, truth), simulating what is missing. Training
    logs come in an order that mixes the controllers, so that every prefix of the learning
    curve holds both."""
    from _heldout import heldout_logs

    from prepare.simulate import simulate

    trot, walk = [], []
    for k, seed in enumerate(TRAIN_SEEDS + WALK_TRAIN_SEEDS):
        controller = "walk" if seed in WALK_TRAIN_SEEDS else "trot"
        terrain = TERRAINS[k % 4]
        stem = f"trainlog{'_walk' if controller == 'walk' else ''}_seed{seed}_{terrain}_2.5min"
        if not (CACHE / f"{stem}.mcap").exists():
            simulate(
                minutes=2.5,
                seed=seed,
                out_dir=CACHE,
                stem=stem,
                terrain=terrain,
                controller=controller,
            )
        (walk if controller == "walk" else trot).append(
            (CACHE / f"{stem}.mcap", CACHE / f"{stem}.truth.npz")
        )
    held = {int(m.name.split("seed")[1].split("_")[0]): (m, t) for m, t, *_ in heldout_logs()}
    trot += [held[s] for s in HELD_OUT_TRAIN]
    mixed = []  # one walk log after every few trot logs, as their shares stand
    every = max(1, len(trot) // max(len(walk), 1))
    for k, log in enumerate(trot):
        mixed.append(log)
        if (k + 1) % every == 0 and walk:
            mixed.append(walk.pop(0))
    return mixed + walk, [held[s] for s in UNSEEN + WALK_UNSEEN]


def oracle_labels(db, run_id: int, truth_path: Path) -> int:
    """Every item reviewed as no slip, every true slip imported: labels from the truth."""
    from prepare.detect import events
    from prepare.review import LabelIn, import_csv, submit
    from prepare.simulate import load_truth

    for it in db.query("SELECT id FROM items WHERE run_id = ? AND active = 1", [run_id]):
        submit(db, LabelIn("no_slip", item_id=it["id"]), annotator="truth", role="import")
    truth = load_truth(truth_path)
    slips = events(truth["stamp_ns"], truth["slip"])
    import_csv(
        db,
        "run_id,start_ns,end_ns,verdict,annotator\n"
        + "".join(f"{run_id},{a},{b + 1},slip,truth\n" for a, b in slips),
    )
    return len(slips)


def dataset(db, settings):
    from prepare.ingest import ingest_file
    from prepare.jobs import detect_and_queue

    train, unseen = train_logs()
    runs, slips = [], 0
    for mcap, truth in train:
        run = ingest_file(db, settings, mcap).run
        detect_and_queue(db, settings, run.id)
        slips += oracle_labels(db, run.id, truth)
        runs.append(run.id)
    tests = [(ingest_file(db, settings, m).run, t) for m, t in unseen]
    return runs, slips, tests


LOOP_DATA = CACHE / "train-bench-loop"
# the real loop's rows: (name, the annotator labels one span a slip, Preset fields)
LOOP_ROWS = (
    ("the real loop, one span an item", False, {}),
    ("  the same, spans as labelled", False, {"span_gate": False}),
    ("the real loop, one span a slip", True, {}),
)


def loop_dataset(settings_cls, per_slip: bool = False):
    """The real loop's database (built once, kept in bench/out): the same training logs,
    each item the default detection queues labelled as an annotator would from the truth
    (a slip, one span over the true slips inside it or, ``per_slip``, one a slip as the
    review page asks, else no slip), and nothing else: a slip no item holds is "normal" to
    training, as in the tool. Also how many true slips the items held, and each run's truth."""
    from helpers import label_from_truth

    from prepare.db import connect
    from prepare.detect import covered, events
    from prepare.ingest import ingest_file
    from prepare.jobs import detect_and_queue
    from prepare.simulate import load_truth

    where = LOOP_DATA.with_name(LOOP_DATA.name + ("-per-slip" if per_slip else ""))
    settings = settings_cls(data_dir=where)
    fresh = not (where / "annotations.db").exists()
    db = connect(settings, migrate=True)
    train, _ = train_logs()
    held, truths = {"events": 0, "inside": 0}, {}
    for mcap, truth_path in train:
        run = ingest_file(db, settings, mcap).run
        if fresh:
            detect_and_queue(db, settings, run.id)
            label_from_truth(db, run.id, truth_path, per_slip=per_slip)
        truth = load_truth(truth_path)
        items = db.execute(
            "SELECT start_ns, end_ns FROM items WHERE run_id = ? AND active = 1 ORDER BY start_ns",
            [run.id],
        ).fetchall()
        hit = covered(events(np.asarray(truth["stamp_ns"]), truth["slip"]), items)
        held["events"] += len(hit)
        held["inside"] += int(hit.sum())
        truths[run.id] = (run, truth_path)
    ids = [r[0] for r in db.execute("SELECT DISTINCT run_id FROM items ORDER BY run_id")]
    return db, settings, ids, held, truths


def real_loop(settings_cls, tests, clock: int, dev: bool = False) -> None:
    """The default trained on the real loop's labels (:func:`loop_dataset`), at look-ahead
    0, scored on the same unseen logs by their truth; ``dev``: trained on every other
    training log and scored on the rest by their truth, where the loop's choices are made."""
    from prepare.train import train_model

    built = {p: loop_dataset(settings_cls, p) for p in sorted({p for _, p, _ in LOOP_ROWS})}
    for name, per_slip, variant in LOOP_ROWS:
        db, settings, ids, held, truths = built[per_slip]
        labels = dict(
            db.execute(
                "SELECT e.verdict, COUNT(*) FROM labels_in_force f JOIN label_events e "
                "ON e.id = f.event_id GROUP BY e.verdict"
            ).fetchall()
        )
        print(
            f"{name.strip()}: {held['inside']} of the training logs' {held['events']} true "
            f"slips inside the default items; labels {labels}",
            flush=True,
        )
        fit_on, score_on = (ids[::2], [truths[i] for i in ids[1::2]]) if dev else (ids, tests)
        t0 = time.perf_counter()
        r = train_model(db, settings, preset="fast", run_ids=fit_on, variant=variant or None)
        wall = time.perf_counter() - t0
        m = evaluate(r, score_on, clock)
        _print_row(name + (" (dev)" if dev else ""), 0, wall, r, m)
        _print_errors(r, m)


def truth_ticks(truth_path: Path, t: np.ndarray) -> tuple[np.ndarray, dict]:
    """Per tick, slip or not by the rule training's labels follow (a tick's period overlaps
    a true slip: :func:`prepare.train.tick_labels`), and the truth itself."""
    from prepare.detect import events
    from prepare.simulate import load_truth
    from prepare.train import tick_labels

    truth = load_truth(truth_path)
    slips = [(a, b + 1) for a, b in events(np.asarray(truth["stamp_ns"]), truth["slip"])]
    return tick_labels(t, [], slips), truth


def evaluate(result, tests, clock: int) -> dict:
    from prepare.calibration import from_card
    from prepare.features import embed, history_intact
    from prepare.ingest import load_arrays
    from prepare.train import event_metrics, long_event_metrics, metrics, run_channels

    spec, tau = result.spec, result.metrics["threshold"]
    cal = from_card(result.metrics)  # tau is a threshold of calibrated p_slip
    runs, ticks, ys, ps, fr, by_run = [], [], [], [], [], {}
    for run, truth_path in tests:
        a = load_arrays(DATA, run)
        t, valid, chans = run_channels(spec, a)
        y, truth = truth_ticks(truth_path, t)
        ok = history_intact(valid, spec.history)
        p = np.full(len(t), np.nan)
        rows = embed(spec, chans, np.flatnonzero(ok)).astype(np.float64)
        good = ~np.isnan(rows).any(axis=1)
        raw = result.model.predict_proba(rows[good])[:, 1]
        p[np.flatnonzero(ok)[good]] = raw if cal is None else cal(raw)
        keep = np.isfinite(p)
        runs.append(np.full(int(keep.sum()), run.id))
        ticks.append(np.flatnonzero(keep))
        ys.append(y[keep])
        ps.append(p[keep])
        fr.append(_event_friction(truth, t[keep], y[keep]))
        by_run[run.id] = (truth, t)
    run, tick, y, p = (np.concatenate(x) for x in (runs, ticks, ys, ps))
    ev = event_metrics(run, tick, y, p, threshold=tau, lookahead=spec.lookahead, clock_ns=clock)
    # the event PR curve on the unseen logs, for the report only: no threshold is chosen here
    curve = {
        t: event_metrics(run, tick, y, p, threshold=t, lookahead=spec.lookahead, clock_ns=clock)
        for t in CURVE_AT
    }
    long = long_event_metrics(
        run, tick, y, p, threshold=tau, lookahead=spec.lookahead, clock_ns=clock
    )
    return {
        "events": ev,
        "long": long,
        "curve": {t: (m["precision"], m["recall"]) for t, m in curve.items()},
        "sample": metrics(y, p, threshold=tau),
        "by_friction": _recall_by_friction(
            run, tick, y, p, np.concatenate(fr), tau, spec.lookahead, clock
        ),
        "errors": breakdown(run, tick, y, p, tau, spec.lookahead, clock, by_run),
    }


def _event_friction(truth, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per tick, the lowest friction under a slipping foot at that time (NaN off slips)."""
    stamp = np.asarray(truth["stamp_ns"])
    fric = np.asarray(truth["foot_friction"], float)
    slipping = np.asarray(truth["foot_slip"], bool)
    idx = np.clip(np.searchsorted(stamp, t), 0, len(stamp) - 1)
    f = np.where(slipping[idx], fric[idx], np.inf).min(axis=1)
    return np.where((y == 1) & np.isfinite(f), f, np.nan)


def _recall_by_friction(run, tick, y, p, fric, tau, look, clock) -> dict[str, str]:
    from prepare.train import event_metrics
    from prepare.train._events import segments

    out = {}
    seg = segments(run, tick, y == 1)
    idx = {(r, t): k for k, (r, t) in enumerate(zip(run.tolist(), tick.tolist()))}
    ev_f = np.array(
        [
            np.nanmin(fric[[idx[(r, t)] for t in range(a, b)]])
            if np.isfinite(fric[[idx[(r, t)] for t in range(a, b)]]).any()
            else np.nan
            for r, a, b in seg
        ]
    )
    for lo, hi in zip(FRICTION_BINS[:-1], FRICTION_BINS[1:]):
        sel_ev = (ev_f >= lo) & (ev_f < hi)
        keep = np.zeros(len(y), bool)
        for (r, a, b), s in zip(seg, sel_ev):
            if s:
                keep[[idx[(r, t)] for t in range(a, b)]] = True
        yy = np.where(keep, 1, 0)
        m = event_metrics(run, tick, yy, p, threshold=tau, lookahead=look, clock_ns=clock)
        out[f"mu {lo:g}-{hi:g}"] = f"{m['caught']}/{m['events']}"
    return out


DATA = CACHE / "train-bench"


# the forest families as the fast preset had them before issue 17: its 2-point grid, the
# ablation step and SVMSMOTE's SVM on 2,500 rows (the default preset itself is boosting now)
FOREST = {
    "grid": {"forest__n_estimators": [150], "forest__max_depth": [12, 20]},
    "ablate": True,
    "svm_rows": 2_500,
}


def configurations(look: int) -> list[tuple[str, str, dict]]:
    return [
        ("boosting, foot cues (fast, default)", "fast", {}),
        ("rf + SVMSMOTE, foot cues", "fast", {"variant": FOREST | {"model": "rf_smote"}}),
        ("rf + class weights, foot cues", "fast", {"variant": FOREST | {"model": "rf_weighted"}}),
        (
            "rf + SVMSMOTE, no foot cues (old fast)",
            "fast",
            {"variant": FOREST | {"model": "rf_smote", "foot_cues": False}},
        ),
        (
            "paper, 1 grid point",
            "paper",
            {"grid": PAPER_POINT, "ablate": False},  # its own 20,000-row budget (issue 29)
        ),
        ("boosting, foot cues v2 (no friction use)", "fast", {"variant": {"cue_version": 2}}),
    ]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="look-ahead 0 only")
    ap.add_argument(
        "--only",
        type=lambda v: [] if v == "none" else [int(x) for x in v.split(",")],
        default=None,
        help="comma-separated indices of the configurations to run (default all; none: none)",
    )
    ap.add_argument(
        "--curve",
        action="store_true",
        help="then the learning curve of the default: trained on 20, 40, 80, 160 minutes and "
        "all of the training logs, each scored on the same unseen logs",
    )
    ap.add_argument(
        "--rows-per-minute",
        type=int,
        default=None,
        help="with --curve: the default's row budget per labelled minute (default: its own)",
    )
    ap.add_argument(
        "--loop",
        action="store_true",
        help="then the real loop: the default trained on labels of the default items only "
        "(judged by the truth), scored on the same unseen logs",
    )
    ap.add_argument(
        "--loop-dev",
        action="store_true",
        help="the real loop's rows on the training logs only: each trained on every other "
        "log and scored on the rest by their truth (where the loop's choices are made)",
    )
    ap.add_argument(
        "--fresh",
        action="store_true",
        help="score on the fresh logs (trot seeds 7201-7212, walk 8401-8406, 45 min) instead "
        "of the unseen ones",
    )
    ap.add_argument(
        "--dask",
        action="store_true",
        help="time one grid on a Dask cluster of one worker and of two",
    )
    ap.add_argument(
        "--base-rate",
        action="store_true",
        help="instead, how often each false alarm's cause applies anyway: random windows of "
        "the unseen logs with no slip near them",
    )
    args = ap.parse_args()
    if args.base_rate:
        return print_base_rate()
    from prepare.db import connect
    from prepare.settings import Settings

    settings = Settings(data_dir=DATA)
    fresh = not (DATA / "annotations.db").exists()
    db = connect(settings, migrate=True)
    if fresh:
        dataset(db, settings)
    train_ids = [r[0] for r in db.execute("SELECT DISTINCT run_id FROM items ORDER BY run_id")]
    if args.fresh:
        tests = fresh_tests(db, settings)
    else:
        _, unseen = train_logs()
        tests = [(r, t) for r, (_, t) in zip(_runs_of(db, [m for m, _ in unseen]), unseen)]
    minutes = (
        db.execute(
            f"SELECT SUM(duration_ns) FROM runs WHERE id IN ({','.join(map(str, train_ids))})"
        ).fetchone()[0]
        / 60e9
    )
    trot, walk = (
        (FRESH_UNSEEN["trot"], FRESH_UNSEEN["walk"]) if args.fresh else (UNSEEN, WALK_UNSEEN)
    )
    print(
        f"training: {len(train_ids)} runs, {minutes:.0f} min (trot seeds {TRAIN_SEEDS[0]}-"
        f"{TRAIN_SEEDS[-1]}, {HELD_OUT_TRAIN[0]}-{HELD_OUT_TRAIN[-1]}; walk seeds "
        f"{WALK_TRAIN_SEEDS[0]}-{WALK_TRAIN_SEEDS[-1]}); {'fresh' if args.fresh else 'unseen'}: "
        f"{len(tests)} runs (trot seeds {trot[0]}-{trot[-1]}, walk seeds {walk[0]}-{walk[-1]})",
        flush=True,
    )
    if args.dask:
        return dask_scaling(db, settings, train_ids)
    configurations_table(db, settings, train_ids, tests, args.quick, args.only)
    if args.curve:
        learning_curve(db, settings, train_ids, tests, args.rows_per_minute)
    if args.loop or args.loop_dev:
        real_loop(Settings, tests, settings.tick_ns, dev=args.loop_dev)


def print_base_rate() -> None:
    """The causes of bench/_errors.py over random slip-free windows of the unseen logs, to
    read the false alarms' table against."""
    from prepare.simulate import load_truth

    unseen = [load_truth(t) for _, t in train_logs()[1]]
    for ms in (120, 300, 1000):
        print(f"random {ms} ms windows without a slip:", base_rate(unseen, ms * 1_000_000))


def configurations_table(db, settings, train_ids, tests, quick: bool, only) -> None:
    """Every configuration (or those in ``only``) at look-ahead 0 and 720 ms (0 if ``quick``)."""
    from prepare.train import train_model

    if only == []:
        return
    print(
        f"{'configuration':36s} {'look':>5s} {'wall s':>7s} {'tau':>5s} {'oofF':>5s} "
        f"{'sP':>5s} {'sR':>5s} {'sF':>5s} {'eP':>5s} {'eR':>5s} {'eF':>5s} {'FA/min':>6s} "
        f"{'lead':>6s}  recall by friction"
    )
    for look in (0,) if quick else (0, 720):
        for k, (name, preset, kw) in enumerate(configurations(look)):
            if only is not None and k not in only:
                continue
            t0 = time.perf_counter()
            r = train_model(db, settings, preset=preset, lookahead_ms=look, run_ids=train_ids, **kw)
            wall = time.perf_counter() - t0
            m = evaluate(r, tests, settings.tick_ns)
            _print_row(name, look, wall, r, m)
            print(
                "    event P/R on the unseen logs by threshold: "
                + ", ".join(f"{t:g}: {pr:.2f}/{rc:.2f}" for t, (pr, rc) in m["curve"].items()),
                flush=True,
            )
            _print_errors(r, m)


def _print_row(name: str, look: int, wall: float, r, m) -> None:
    """One row of the configurations table: training's threshold and out-of-fold event F,
    the unseen logs' figures."""
    e, s = m["events"], m["sample"]
    lead = "-" if e["median_lead_ms"] is None else f"{e['median_lead_ms']:.0f}"
    print(
        f"{name:36s} {look:5d} {wall:7.0f} {r.metrics['threshold']:5.2f} "
        f"{r.metrics['events']['f']:5.2f} {s['precision']:5.2f} {s['recall']:5.2f} "
        f"{s['f']:5.2f} {e['precision']:5.2f} {e['recall']:5.2f} {e['f']:5.2f} "
        f"{e['false_alarms_per_min']:6.2f} {lead:>6s}  {m['by_friction']}",
        flush=True,
    )


def _print_errors(r, m) -> None:
    d, g = r.data, m["long"]
    print(
        f"    events of 100 ms or more alone (unseen logs; {g['short_events_left_out']} shorter "
        f"left out): P {g['precision']:.2f} R {g['recall']:.2f} F {g['f']:.2f} "
        f"({g['caught']} of {g['events']} caught)",
        flush=True,
    )
    print(
        f"    rows kept: {d['rows']} of budget {d['row_budget']} ({d['positive']} slip, "
        f"{d['negative']} not) from {d['usable_minutes']:.0f} labelled minutes"
        + (f"; {d['span_ticks_gated']} span ticks gated out" if d["span_gate_min_ms"] else ""),
        flush=True,
    )
    print(f"    false alarms on the unseen logs by cause: {m['errors']['false_alarms']}")
    print(f"    missed slips by length (missed/events): {m['errors']['missed_by_length']}")


CURVE_MINUTES = (20, 40, 80, 160)


def learning_curve(db, settings, train_ids, tests, rows_per_minute) -> None:
    """The default trained on growing prefixes of the training logs (both controllers in
    each), scored on the same unseen logs at look-ahead 0."""
    from prepare.train import train_model

    minutes = np.cumsum(
        [
            db.execute("SELECT duration_ns FROM runs WHERE id = ?", [r]).fetchone()[0] / 60e9
            for r in train_ids
        ]
    )
    sizes = [int(np.searchsorted(minutes, m)) + 1 for m in CURVE_MINUTES if m < minutes[-1]]
    variant = None if rows_per_minute is None else {"rows_per_minute": rows_per_minute}
    print(
        f"{'minutes':>7s} {'runs':>4s} {'wall s':>7s} {'tau':>5s} {'oofF':>5s} "
        f"{'eP':>5s} {'eR':>5s} {'eF':>5s} {'FA/min':>6s}"
    )
    for n in [*sizes, len(train_ids)]:
        t0 = time.perf_counter()
        r = train_model(db, settings, preset="fast", run_ids=train_ids[:n], variant=variant)
        wall = time.perf_counter() - t0
        m = evaluate(r, tests, settings.tick_ns)
        e = m["events"]
        print(
            f"{minutes[n - 1]:7.0f} {n:4d} {wall:7.0f} {r.metrics['threshold']:5.2f} "
            f"{r.metrics['events']['f']:5.2f} {e['precision']:5.2f} {e['recall']:5.2f} "
            f"{e['f']:5.2f} {e['false_alarms_per_min']:6.2f}",
            flush=True,
        )
        _print_errors(r, m)


DASK_GRID = {"hgb__max_iter": [100, 200], "hgb__learning_rate": [0.1], "hgb__max_leaf_nodes": [31]}
DASK_RUNS = 8  # the first training logs: 20 minutes


def dask_scaling(db, settings, train_ids) -> None:
    """One grid (the default preset's family, 2 points, on the first DASK_RUNS training logs)
    with local processes (the baseline, PREPARE_TRAIN_JOBS) and on local Dask clusters of
    one and two single-thread worker processes: the whole training's wall time and the grid
    search's alone (its folds are what runs on the cluster; the dataset, the final fit and
    the evaluation run in the job's process). The grouped F must agree."""
    from distributed import LocalCluster

    from prepare.train import train_model

    kw = dict(preset="fast", grid=DASK_GRID, run_ids=train_ids[:DASK_RUNS])
    print(f"{'backend':40s} {'wall s':>7s} {'grid s':>7s} {'grid ratio':>10s}  grouped F")
    base = None
    for workers in (0, 1, 2):
        where = settings
        cluster = None
        if workers:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None)
            where = settings.__class__(
                **{**settings.__dict__, "dask_address": cluster.scheduler_address}
            )
        marks: dict[str, float] = {}

        def mark(f: float, _stage: str, marks=marks) -> None:  # the grid search is 0.05-0.6
            for name, at in (("grid", 0.05), ("after", 0.6)):
                if f >= at and name not in marks:
                    marks[name] = time.perf_counter()

        t0 = time.perf_counter()
        r = train_model(db, where, progress=mark, **kw)
        wall = time.perf_counter() - t0
        grid = marks["after"] - marks["grid"]
        base = base or grid
        print(
            f"{r.metrics['backend'][:40]:40s} {wall:7.0f} {grid:7.0f} {base / grid:10.2f}  "
            f"{r.metrics['grouped']['f']['mean']:.3f}",
            flush=True,
        )
        if cluster is not None:
            cluster.close()


def fresh_tests(db, settings) -> list:
    """The fresh logs (:data:`FRESH_UNSEEN`, detection's held-out kind: mixed ground, the
    odometry condition in turn), simulated if missing and ingested without items, so that no
    training reads them."""
    from _heldout import logs

    from prepare.ingest import ingest_file

    return [(ingest_file(db, settings, m).run, t) for m, t, *_ in logs(FRESH_UNSEEN, "fresh29")]


def _runs_of(db, paths):
    from prepare.ingest import get_run

    out = []
    for p in paths:
        rid = db.execute("SELECT id FROM runs WHERE file_name = ?", [Path(p).name]).fetchone()[0]
        out.append(get_run(db, rid))
    return out


if __name__ == "__main__":
    main()
