"""Ingest: log files -> runs (aligned arrays of Spot's 36 signals on two clocks).

>>> from prepare.ingest import sniff_format
>>> sniff_format(b"\\x89MCAP0\\r\\n...", "log.mcap")
'mcap'

The public entry point is :func:`ingest_file`; :func:`read_log` decodes a file
without storing anything.
"""

from __future__ import annotations

import dataclasses
import hashlib
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import sqlite_utils

from prepare.errors import CorruptLog, FileTooLarge, UnknownRobot, UnsupportedFormat
from prepare.ingest._align import RunArrays, align, tick_clock
from prepare.ingest._assemble import LogData, assemble, to_signals
from prepare.ingest._bounded import DEFAULT_RATIO
from prepare.ingest._csv import read_csv
from prepare.ingest._sources import Contents
from prepare.ingest._store import (
    Run,
    StoredArrays,
    arrays_key,
    find_run_by_sha,
    get_run,
    insert_run,
    list_runs,
    load_arrays,
    sweep_orphans,
    write_arrays,
)
from prepare.robot.robots import describe, model_sha256, pick_robot
from prepare.robot.spot import menagerie_dir, model_source
from prepare.settings import Settings

model_clock = tick_clock  # the name it had before "tick" (the glossary's alias)

__all__ = [
    "FORMATS",
    "IngestResult",
    "LogData",
    "Run",
    "RunArrays",
    "StoredArrays",
    "get_run",
    "ingest_file",
    "list_runs",
    "load_arrays",
    "model_clock",
    "read_log",
    "sha256_file",
    "sniff_format",
    "sweep_orphans",
    "tick_clock",
]

FORMATS = ("mcap", "ros1bag", "ros2db3", "csv")
Progress = Callable[[float, str], None]

_MAGIC = {b"\x89MCAP0\r\n": "mcap", b"#ROSBAG V2.0": "ros1bag", b"SQLite format 3\x00": "ros2db3"}


def sniff_format(head: bytes, file_name: str) -> str:
    """The format of a log from its first bytes (and, for CSV, its text)."""
    for magic, fmt in _MAGIC.items():
        if head.startswith(magic):
            return fmt
    if head.startswith(b"\x89MCAP"):
        raise UnsupportedFormat(
            f"{file_name!r} is an MCAP file of an unknown major version ({head[:8]!r})"
        )
    try:
        first_line = head.decode("utf-8").splitlines()[0] if head else ""
    except UnicodeDecodeError:
        first_line = ""
    if "," in first_line and "\x00" not in first_line:
        return "csv"
    raise UnsupportedFormat(
        f"{file_name!r} is not a log this tool reads: expected MCAP, a ROS 1 .bag, a ROS 2 .db3 or "
        f"a CSV with a header (its first bytes are {head[:16]!r})",
        file_name=file_name,
    )


def sha256_file(path: Path) -> str:
    """The SHA-256 hex digest of a file, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with path.open("rb") as f:
        while chunk := f.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def read_log(
    path: Path,
    *,
    joint_map: dict[str, str] | None = None,
    file_name: str | None = None,
    inflate_ratio: float = DEFAULT_RATIO,
) -> LogData:
    """Decode a log file into :class:`LogData`; raises an :class:`IngestError` subclass.
    No container may decompress to more than ``inflate_ratio`` times the file's size."""
    path = Path(path)
    name = file_name or path.name
    with path.open("rb") as f:
        head = f.read(4096)
    fmt = sniff_format(head, name)
    if fmt == "csv":
        csv_log = read_csv(path, joint_map)
        warnings: list[str] = []
        names: dict[str, str] = {}
        stamps = csv_log.states.stamps_ns
        values = to_signals(csv_log.states, joint_map, warnings, names)
        return LogData(
            "csv",
            "",
            stamps,
            values,
            np.zeros(0, np.int64),
            np.zeros((0, 7)),
            warnings,
            joint_names=names,
            imu_stamps_ns=stamps if len(csv_log.imu) else np.zeros(0, np.int64),
            imu=csv_log.imu,
            contact_stamps_ns=stamps if len(csv_log.contact) else np.zeros(0, np.int64),
            contact=csv_log.contact,
        )
    contents = _read_container(path, fmt, inflate_ratio)
    return assemble(contents, joint_map)


