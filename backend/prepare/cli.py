"""The ``prepare`` command: a thin shell over the library.

Each subcommand parses its arguments, calls one library function and prints
the result; a :class:`~prepare.errors.PrepareError` becomes ``error: <reason>``
on stderr and exit status 1, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from prepare import __version__
from prepare.errors import PrepareError
from prepare.settings import Settings


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="prepare",
        description="PrePARE Annotator: slip labels and slip predictors from "
        "legged-robot logs. Settings come from PREPARE_* environment variables "
        "(see `prepare settings`).",
    )
    p.add_argument("--version", action="version", version=f"prepare {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_pipeline_parsers(sub)
    _add_data_parsers(sub)
    from prepare._cli_models import add_parsers

    add_parsers(sub)
    return p


def _add_pipeline_parsers(sub) -> None:
    """serve, worker and the pipeline's stages: ingest, simulate, detect, windows."""
    s = sub.add_parser(
        "serve", help="start the web app (and a worker) on PREPARE_HOST:PREPARE_PORT"
    )
    s.add_argument("--host", help="address to bind (default: PREPARE_HOST, 127.0.0.1)")
    s.add_argument("--port", type=int, help="port (default: PREPARE_PORT, 8000)")
    s.add_argument("--no-worker", action="store_true", help="do not start a worker process")

    w = sub.add_parser("worker", help="run queued jobs (ingest, ...) until stopped")
    w.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)

    i = sub.add_parser(
        "ingest", help="turn log files (MCAP, ROS 1 .bag, ROS 2 .db3, CSV) into runs"
    )
    i.add_argument("files", nargs="+", metavar="FILE", type=Path, help="log files")
    i.add_argument("--site", help="where the log was recorded (for per-site stats)")
    i.add_argument(
        "--joint-map",
        type=Path,
        metavar="FILE",
        help='JSON {"<name in the log>": "<Spot joint>"} for non-Spot joint names',
    )
    i.add_argument("--json", action="store_true", help="print the result as JSON")
    i.add_argument(
        "--no-detect",
        action="store_true",
        help="do not run detection (and queue the run for review) after ingest",
    )

    m = sub.add_parser(
        "simulate",
        help="write MCAP logs of the Spot model walking in MuJoCo, "
        "with ground-truth slips beside them",
    )
    m.add_argument("--minutes", type=float, required=True, help="simulated minutes to log")
    m.add_argument("--seed", type=int, required=True, help="random seed (same seed, same files)")
    m.add_argument(
        "--terrain",
        default="mixed",
        choices=_terrains(),
        help="ground: mixed patches (default), flat_rock, or one surface everywhere",
    )
    m.add_argument(
        "--sensors",
        default="realistic",
        choices=("realistic", "legacy"),
        help="sensor model: realistic (default; noise, bias, drift, latency, drops, "
        "drawn per log) or legacy (the earlier, kinder one)",
    )
    m.add_argument(
        "--odometry",
        choices=("noisy", "none", "exact"),
        help="force one odometry condition (default: drawn, none in one log of four)",
    )
    m.add_argument("-o", "--out", type=Path, required=True, metavar="DIR", help="output folder")
    m.add_argument("--jobs", type=int, help="processes walking pieces in parallel (default: cores)")
    m.add_argument("--json", action="store_true", help="print the result as JSON")

    d = sub.add_parser("detect", help="score a run and queue its anomalies for review")
    d.add_argument("run_id", type=int, metavar="RUN_ID")
    d.add_argument("--detector", help="stance (default), combined, kinematic or paper")
    group = d.add_mutually_exclusive_group()
    group.add_argument(
        "--contamination",
        type=float,
        help="share of samples flagged (default PREPARE_CONTAMINATION)",
    )
    group.add_argument("--threshold", type=float, help="flag samples scoring above this")
    d.add_argument("--json", action="store_true", help="print the result as JSON")

    w = sub.add_parser("windows", help="print a run's review items (times on the log's clock)")
    w.add_argument("run_id", type=int, metavar="RUN_ID")
    w.add_argument("--json", action="store_true", help="print as JSON")


