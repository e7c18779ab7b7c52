"""The model commands: train, sweep, models, predict."""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prepare._progress import Progress
from prepare.errors import error_from_dict
from prepare.settings import HISTORY_MS, PRESET_NAMES, ROBOT_NAMES, SWEEP_KINDS, Settings

if TYPE_CHECKING:
    from prepare.jobs import Job


def add_commands(sub, commands: dict) -> None:
    """Add this module's sub-commands to ``sub`` and their functions to ``commands``."""
    _add_train(sub)
    _add_sweep(sub)
    _add_models(sub)
    _add_predict(sub)
    commands.update({"train": train, "sweep": sweep, "models": models, "predict": predict})


def _add_train(sub) -> None:
    t = sub.add_parser(
        "train",
        help="train a slip model from the confirmed labels (waits for "
        "the job; runs it here when no worker takes it)",
    )
    t.add_argument(
        "--preset",
        choices=PRESET_NAMES,
        default="fast",
        help="fast (default, interactive) or paper (the paper's 5 x 5 grid)",
    )
    t.add_argument("--lookahead-ms", type=int, default=0, help="predict the slip this far ahead")
    t.add_argument(
        "--history-ms",
        type=int,
        default=HISTORY_MS,
        help="history window in ms (the paper's: 3600)",
    )
    t.add_argument(
        "--robot",
        choices=ROBOT_NAMES,
        help="train on this robot's labelled runs (default: the robot with the most labels)",
    )
    t.add_argument("--json", action="store_true", help='print {"model_id": ..., "metrics": {...}}')


def _add_sweep(sub) -> None:
    s = sub.add_parser(
        "sweep",
        help="F against history length or look-ahead (the paper's "
        "figures), full and ablated models",
    )
    s.add_argument("kind", choices=SWEEP_KINDS)
    s.add_argument("--preset", choices=PRESET_NAMES, default="fast")
    s.add_argument(
        "--values",
        type=lambda v: [int(x) for x in v.split(",")],
        help="comma-separated ms (default: 0-6000 for history, 0-960 for look-ahead)",
    )
    s.add_argument("--json", action="store_true")


def _add_models(sub) -> None:
    m = sub.add_parser("models", help="list, promote, roll back and export model versions")
    msub = m.add_subparsers(dest="models_command", required=True, metavar="ACTION")
    ml = msub.add_parser("list", help="versions, newest first, with their metrics")
    ml.add_argument("--json", action="store_true")
    mp = msub.add_parser("promote", help="make a version the active one")
    mp.add_argument("version")
    why = "why a version that is not usable should drive the robots anyway (needed then)"
    mp.add_argument("--reason", default="", help=why)
    mr = msub.add_parser("rollback", help="re-activate the version active before the current one")
    mr.add_argument("--reason", default="", help=why)
    me = msub.add_parser("export", help="copy a version's model file and card into a folder")
    me.add_argument("version", help="m0001, an id, or 'active'")
    me.add_argument("--format", choices=["onnx", "skops"], default="onnx")
    me.add_argument("-o", "--out", type=Path, required=True, help="folder to write into")


def _add_predict(sub) -> None:
    pr = sub.add_parser(
        "predict",
        help="replay logs through the online predictor: per input "
        "sample stamp_ns, p_slip, mode as CSV and MCAP",
    )
    pr.add_argument("logs", nargs="+", type=Path, metavar="LOG")
    pr.add_argument(
        "--model",
        type=Path,
        required=True,
        help="a folder written by `prepare models export` (model.onnx, card.json)",
    )
    pr.add_argument("-o", "--out", type=Path, required=True, help="folder for the outputs")
    pr.add_argument("--safe-gait", choices=["crawl", "amble"], default="crawl")
    pr.add_argument("--hold-s", type=float, default=60.0, help="safe-mode hold after a slip")
    pr.add_argument(
        "--threshold",
        type=float,
        default=None,
        help="calibrated p_slip above which the safe gait starts (default: the card's "
        "recommendation, the best event F at training; the paper's is 0.5)",
    )
    pr.add_argument(
        "--labels",
        type=Path,
        default=None,
        metavar="FILE",
        help="the labels export's CSV: also report event precision, recall and F "
        "against its confirmed slips within each log's span",
    )
    pr.add_argument("--json", action="store_true")


def _wait(db, settings: Settings, job_id: int) -> Job:
    """Run queued jobs in a thread here until ``job_id`` ends (a running worker may take it
    instead), showing its progress row live: the job runs apart so that this thread can
    read what it reports (stage, candidate, fold) while it works."""

    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.jobs import TERMINAL, watch

    done = threading.Event()
    worker = threading.Thread(target=_work_until, args=(settings, job_id, done), daemon=True)
    worker.start()
    show = Progress(f"job {job_id}")
    try:
        for job in watch(db, job_id):
            show(job["progress"] or 0.0, job["stage"] or _waiting_for(db, job))
            if job["status"] not in TERMINAL:
                time.sleep(0.25)
        return job
    finally:
        show.close()
        done.set()
        worker.join(timeout=5)


