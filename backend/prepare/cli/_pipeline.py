"""The pipeline's commands: ingest, simulate, detect, windows."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from prepare._progress import Progress
from prepare.robot import load_joint_map
from prepare.settings import ROBOT_NAMES, Settings


def add_commands(sub, commands: dict) -> None:
    """Add this module's sub-commands to ``sub`` and their functions to ``commands``."""
    _add_ingest(sub)
    _add_simulate(sub)
    _add_detect(sub)
    _add_windows(sub)
    commands.update(
        {
            "ingest": _ingest,
            "simulate": _simulate,
            "detect": _detect,
            "windows": _windows,
            "tracks": _tracks,
            "release": _release,
        }
    )


def _add_ingest(sub) -> None:
    i = sub.add_parser(
        "ingest", help="turn log files (MCAP, ROS 1 .bag, ROS 2 .db3, CSV) into runs"
    )
    i.add_argument("files", nargs="+", metavar="FILE", type=Path, help="log files")
    i.add_argument("--site", help="where the log was recorded (for per-site stats)")
    i.add_argument(
        "--joint-map",
        type=Path,
        metavar="FILE",
        help='JSON {"<name in the log>": "<joint>"} for names no known robot uses',
    )
    i.add_argument(
        "--robot",
        choices=ROBOT_NAMES,
        help="the robot that wrote the log (default: PREPARE_ROBOT, else the one whose "
        "naming its joint names use)",
    )
    i.add_argument("--json", action="store_true", help="print the result as JSON")
    i.add_argument(
        "--no-detect",
        action="store_true",
        help="do not run detection (and queue the run for review) after ingest",
    )