def _add_data_parsers(sub) -> None:
    """labels, stats, runs and settings."""
    lab = sub.add_parser("labels", help="import or export labels")
    lsub = lab.add_subparsers(dest="labels_command", required=True, metavar="ACTION")
    li = lsub.add_parser(
        "import", help="import labels from CSV: run_id,start_ns,end_ns,verdict[,legs,annotator]"
    )
    li.add_argument("file", type=Path, metavar="FILE.csv")
    le = lsub.add_parser("export", help="export the labels")
    le.add_argument("--format", choices=("csv", "json", "parquet", "mcap"), default="csv")
    le.add_argument("-o", "--out", type=Path, required=True, metavar="FILE")

    st = sub.add_parser("stats", help="effort reduction, review progress, recall, agreement")
    st.add_argument("--json", action="store_true", help="print as JSON")

    r = sub.add_parser("runs", help="list ingested runs")
    r.add_argument("--json", action="store_true", help="print as JSON")

    sub.add_parser("settings", help="print every setting with its value and help")


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        settings = Settings.from_env()
        return _COMMANDS[args.command](args, settings)
    except PrepareError as exc:
        print(f"error: {exc.message}", file=sys.stderr)
        return 1
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def _ingest(args: argparse.Namespace, settings: Settings) -> int:
    from prepare.db import connect
    from prepare.ingest import ingest_file
    from prepare.robot import load_joint_map

    joint_map = load_joint_map(args.joint_map) if args.joint_map else None
    for path in args.files:
        if not path.is_file():
            raise FileNotFoundError(2, "no such file", str(path))
    from prepare._progress import Progress

    db = connect(settings, migrate=True)
    results = []
    for path in args.files:
        show = Progress(f"ingest {path.name}", delay_s=2.0)  # a long ingest only
        try:
            res = ingest_file(
                db, settings, path, site=args.site, joint_map=joint_map, progress=show
            )
        finally:
            show.close()
        r = res.run
        results.append(
            {
                "run_id": r.id,
                "samples": r.samples,
                "duration_s": r.duration_ns / 1e9,
                "signals": r.signals_present,
                "signals_derived": r.signals_derived,
                "format": r.format,
                "existing": res.existing,
                "warnings": r.warnings,
            }
        )
        if not args.no_detect and not res.existing:
            from prepare.jobs import detect_and_queue

            results[-1]["detection"] = detect_and_queue(db, settings, r.id)
        if not args.json:
            state = "already ingested as" if res.existing else "ingested as"
            print(
                f"{path}: {state} run {r.id}: {r.samples} samples, {r.duration_ns / 1e9:.1f} s, "
                f"{len(r.signals_present)} signals"
            )
            for w in r.warnings:
                print(f"  warning: {w}")
    if args.json:
        print(json.dumps(results[0] if len(results) == 1 else results))
    return 0


def _terrains() -> tuple[str, ...]:
    from prepare.simulate._terrain import TERRAINS

    return TERRAINS


def _simulate(args: argparse.Namespace, _settings: Settings) -> int:
    from prepare._progress import Progress
    from prepare.simulate import simulate

    show = Progress("simulate")
    try:
        res = simulate(
            minutes=args.minutes,
            seed=args.seed,
            out_dir=args.out,
            terrain=args.terrain,
            jobs=args.jobs,
            sensors=args.sensors,
            odometry=args.odometry,
            progress=show,
        )
    finally:
        show.close()
    out = {
        "mcap": str(res.mcap),
        "truth": str(res.truth),
        "samples": res.samples,
        "sensors": res.sensors.model,
        "odometry": res.sensors.odometry,
        "slip_share": res.slip_share,
        "falls": res.falls,
        "model": res.model_source,
        "sim_seconds_per_wall_second": round(res.seconds_per_wall_second, 2),
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"wrote {res.mcap} ({res.samples} samples, {res.slip_share:.2%} slip samples, "
            f"{res.falls} falls, {res.sensors.model} sensors, odometry {res.sensors.odometry}, "
            f"Spot model: {res.model_source}) and {res.truth}"
        )
    return 0


def _detect(args: argparse.Namespace, settings: Settings) -> int:
    from prepare.db import connect
    from prepare.jobs import detect_and_queue

    db = connect(settings, migrate=True)
    out = detect_and_queue(
        db,
        settings,
        args.run_id,
        detector=args.detector,
        contamination=args.contamination,
        threshold=args.threshold,
    )
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"run {args.run_id}: {out['items']} review items ({out['detector']}), effort "
            f"reduction {out['effort_reduction']:.1%}, {out['audits']} audit windows, "
            f"{out['doubles']} items for two annotators"
        )
    return 0


def _windows(args: argparse.Namespace, settings: Settings) -> int:
    from prepare.db import connect
    from prepare.detect import get_detection

    det = get_detection(connect(settings, migrate=True), args.run_id)
    items = det.to_dict()["items"]
    if args.json:
        print(json.dumps(items))
    for it in [] if args.json else items:
        print(f"[{it['start_ns']}, {it['end_ns']})  score {it['score']:.3f}")
    return 0


def _labels(args: argparse.Namespace, settings: Settings) -> int:
    from prepare.db import connect
    from prepare.review import export, import_csv

    db = connect(settings, migrate=True)
    if args.labels_command == "import":
        from prepare._training_jobs import maybe_retrain

        out = import_csv(db, args.file.read_text(encoding="utf-8"))
        if maybe_retrain(db, settings):
            print("queued a retraining job for the new labels")
        from prepare._operating import recalibrate_sites

        for job in recalibrate_sites(db, settings):
            print(f"queued job {job}: choose the operating point from the audited slips")
        print(
            f"{args.file}: {out['imported']} of {out['rows']} rows imported "
            "(the rest were there already)"
        )
    else:
        out = export(db, args.format, args.out)
        print(f"wrote {out['records']} records to {out['path']}")
    return 0


