"""Run arrays on disk and run rows in ``annotations.db``.

Arrays go to ``runs/<sha256>/`` as ``.npy`` files: written into a temporary
folder, then renamed, so a crash never leaves a half-written run.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Literal

import numpy as np
import sqlite_utils
from pydantic import BaseModel, ConfigDict, computed_field

from prepare.db import inserted_id, utcnow
from prepare.errors import NotFound, bounded
from prepare.ingest._align import RunArrays, StoredArrays
from prepare.records import Ns, Stamp
from prepare.robot.joints import DEFAULT_ROBOT

# Each array and its file: the files keep the names the first runs were stored under
# (the tick clock was the "model clock" then), so every stored run still loads.
_ARRAYS = {
    "raw_t_ns": "raw_t_ns",
    "raw_values": "raw_values",
    "tick_t_ns": "model_t_ns",
    "tick_values": "model_values",
    "tick_valid": "model_valid",
    "base_t_ns": "base_t_ns",
    "base_pose": "base_pose",
    "tick_base_pose": "model_base_pose",
    "base_twist": "base_twist",
    "imu_t_ns": "imu_t_ns",
    "imu": "imu",
    "tick_imu": "tick_imu",
    "contact_t_ns": "contact_t_ns",
    "contact": "contact",
}
# runs ingested before these were kept load them as empty
_ADDED_LATER = {
    "base_twist": (0, 6),
    "imu_t_ns": (0,),
    "imu": (0, 10),
    "tick_imu": (0, 6),
    "contact_t_ns": (0,),
    "contact": (0, 4),
}


def runs_dir(data_dir: Path) -> Path:
    return data_dir / "runs"


def write_arrays(data_dir: Path, key: str, arrays: RunArrays) -> Path:
    """Write a run's arrays under its :func:`arrays_key`."""
    root = runs_dir(data_dir)
    root.mkdir(parents=True, exist_ok=True)
    final = root / key
    tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=root))
    try:
        for name, stem in _ARRAYS.items():
            np.save(tmp / f"{stem}.npy", getattr(arrays, name))
        if final.exists():
            shutil.rmtree(final)  # left by a crash between rename and row insert
        os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def load_arrays(data_dir: Path, run: Run | str, *, mmap: bool = True) -> StoredArrays:
    """The stored arrays of a run, or of an arrays key (:attr:`Run.arrays_key`; a Spot
    run's is its sha256), memory-mapped unless ``mmap=False``."""
    key = run if isinstance(run, str) else run.arrays_key
    folder = runs_dir(data_dir) / key
    if not folder.is_dir():
        raise NotFound(f"the arrays of run {key[:12]} are missing from {folder}")
    if mmap:
        # the review page asks for each item's signals, cues and replay: map the files once.
        # A run's arrays are written once under its hash; a re-ingest makes a new folder.
        st = folder.stat()
        return _mapped(str(folder), st.st_ino, st.st_mtime_ns)
    return _read(folder, None)


@functools.lru_cache(maxsize=8)
def _mapped(folder: str, inode: int, mtime_ns: int) -> StoredArrays:
    return _read(Path(folder), "r")


def _read(folder: Path, mode: Literal["r"] | None) -> StoredArrays:
    out = {}
    for name, stem in _ARRAYS.items():
        path = folder / f"{stem}.npy"
        if name in _ADDED_LATER and not path.exists():
            out[name] = np.zeros(_ADDED_LATER[name])
        else:
            out[name] = np.load(path, mmap_mode=mode)
    return StoredArrays(**out)


def sweep_orphans(db: sqlite_utils.Database, data_dir: Path) -> list[str]:
    """Remove array folders without a run row (a crash mid-ingest); return their names."""
    root = runs_dir(data_dir)
    if not root.is_dir():
        return []
    known = {
        arrays_key(r["sha256"], r["robot"]) for r in db.query("SELECT sha256, robot FROM runs")
    }
    removed = []
    for child in root.iterdir():
        if child.name not in known:
            shutil.rmtree(child, ignore_errors=True)
            removed.append(child.name)
    return removed


RUN_EXAMPLE: dict[str, Any] = {
    "id": 1,
    "sha256": "9f2c41d0e1",
    "file_name": "cave-walk.mcap",
    "format": "mcap",
    "site": "ice hall",
    "source_topic": "/joint_states",
    "samples": 9000,
    "start_ns": 1_700_000_000_000_000_000,
    "end_ns": 1_700_000_180_000_000_000,
    "duration_ns": 180_000_000_000,
    "model_clock_ns": 20_000_000,
    "model_samples": 9000,
    "signals_present": ["fl_hx.position", "fl_hx.velocity", "fl_hx.effort"],
    "signals_derived": [],
    "has_base_pose": True,
    "warnings": [],
    "status": "ready",
    "created_at": "2026-12-16T10:00:00Z",
    "robot_model": "menagerie",
    "robot": "boston_dynamics_spot",
    "robot_sha256": "5d1c0b7e2a",
    "joint_names": {"fl_hx": "front_left_hip_x"},
    "duration_s": 180.0,
}