def _add_simulate(sub) -> None:
    m = sub.add_parser(
        "simulate",
        help="write MCAP logs of a robot (Spot, or the Unitree Go1) walking in MuJoCo, "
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
    m.add_argument(
        "--controller",
        default="trot",
        choices=_controllers(),
        help="walking controller: trot (default) or walk (slower, longer stance, crouched: "
        "three or four feet down much of the time)",
    )
    m.add_argument(
        "--robot",
        default="boston_dynamics_spot",
        choices=ROBOT_NAMES,
        help="the robot: boston_dynamics_spot (default) or unitree_go1 (Menagerie's model, "
        "needs MENAGERIE_ROOT; torque motors under a PD loop, the walk scaled to its legs)",
    )
    m.add_argument(
        "--no-imu",
        action="store_true",
        help="log no body IMU (/imu, 250 Hz, realistic sensors only); with --odometry none: "
        "the forced 'neither' condition",
    )
    m.add_argument("-o", "--out", type=Path, required=True, metavar="DIR", help="output folder")
    m.add_argument("--jobs", type=int, help="processes walking pieces in parallel (default: cores)")
    m.add_argument("--json", action="store_true", help="print the result as JSON")


def _add_detect(sub) -> None:
    d = sub.add_parser("detect", help="score a run and queue its anomalies for review")
    d.add_argument("run_id", type=int, metavar="RUN_ID")
    d.add_argument("--detector", help="stance (default), combined, kinematic or paper")
    group = d.add_mutually_exclusive_group()
    group.add_argument(
        "--contamination",
        type=float,
        help="share of samples flagged (the default of paper, kinematic and combined: "
        "PREPARE_CONTAMINATION)",
    )
    group.add_argument(
        "--threshold",
        type=float,
        help="flag samples scoring above this; for stance a speed in m/s above the run's "
        "noise floor (default PREPARE_SLIP_CUE_MPS)",
    )
    d.add_argument("--json", action="store_true", help="print the result as JSON")


def _add_windows(sub) -> None:
    w = sub.add_parser("windows", help="print a run's review items (times on the log's clock)")
    w.add_argument("run_id", type=int, metavar="RUN_ID")
    w.add_argument("--json", action="store_true", help="print as JSON")
    t = sub.add_parser(
        "tracks",
        help="write detection's foot tracks of a run as CSV, one row a tick: stance and "
        "ground speed of each foot and the reference used",
    )
    t.add_argument("run_id", type=int, metavar="RUN_ID")
    t.add_argument("-o", "--output", type=Path, metavar="FILE", help="CSV file (default: stdout)")
    r = sub.add_parser(
        "release",
        help="put a run's candidates that wait past the review budget "
        "(PREPARE_MIN_EFFORT_REDUCTION) into the queue",
    )
    r.add_argument("run_id", type=int, metavar="RUN_ID")


def _ingest(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.jobs import ingest_then_detect

    joint_map = load_joint_map(args.joint_map) if args.joint_map else None
    for path in args.files:
        if not path.is_file():
            raise FileNotFoundError(2, "no such file", str(path))
    db = connect(settings, migrate=True)
    results = []
    for path in args.files:
        show = Progress(f"ingest {path.name}", delay_s=2.0)  # a long ingest only
        try:
            res, done = ingest_then_detect(
                db,
                settings,
                path,
                detect="no" if args.no_detect else "now",
                site=args.site,
                joint_map=joint_map,
                robot=args.robot,
                progress=show,
            )
        finally:
            show.close()
        results.append(_ingested(res, done))
        if not args.json:
            _print_ingested(path, res.run, res.existing)
    if args.json:
        print(json.dumps(results[0] if len(results) == 1 else results))
    return 0


def _ingested(res, done: dict) -> dict:
    """What ``--json`` prints of one ingested file."""
    r = res.run
    out = {
        "run_id": r.id,
        "samples": r.samples,
        "duration_s": r.duration_ns / 1e9,
        "signals": r.signals_present,
        "signals_derived": r.signals_derived,
        "format": r.format,
        "robot": r.robot,
        "existing": res.existing,
        "warnings": r.warnings,
    }
    if "detection" in done:
        out["detection"] = done["detection"]
    return out


def _print_ingested(path: Path, r, existing: bool) -> None:
    state = "already ingested as" if existing else "ingested as"
    print(
        f"{path}: {state} run {r.id}: {r.samples} samples, {r.duration_ns / 1e9:.1f} s, "
        f"{len(r.signals_present)} signals"
    )
    for w in r.warnings:
        print(f"  warning: {w}")


def _controllers() -> tuple[str, ...]:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.simulate import CONTROLLERS

    return CONTROLLERS


def _terrains() -> tuple[str, ...]:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.simulate import TERRAINS

    return TERRAINS


def _simulate(args: argparse.Namespace, _settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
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
            controller=args.controller,
            imu=not args.no_imu,
            robot=args.robot,
            progress=show,
        )
    finally:
        show.close()
    out = {
        "mcap": str(res.mcap),
        "truth": str(res.truth),
        "samples": res.samples,
        "robot": args.robot,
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
    # here, not at the top: `prepare --help` loads none of the pipeline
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
            + (f"; {out['held']} more wait past the review budget" if out["held"] else "")
        )
        if out.get("cue"):
            print(f"  {out['cue']['meaning']}")
    return 0


def _tracks(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.detect import write_tracks_csv

    db = connect(settings, migrate=True)
    if args.output is None:
        write_tracks_csv(db, settings, args.run_id, sys.stdout)
        return 0
    part = args.output.with_name(args.output.name + ".part")  # a whole file, or none
    try:
        with part.open("w", newline="") as f:
            rows = write_tracks_csv(db, settings, args.run_id, f)
        part.replace(args.output)
    finally:
        part.unlink(missing_ok=True)
    print(f"run {args.run_id}: {rows} ticks -> {args.output}")
    return 0


def _release(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.detect import get_detection, release_held

    db = connect(settings, migrate=True)
    waiting = len(get_detection(db, args.run_id).held)
    det = release_held(db, args.run_id)
    print(
        f"run {args.run_id}: released {waiting} items; {len(det.items)} in the queue, "
        f"effort reduction {det.effort_reduction:.2f}"
    )
    return 0


def _windows(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.detect import get_detection

    det = get_detection(connect(settings, migrate=True), args.run_id)
    items = det.to_dict()["items"]
    if args.json:
        print(json.dumps(items))
    for it in [] if args.json else items:
        print(f"[{it['start_ns']}, {it['end_ns']})  score {it['score']:.3f}")
    return 0