def _stats(args: argparse.Namespace, settings: Settings) -> int:
    from prepare.db import connect
    from prepare.stats import compute_stats

    st = compute_stats(connect(settings, migrate=True))
    if args.json:
        print(json.dumps(st))
        return 0
    o = st["overall"]
    er = "-" if o["effort_reduction"] is None else f"{o['effort_reduction']:.1%}"
    rec = o["detector_recall"]
    recall = (
        "not measured yet"
        if rec["estimate"] is None
        else f"{rec['estimate']:.1%} (95% CI {rec['ci95'][0]:.1%}-{rec['ci95'][1]:.1%})"
    )
    print(
        f"{o['runs']} runs, effort reduction {er}, items {o['items_reviewed']} reviewed / "
        f"{o['items_left']} left, {o['confirmed_slips']} confirmed slips, detector recall "
        f"{recall}"
    )
    return 0


def _runs(args: argparse.Namespace, settings: Settings) -> int:
    from prepare.db import connect
    from prepare.ingest import list_runs

    runs = [r.to_dict() for r in list_runs(connect(settings, migrate=True))]
    if args.json:
        print(json.dumps(runs))
    for r in [] if args.json else runs:
        print(
            f"{r['id']:>4}  {r['file_name']:<40} {r['format']:<8} {r['duration_s']:>8.1f} s  "
            f"{r['site'] or '-'}"
        )
    return 0


def _settings(_args: argparse.Namespace, settings: Settings) -> int:
    from prepare.settings import SETTINGS

    for s in SETTINGS:
        print(f"{s.env}={getattr(settings, s.name)}\n    {s.help}")
    return 0


def _worker(args: argparse.Namespace, settings: Settings) -> int:
    from prepare.jobs import run_worker

    print(f"worker: running jobs from {settings.db_path}", flush=True)
    run_worker(settings, parent_pid=args.parent_pid)
    return 0


def _serve(args: argparse.Namespace, settings: Settings) -> int:
    import dataclasses

    import uvicorn

    from prepare.api import create_app

    host, port = args.host or settings.host, args.port or settings.port
    # the app must know the address it is bound to: it picks the default allowed Hosts
    settings = dataclasses.replace(settings, host=host, port=port)
    app = create_app(settings)
    _first_start(settings)
    worker = None
    if settings.worker and not args.no_worker:
        # uvicorn re-raises SIGTERM after shutting down, so `finally` may never run: the worker
        # also watches its parent and stops when serve is gone.
        worker = subprocess.Popen(
            [sys.executable, "-m", "prepare", "worker", "--parent-pid", str(os.getpid())],
            env=os.environ.copy(),
        )
    print(
        f"PrePARE Annotator: http://{host}:{port}/  (data in {settings.data_dir.resolve()})",
        flush=True,
    )
    # The event loop and the thread pool share the GIL; at the default 5 ms switch interval a
    # request that is ready waits up to 5 ms per hand-over while another thread runs.
    sys.setswitchinterval(0.0005)
    try:
        trusted = settings.trusted_proxies.strip()
        uvicorn.run(
            app,
            host=host,
            port=port,
            log_level="warning",
            proxy_headers=bool(trusted),
            forwarded_allow_ips=trusted or None,
        )
    finally:
        if worker is not None:
            worker.terminate()
            worker.wait(timeout=10)
    return 0


def _first_start(settings: Settings) -> None:
    """Print the model in use; on a first start create the admin and queue the demo log."""
    from prepare.auth import ensure_admin
    from prepare.db import connect
    from prepare.jobs import DEMO_MINUTES, queue_demo_if_empty
    from prepare.robot.model import menagerie_dir, model_source

    print(f"Spot model: {model_source()} ({menagerie_dir()[1]})", flush=True)
    db = connect(settings)
    try:
        once = ensure_admin(db)
        job = queue_demo_if_empty(db) if settings.demo else None
    finally:
        db.close()
    if once:
        print(
            f"first start: created user 'admin' with the one-time password {once} (shown "
            "once; change it at first login)",
            flush=True,
        )
    if settings.demo_login:
        print(
            "demo log-in is on: a browser on this machine that opens the app by a loopback "
            "name is logged in as the demo lead, for as long as this process runs "
            "(PREPARE_DEMO_LOGIN=false turns it off)",
            flush=True,
        )
    if job is not None:
        print(
            f"first start: queued job {job} to simulate a {DEMO_MINUTES:g}-minute demo log of "
            "Spot walking and ingest it (PREPARE_DEMO=false skips this)",
            flush=True,
        )


_COMMANDS = {
    "ingest": _ingest,
    "runs": _runs,
    "settings": _settings,
    "worker": _worker,
    "serve": _serve,
    "simulate": _simulate,
    "detect": _detect,
    "windows": _windows,
    "labels": _labels,
    "stats": _stats,
}


def _model_command(name: str):
    def run(args: argparse.Namespace, settings: Settings) -> int:
        from prepare._cli_models import COMMANDS

        return COMMANDS[name](args, settings)

    return run


_COMMANDS.update(
    {
        name: _model_command(name)
        for name in ("train", "sweep", "models", "predict", "backup", "restore", "users")
    }
)