def arrays_key(sha256: str, robot: str) -> str:
    """The folder of a run's arrays: its file's sha256, with the robot beside it for any
    robot but Spot (whose runs were stored before robots were told apart)."""
    return sha256 if robot == DEFAULT_ROBOT else f"{sha256}.{robot}"


class Run(BaseModel):
    """A run: the row of ``runs`` with its JSON columns decoded, and as the API shows it,
    with its duration in seconds too. One declaration for the stage and the API."""

    model_config = ConfigDict(
        frozen=True, extra="forbid", json_schema_extra={"examples": [RUN_EXAMPLE]}
    )

    id: int
    sha256: str
    file_name: str
    format: str
    site: str | None
    source_topic: str | None
    samples: int
    start_ns: Ns
    end_ns: Ns
    duration_ns: int
    model_clock_ns: int
    model_samples: int
    signals_present: list[str]
    signals_derived: list[str]
    has_base_pose: bool
    warnings: list[str]
    status: str
    created_at: Stamp
    robot_model: str
    robot: str  # prepare.robot.ROBOTS: part of the run's identity with its sha256
    robot_sha256: str | None  # the robot's model file in use (None: the built-in fallback)
    joint_names: dict[str, str]  # canonical joint -> its name in the log, for display

    @property
    def arrays_key(self) -> str:
        return arrays_key(self.sha256, self.robot)

    @computed_field  # type: ignore[prop-decorator]  # pydantic's documented pattern
    @property
    def duration_s(self) -> float:
        return self.duration_ns / 1e9

    @classmethod
    def from_row(cls, row: dict[str, Any]) -> Run:
        row = dict(row)
        for key in ("signals_present", "signals_derived", "warnings", "joint_names"):
            row[key] = json.loads(row[key])
        row["has_base_pose"] = bool(row["has_base_pose"])
        return cls(**row)

    def to_dict(self) -> dict[str, Any]:
        """As JSON would have it (the API's body of a run)."""
        return self.model_dump()


def insert_run(
    db: sqlite_utils.Database,
    *,
    sha256: str,
    file_name: str,
    fmt: str,
    site: str | None,
    source_topic: str,
    arrays: RunArrays,
    model_clock_ns: int,
    robot_model: str,
    robot: str = DEFAULT_ROBOT,
    robot_sha256: str | None = None,
    joint_names: dict[str, str] | None = None,
) -> Run:
    t = arrays.raw_t_ns
    row = {
        "sha256": sha256,
        "file_name": file_name,
        "format": fmt,
        "site": site,
        "source_topic": source_topic,
        "samples": int(len(t)),
        "start_ns": int(t[0]),
        "end_ns": int(t[-1]) + 1,
        "duration_ns": int(t[-1] - t[0]),
        "model_clock_ns": model_clock_ns,
        "model_samples": int(len(arrays.tick_t_ns)),
        "signals_present": json.dumps(arrays.signals_present),
        "signals_derived": json.dumps(arrays.signals_derived),
        "has_base_pose": int(len(arrays.base_t_ns) >= 2),
        "warnings": json.dumps(bounded(arrays.warnings, chars=1000)),
        "status": "ready",
        "created_at": utcnow(),
        "robot_model": robot_model,
        "robot": robot,
        "robot_sha256": robot_sha256,
        "joint_names": json.dumps(joint_names or {}),
    }
    cur = db.execute(
        f"INSERT INTO runs ({', '.join(row)}) VALUES ({', '.join('?' * len(row))})",
        list(row.values()),
    )
    return get_run(db, inserted_id(cur))


def get_run(db: sqlite_utils.Database, run_id: int) -> Run:
    """One run; NotFound when there is none."""
    rows = list(db.query("SELECT * FROM runs WHERE id = ?", [run_id]))
    if not rows:
        raise NotFound(f"run {run_id} does not exist", run_id=run_id)
    return Run.from_row(rows[0])


def find_run_by_sha(db: sqlite_utils.Database, sha256: str, robot: str | None = None) -> Run | None:
    """The run of this file for ``robot``; without one, the file's only run (None when it has
    none, or runs for several robots: the caller must say which)."""
    if robot is not None:
        rows = list(db.query("SELECT * FROM runs WHERE sha256 = ? AND robot = ?", [sha256, robot]))
    else:
        rows = list(db.query("SELECT * FROM runs WHERE sha256 = ? LIMIT 2", [sha256]))
    return Run.from_row(rows[0]) if len(rows) == 1 else None


def list_runs(
    db: sqlite_utils.Database, *, after: int | None = None, limit: int | None = None
) -> list[Run]:
    """Every run, oldest first; with ``limit``, at most that many with ids past ``after``."""
    sql = "SELECT * FROM runs WHERE id > ? ORDER BY id" + ("" if limit is None else " LIMIT ?")
    args = [-1 if after is None else after] + ([] if limit is None else [limit])
    return [Run.from_row(r) for r in db.query(sql, args)]
