"""CSV logs: a time column and joint columns named by joint and kind.

Recognised column names (case does not matter):

* time: ``time``, ``t``, ``stamp``, ``timestamp``, ``time(s)``, ``time_s`` (seconds)
  or ``time_ns``, ``stamp_ns``, ``timestamp_ns`` (integer nanoseconds);
* joints: ``<joint>.<kind>`` or ``<joint>_<kind>`` with kind ``position``/``pos``/``q``,
  ``velocity``/``vel``/``dq``, ``effort``/``eff``/``torque``/``tau``; a ``JointPos``/
  ``JointVel``/``JointEff`` prefix (``JointPosFR_hip``); or a bare joint name (position).

Columns that name no joint (IMU, foot forces) are ignored.
"""

from __future__ import annotations

import csv
import re
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from prepare.errors import BadSamples, CorruptLog
from prepare.ingest._decode import JointStates
from prepare.robot import canonical_joint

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
_PREFIX = re.compile(r"^joint(pos|position|vel|velocity|eff|effort|torque|tau)[_.]?(.+)$", re.I)
_SUFFIX = re.compile(r"^(.+?)[._](position|pos|q|velocity|vel|dq|qd|effort|eff|torque|tau)$", re.I)


def _column_kind(column: str, joint_map: dict[str, str] | None) -> tuple[str, str, bool] | None:
    """(source joint name, kind, marked) for a joint-like column, else None."""
    m = _PREFIX.match(column)
    if m:
        return m.group(2), _KIND_WORDS[m.group(1).lower()], True
    m = _SUFFIX.match(column)
    if m:
        return m.group(1), _KIND_WORDS[m.group(2).lower()], True
    if canonical_joint(column, joint_map):
        return column, "position", False
    return None


def _seconds_to_ns(text: str) -> int:
    return int(Decimal(text.strip()) * 1_000_000_000)


def read_csv(path: Path, joint_map: dict[str, str] | None) -> tuple[JointStates, str]:
    """Decode a CSV log into joint states; returns them and the time column used."""
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError:
        raise CorruptLog("the CSV file is not UTF-8 text") from None
    if len(rows) < 2:
        raise BadSamples(
            "the CSV file has a header but no rows" if rows else "the CSV file is empty"
        )
    header = [h.strip() for h in rows[0]]
    time_col, in_ns, joint_cols = _columns(header, joint_map)
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    stamps = np.empty(len(body), np.int64)
    values = np.full((len(body), len(joint_cols)), np.nan)
    for r, row in enumerate(body):
        if len(row) != len(header):
            raise BadSamples(
                f"CSV row {r + 2} has {len(row)} fields, the header has {len(header)}", row=r + 2
            )
        try:
            stamps[r] = int(row[time_col]) if in_ns else _seconds_to_ns(row[time_col])
            for c, i in enumerate(joint_cols):
                values[r, c] = float(row[i]) if row[i].strip() else np.nan
        except (ValueError, InvalidOperation):
            raise BadSamples(
                f"CSV row {r + 2} has a value that is not a number", row=r + 2
            ) from None
    return _to_joint_states(stamps, values, [joint_cols[i] for i in joint_cols]), header[time_col]


def _columns(header: list[str], joint_map: dict[str, str] | None) -> tuple[int, bool, dict]:
    """The header's time column, whether it is in nanoseconds, and its joint columns
    (index: kind)."""
    time_col = next((i for i, h in enumerate(header) if h.lower() in _TIME_S | _TIME_NS), None)
    if time_col is None:
        raise BadSamples(
            f"no time column in the CSV header {header[:8]}; expected one of "
            "time, t, stamp, timestamp, time(s) (seconds) or time_ns (nanoseconds)",
            columns=header,
        )
    in_ns = header[time_col].lower() in _TIME_NS
    joint_cols = {
        i: k
        for i, h in enumerate(header)
        if i != time_col and (k := _column_kind(h, joint_map)) is not None
    }
    if not joint_cols:
        raise BadSamples(
            f"no joint columns in the CSV header {header}; name them like "
            "fl_hx.position, front_left_knee_velocity or JointPosFR_hip",
            columns=header,
        )
    return time_col, in_ns, joint_cols


def _to_joint_states(stamps, values, cols) -> JointStates:
    names: list[str] = []
    for source, _kind, _marked in cols:
        if source not in names:
            names.append(source)
    arrays: list[np.ndarray | None] = []
    for kind in ("position", "velocity", "effort"):
        block = np.full((len(stamps), len(names)), np.nan)
        found = False
        for c, (source, k, _m) in enumerate(cols):
            if k == kind:
                block[:, names.index(source)] = values[:, c]
                found = True
        arrays.append(block if found else None)
    return JointStates(stamps, [(tuple(names), np.arange(len(stamps)), arrays)])