def _read_container(path: Path, fmt: str, ratio: float) -> Contents:
    if fmt == "mcap":
        # here, not at the top: keeps mcap out of start-up
        from prepare.ingest._mcap import read_mcap

        return read_mcap(path, inflate_ratio=ratio)
    # here, not at the top: keeps mcap out of start-up
    from prepare.ingest._bags import read_db3, read_ros1_bag

    reader = read_db3 if fmt == "ros2db3" else read_ros1_bag
    return reader(path, inflate_ratio=ratio)


@dataclasses.dataclass(frozen=True)
class IngestResult:
    run: Run
    existing: bool  # the same file (sha256) had been ingested before


def ingest_file(
    db: sqlite_utils.Database,
    settings: Settings,
    path: Path,
    *,
    file_name: str | None = None,
    site: str | None = None,
    joint_map: dict[str, str] | None = None,
    robot: str | None = None,
    progress: Progress | None = None,
) -> IngestResult:
    """Turn one log file into a run for one robot, or return the run it already is (the same
    sha256 and robot). The robot is ``robot``, else the site's (``PREPARE_ROBOT``), else the
    one whose naming the log's joint names use (:func:`prepare.robot.robots.pick_robot`)."""
    path = Path(path)
    report = progress or (lambda _f, _s: None)
    name = file_name or path.name
    size = path.stat().st_size
    if size > settings.max_upload_bytes:
        raise FileTooLarge(
            f"{name!r} is {size} bytes; the limit (PREPARE_MAX_UPLOAD_BYTES) is "
            f"{settings.max_upload_bytes}",
            size=size,
        )
    wanted = robot or settings.robot
    requested = describe(wanted).name if wanted else None
    report(0.02, "hashing")
    sha = sha256_file(path)
    existing = find_run_by_sha(db, sha, requested)
    if existing is not None:
        return IngestResult(existing, True)
    log, arrays = _decode(path, name, settings, joint_map, report)
    chosen = pick_robot(list(log.joint_names.values()), requested)
    existing = find_run_by_sha(db, sha, chosen)
    if existing is not None:
        return IngestResult(existing, True)
    source = _model_source(chosen)
    report(0.85, "writing")
    folder = write_arrays(settings.data_dir, arrays_key(sha, chosen), arrays)
    try:
        run = insert_run(
            db,
            sha256=sha,
            file_name=name,
            fmt=log.format,
            site=site,
            source_topic=log.source_topic,
            arrays=arrays,
            model_clock_ns=settings.tick_ns,
            robot_model=source,
            robot=chosen,
            robot_sha256=model_sha256(chosen) if source == "menagerie" else None,
            joint_names=log.joint_names,
        )
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    report(1.0, "done")
    return IngestResult(run, False)


def _model_source(robot: str) -> str:
    """Where the robot's model comes from; a robot without a built-in model needs Menagerie's
    (its kinematics are read from it), so without it nothing is written."""
    source = model_source(robot=robot)
    if source == "fallback" and not describe(robot).fallback:
        raise UnknownRobot(
            f"the model of {robot} is not available here ({menagerie_dir(robot)[1]}); set "
            "MENAGERIE_ROOT to a Menagerie copy that has it",
            robot=robot,
        )
    return source


def _decode(path: Path, name: str, settings: Settings, joint_map, report) -> tuple:
    """The log's messages and their arrays on the model clock."""
    report(0.1, "decoding")
    try:
        log = read_log(
            path, joint_map=joint_map, file_name=name, inflate_ratio=settings.max_inflate_ratio
        )
    except (MemoryError, RecursionError) as exc:
        raise CorruptLog(f"{name!r} cannot be decoded: {type(exc).__name__}") from None
    report(0.7, "aligning")
    arrays = align(
        log,
        period_ns=settings.tick_ns,
        max_gap_ns=settings.max_gap_ms * 1_000_000,
        max_bad_fraction=settings.max_bad_fraction,
    )
    return log, arrays
