"""CSV logs: a time column, joint columns named by joint and kind, and optionally the body
IMU and the foot-contact sensors (:mod:`prepare.ingest._sensors`).

Recognised column names (case does not matter):

* time: ``time``, ``t``, ``stamp``, ``timestamp``, ``time(s)``, ``time_s`` (seconds)
  or ``time_ns``, ``stamp_ns``, ``timestamp_ns`` (integer nanoseconds);
* joints: ``<joint>.<kind>`` or ``<joint>_<kind>`` with kind ``position``/``pos``/``q``,
  ``velocity``/``vel``/``dq``, ``effort``/``eff``/``torque``/``tau``; a ``JointPos``/
  ``JointVel``/``JointEff`` prefix (``JointPosFR_hip``); or a bare joint name (position);
* IMU: ``imu_wx imu_wy imu_wz imu_ax imu_ay imu_az`` (``imu_qw ... imu_qz``), or the Go1
  export's ``BaseWx ... BaseAz``; foot contact: ``FR_Force`` ... or ``fl_contact`` ...

Any other column is skipped. The file is read row by row, keeping the needed columns only,
and the header is matched in one pass: memory follows the kept columns, time the file.
"""

from __future__ import annotations

import csv
import dataclasses
import re
from array import array
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from prepare.errors import BadSamples, CorruptLog
from prepare.ingest._decode import JointStates
from prepare.ingest._sensors import IMU_FIELDS, NO_CONTACT, NO_IMU, sensor_column
from prepare.robot import LEGS, canonical_joint

MAX_COLUMNS = 20_000  # a wide export with IMU, force and diagnostics has about a thousand
_TIME_S = {"time", "t", "stamp", "timestamp", "time(s)", "time_s", "times", "sec", "seconds"}
_TIME_NS = {"time_ns", "stamp_ns", "timestamp_ns", "t_ns"}
_KIND_WORDS = {
    "position": "position",
    "pos": "position",
    "q": "position",
    "velocity": "velocity",
    "vel": "velocity",
    "dq": "velocity",
    "qd": "velocity",
    "effort": "effort",
    "eff": "effort",
    "torque": "effort",
    "tau": "effort",
}
_KINDS = ("position", "velocity", "effort")
_PREFIX = re.compile(r"^joint(pos|position|vel|velocity|eff|effort|torque|tau)[_.]?(.+)$", re.I)
_SUFFIX = re.compile(r"^(.+?)[._](position|pos|q|velocity|vel|dq|qd|effort|eff|torque|tau)$", re.I)


@dataclasses.dataclass(frozen=True)
class CsvLog:
    """What a CSV log holds: its joint states, the time column read, and its sensors."""

    states: JointStates
    time_column: str
    imu: np.ndarray  # (N, 10) at the joint stamps, or (0, 10)
    contact: np.ndarray  # (N, 4) at the joint stamps, or (0, 4)


@dataclasses.dataclass(frozen=True)
class _Columns:
    """The header's needed columns: where each is and what it fills."""

    time: int
    in_ns: bool
    joints: list[tuple[int, str, str]]  # (column, source joint name, kind)
    imu: list[tuple[int, int]]  # (column, IMU field)
    contact: list[tuple[int, int]]  # (column, leg)

    @property
    def read(self) -> list[int]:
        return (
            [c for c, *_ in self.joints] + [c for c, _ in self.imu] + [c for c, _ in self.contact]
        )


def _column_kind(column: str, joint_map: dict[str, str] | None) -> tuple[str, str] | None:
    """(source joint name, kind) for a joint-like column, else None."""
    m = _PREFIX.match(column)
    if m:
        return m.group(2), _KIND_WORDS[m.group(1).lower()]
    m = _SUFFIX.match(column)
    if m:
        return m.group(1), _KIND_WORDS[m.group(2).lower()]
    if canonical_joint(column, joint_map):
        return column, "position"
    return None


def _seconds_to_ns(text: str) -> int:
    return int(Decimal(text.strip()) * 1_000_000_000)