def _waiting_for(db, job: Job) -> str:
    """What a queued job waits for: the job running before it, named, with its progress."""
    if job["status"] != "queued":
        return job["status"]
    row = db.execute(
        "SELECT id, kind, progress, stage FROM jobs WHERE status = 'running' AND id != ? "
        "ORDER BY id LIMIT 1",
        [job["id"]],
    ).fetchone()
    if row is None:
        return "queued"
    return f"queued behind job {row[0]} ({row[1]}, {row[2] or 0:.0%} {row[3] or ''})".strip()


def _work_until(settings: Settings, job_id: int, done) -> None:
    """Run queued jobs until ``job_id`` is terminal (its own connection: sqlite3 connections
    are bound to their thread)."""
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.jobs import TERMINAL, get_job, run_one

    own = connect(settings)
    try:
        while not done.is_set() and get_job(own, job_id)["status"] not in TERMINAL:
            if run_one(own, settings) is None:
                time.sleep(settings.job_poll_ms / 1000)
    finally:
        own.close()


def _done(job: Job) -> dict[str, Any]:
    if job["status"] != "done":
        raise error_from_dict(
            job["error"] or {"code": "cancelled", "message": f"job {job['id']} was cancelled"}
        )
    return job.get("result") or {}


def train(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.jobs import queue_training, train_params

    db = connect(settings, migrate=True)
    params = train_params(
        preset=args.preset,
        history_ms=args.history_ms,
        lookahead_ms=args.lookahead_ms,
        robot=args.robot,
    )
    job, note = queue_training(db, params)
    if note:
        print(f"train: {note}", file=sys.stderr)
    out = _done(_wait(db, settings, job))
    if args.json:
        print(json.dumps({"model_id": out["model_id"], "metrics": out["metrics"]}))
    else:
        g, s, e = (out["metrics"][k] for k in ("grouped", "stratified", "events"))
        print(
            f"model {out['model_id']}{' (active)' if out['active'] else ''}: slip events "
            f"(grouped out-of-fold) P {e['precision']:.2f} R {e['recall']:.2f} F {e['f']:.2f} "
            f"at threshold {e['threshold']:g}, {e['false_alarms_per_min']:.2f} false alarms "
            f"per min; per sample: grouped CV F {g['f']:.2f}, stratified CV F {s['f']:.2f}; "
            f"{out['seconds']:.0f} s"
        )
        if out.get("candidate_why"):
            print(f"  not made active: {out['candidate_why']}")
    return 0


def sweep(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.jobs import SweepParams, enqueue

    db = connect(settings, migrate=True)
    job = enqueue(db, SweepParams(kind=args.kind, preset=args.preset, values=args.values))
    out = _done(_wait(db, settings, job))
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"experiment {out['experiment_id']}: F against {args.kind}")
    for p in out["points"]:
        abl = p["ablated"] and next(iter(p["ablated"].values()))["f"]
        print(
            f"  {p['x_ms']:5d} ms  grouped F {p['full']['grouped']['f']:.3f}  stratified F "
            f"{p['full']['stratified']['f']:.3f}" + (f"  ablated F {abl:.3f}" if abl else "")
        )
    return 0


def models(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare import models as reg
    from prepare.db import connect

    db = connect(settings, migrate=True)
    cmd = args.models_command
    if cmd == "list":
        rows = reg.list_models(db)
        if args.json:
            print(json.dumps(rows))
        for m in [] if args.json else rows:
            g = m["summary"]["grouped"]
            print(
                f"{m['version']}{' *' if m['active'] else '  '} {m['preset']:5s} look-ahead "
                f"{m['lookahead_ms']:4d} ms  grouped F {g['f']:.3f}  {m['created_at']}"
            )
        return 0
    if cmd in ("promote", "rollback"):
        chosen = (
            reg.promote(db, args.version, reason=args.reason)
            if cmd == "promote"
            else reg.rollback(db, reason=args.reason)
        )
        print(f"{chosen['version']} is now the active model")
        return 0
    for path in reg.export(db, settings, args.version, args.format, args.out):
        print(path)
    return 0


def predict(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.predict import predict_logs

    if not (args.model / "model.onnx").is_file() or not (args.model / "card.json").is_file():
        raise FileNotFoundError(
            2,
            "no model.onnx and card.json (write them with `prepare models export ID -o DIR`)",
            str(args.model),
        )
    report = predict_logs(
        args.model,
        args.logs,
        args.out,
        safe_gait=args.safe_gait,
        hold_s=args.hold_s,
        threshold=args.threshold,
        labels=args.labels,
    )
    if args.json:
        print(json.dumps(report))
    for r in [] if args.json else report:
        print(
            f"{r['log']}: {r['samples']} samples, p_slip ready for {r['ready']}, "
            f"{r['safe_mode_changes']} mode changes -> {r['csv']}\n"
            f"  safe mode at {r['threshold_rule']}"
        )
        if "events" in r:
            e = r["events"]
            print(
                f"  slip events {e['caught']} of {e['events']} caught, {e['false_alarms']} of "
                f"{e['alarms']} alarms false: event P {e['precision']:.2f} R {e['recall']:.2f} "
                f"F {e['f']:.2f} at threshold {e['threshold']:g}"
            )
    return 0