def read_csv(path: Path, joint_map: dict[str, str] | None) -> CsvLog:
    """Decode a CSV log into joint states and its sensors at the same stamps."""
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = csv.reader(f)
            header = [h.strip() for h in next(rows, [])]
            if not header:
                raise BadSamples("the CSV file is empty")
            if len(header) > MAX_COLUMNS:
                raise BadSamples(
                    f"the CSV header has {len(header)} columns; at most {MAX_COLUMNS} are read "
                    "(a log's joints, IMU and foot sensors need a few dozen)",
                    columns=len(header),
                    max_columns=MAX_COLUMNS,
                )
            cols = _columns(header, joint_map)
            stamps, kept = _rows(rows, cols, len(header))
    except UnicodeDecodeError:
        raise CorruptLog("the CSV file is not UTF-8 text") from None
    except csv.Error as exc:
        raise CorruptLog(f"the CSV file cannot be parsed: {exc}") from None
    if len(stamps) == 0:
        raise BadSamples("the CSV file has a header but no rows")
    values = np.frombuffer(kept, float).reshape(len(stamps), len(cols.read))
    return _assemble(stamps, values, cols, header[cols.time])


def _rows(rows, cols: _Columns, width: int) -> tuple[np.ndarray, array]:
    """Stamps and the kept columns' values, row-major, from a row iterator past the header."""
    stamps, kept, read = array("q"), array("d"), cols.read
    for r, row in enumerate(rows, start=2):
        if not any(c.strip() for c in row):
            continue
        if len(row) != width:
            raise BadSamples(f"CSV row {r} has {len(row)} fields, the header has {width}", row=r)
        try:
            cell = row[cols.time]
            stamps.append(int(cell) if cols.in_ns else _seconds_to_ns(cell))
            kept.extend(float(row[i]) if row[i].strip() else np.nan for i in read)
        except (ValueError, InvalidOperation):
            raise BadSamples(f"CSV row {r} has a value that is not a number", row=r) from None
    return np.frombuffer(stamps, np.int64), kept


def _columns(header: list[str], joint_map: dict[str, str] | None) -> _Columns:
    """The header's time column, whether it is in nanoseconds, and the columns to read."""
    time_col = next((i for i, h in enumerate(header) if h.lower() in _TIME_S | _TIME_NS), None)
    if time_col is None:
        raise BadSamples(
            f"no time column in the CSV header {header[:8]}; expected one of "
            "time, t, stamp, timestamp, time(s) (seconds) or time_ns (nanoseconds)",
            columns=header[:50],
        )
    joints: list[tuple[int, str, str]] = []
    imu: list[tuple[int, int]] = []
    contact: list[tuple[int, int]] = []
    for i, h in enumerate(header):
        if i == time_col:
            continue
        if (sensor := sensor_column(h)) is not None:
            (imu if sensor[0] == "imu" else contact).append((i, sensor[1]))
        elif (kind := _column_kind(h, joint_map)) is not None:
            joints.append((i, *kind))
    if not joints:
        raise BadSamples(
            f"no joint columns in the CSV header {header[:50]}; name them like "
            "fl_hx.position, front_left_knee_velocity or JointPosFR_hip",
            columns=header[:50],
        )
    return _Columns(time_col, header[time_col].lower() in _TIME_NS, joints, imu, contact)


def _assemble(stamps: np.ndarray, values: np.ndarray, cols: _Columns, time_name: str) -> CsvLog:
    names: dict[str, int] = {}  # each source joint's place, in the order first seen
    for _c, source, _k in cols.joints:
        names.setdefault(source, len(names))
    blocks: list[np.ndarray | None] = [None, None, None]
    for k, (_c, source, kind) in enumerate(cols.joints):
        slot = _KINDS.index(kind)
        if blocks[slot] is None:
            blocks[slot] = np.full((len(stamps), len(names)), np.nan)
        blocks[slot][:, names[source]] = values[:, k]  # type: ignore[index]
    states = JointStates(stamps, [(tuple(names), np.arange(len(stamps)), blocks)])
    at = len(cols.joints)
    imu = _scatter(values, at, cols.imu, len(IMU_FIELDS)) if cols.imu else NO_IMU
    at += len(cols.imu)
    contact = _scatter(values, at, cols.contact, len(LEGS)) if cols.contact else NO_CONTACT
    return CsvLog(states, time_name, imu, contact)


def _scatter(values: np.ndarray, at: int, targets: list[tuple[int, int]], width: int):
    out = np.full((len(values), width), np.nan)
    for k, (_c, field) in enumerate(targets):
        out[:, field] = values[:, at + k]
    return out
