"""The body IMU and the foot-contact sensors: decoded beside the joint states, kept at their
own rate, and cleaned as joint states are (bad samples dropped with a warning on the run).

* IMU: ``sensor_msgs/Imu`` (ROS 2 CDR, ROS 1, JSON), or CSV columns ``imu_wx imu_wy imu_wz
  imu_ax imu_ay imu_az`` (optionally ``imu_qw imu_qx imu_qy imu_qz``) or the Go1 export's
  ``BaseWx ... BaseAz``. Stored as (K, 10): gyro [rad/s], accelerometer [m/s^2], both in the
  body frame, and the orientation ``qw qx qy qz`` (NaN where the IMU gives none: ROS says so
  with ``orientation_covariance[0] = -1``).
* Foot contact: Unitree's ``unitree_legged_msgs/LowState`` (``foot_force``, raw counts, feet
  FR FL RR RL) and Spot's ``spot_msgs/FootStateArray`` (``states[].contact``: 1 made, else
  not; feet fl fr hl hr), stamped by the log (neither has a header), decoded from the schema
  the log carries; CSV columns ``<leg>_Force`` (legs FL FR RL RR) or ``<leg>_contact`` /
  ``<leg>_force`` (legs fl fr hl hr). Stored (C, 4) in LEGS order as the log gives them.
"""

from __future__ import annotations

import json
import re
import struct

import numpy as np

from prepare.errors import CorruptLog, UndecodableEncoding
from prepare.ingest._decode import schema_decoder
from prepare.ingest._sources import Channel, Contents
from prepare.robot.joints import LEGS, UNITREE_LEGS

IMU_FIELDS = ("wx", "wy", "wz", "ax", "ay", "az", "qw", "qx", "qy", "qz")
NO_IMU = np.zeros((0, len(IMU_FIELDS)))
NO_CONTACT = np.zeros((0, len(LEGS)))
# the Go1 CSV export's names of the same fields
_GO1_IMU = {f"base{f}": f for f in IMU_FIELDS[:6]}
_CONTACT = re.compile(r"^(fl|fr|hl|hr|rl|rr)[_.](force|contact)$", re.I)


def sensor_column(name: str) -> tuple[str, int] | None:
    """``("imu", field index)`` or ``("contact", leg index)`` for a CSV column, else None.

    >>> sensor_column("BaseWz"), sensor_column("imu_ax"), sensor_column("RL_Force")
    (('imu', 2), ('imu', 3), ('contact', 2))
    """
    key = name.strip().lower()
    field = _GO1_IMU.get(key) or (key[4:] if key.startswith("imu_") else None)
    if field in IMU_FIELDS:
        return "imu", IMU_FIELDS.index(field)
    m = _CONTACT.match(key)
    if m:
        leg = UNITREE_LEGS.get(m.group(1).upper(), m.group(1))
        return "contact", LEGS.index(leg)
    return None


def parse_imu(buf: bytes, encoding: str) -> tuple[int, np.ndarray]:
    """Stamp [ns] and ``(wx wy wz ax ay az qw qx qy qz)`` of one sensor_msgs/Imu."""
    try:
        if encoding == "json":
            return _imu_json(json.loads(buf))
        cdr = encoding == "cdr"
        if encoding not in ("cdr", "ros1"):
            raise UndecodableEncoding(f"IMU encoding {encoding!r} cannot be decoded")
        e = ("<" if buf[1] == 1 else ">") if cdr else "<"
        base = 4 if cdr else 0
        pos = base + (0 if cdr else 4)  # ROS 1 headers start with a seq
        sec, nsec = struct.unpack_from(e + "iI", buf, pos)
        (n,) = struct.unpack_from(e + "I", buf, pos + 8)
        pos += 12 + n
        if cdr:
            pos = base + -(-(pos - base) // 8) * 8
        # orientation x y z w, its 9 covariances, gyro, 9, accelerometer, 9
        v = struct.unpack_from(e + "4d9d3d9d3d", buf, pos)
    except (struct.error, ValueError, KeyError, TypeError, IndexError) as exc:
        raise CorruptLog(f"an Imu message cannot be decoded as {encoding}: {exc}") from None
    quat = (v[3], v[0], v[1], v[2]) if v[4] != -1 else (np.nan,) * 4
    return sec * 1_000_000_000 + nsec, _row(v[13:16], v[25:28], quat)


def _imu_json(msg: dict) -> tuple[int, np.ndarray]:
    stamp = msg.get("header", {}).get("stamp", {})
    t = int(stamp.get("sec", stamp.get("secs", 0))) * 1_000_000_000 + int(
        stamp.get("nanosec", stamp.get("nsecs", 0))
    )
    w, a = msg["angular_velocity"], msg["linear_acceleration"]
    q = msg.get("orientation")
    cov = (msg.get("orientation_covariance") or [0.0])[0]
    quat = (q["w"], q["x"], q["y"], q["z"]) if q and cov != -1 else (np.nan,) * 4
    return t, _row([w[k] for k in "xyz"], [a[k] for k in "xyz"], quat)


def _row(gyro, accel, quat) -> np.ndarray:
    q = np.asarray(quat, float)
    if not np.isfinite(q).all() or np.linalg.norm(q) < 1e-6:
        q = np.full(4, np.nan)  # an all-zero quaternion is "not given", as publishers write it
    return np.concatenate([np.asarray(gyro, float), np.asarray(accel, float), q])


def imu_samples(contents: Contents, warnings: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (K,) and samples (K, 10) of the busiest IMU channel; a channel that cannot be
    decoded is left out with a warning, never failing the log."""
    imus = [c for c in contents.channels if c.role == "imu" and c.datas]
    if not imus:
        return np.zeros(0, np.int64), NO_IMU
    ch = max(imus, key=lambda c: len(c.datas))
    stamps, rows, bad = [], [], 0
    for data, log_time in zip(ch.datas, ch.log_times):
        try:
            t, row = parse_imu(data, ch.encoding)
        except (CorruptLog, UndecodableEncoding):
            bad += 1
            continue
        stamps.append(t or log_time)
        rows.append(row)
    if bad:
        warnings.append(f"IMU {ch.topic}: {bad} of {len(ch.datas)} messages could not be decoded")
    if not rows:
        return np.zeros(0, np.int64), NO_IMU
    return np.asarray(stamps, np.int64), np.vstack(rows)


_TO_UNITREE = {leg: unitree for unitree, leg in UNITREE_LEGS.items()}
_UNITREE_FEET = [("FR", "FL", "RR", "RL").index(_TO_UNITREE[leg]) for leg in LEGS]


def _contact_row(ch: Channel, msg) -> np.ndarray:
    """(4,) in LEGS order from one decoded contact message."""
    if "LowState" in ch.type:
        force = list(msg.foot_force)
        return np.array([force[k] for k in _UNITREE_FEET], float)
    states = list(msg.states)
    return np.array([1.0 if s.contact == 1 else 0.0 for s in states[: len(LEGS)]])


def contact_samples(contents: Contents, warnings: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Log stamps (C,) and readings (C, 4) of the busiest foot-contact channel; one that cannot
    be decoded is left out with a warning, never failing the log."""
    chans = [c for c in contents.channels if c.role == "contact" and c.datas]
    if not chans:
        return np.zeros(0, np.int64), NO_CONTACT
    ch = max(chans, key=lambda c: len(c.datas))
    try:
        decode = schema_decoder(ch)
        rows = [_contact_row(ch, decode(d)) for d in ch.datas]
    except Exception as exc:  # a custom message of another version: its fields may differ
        warnings.append(f"foot contact {ch.topic} ignored: {type(exc).__name__}: {exc}"[:300])
        return np.zeros(0, np.int64), NO_CONTACT
    if any(len(r) != len(LEGS) for r in rows):
        warnings.append(f"foot contact {ch.topic} ignored: not four feet in every message")
        return np.zeros(0, np.int64), NO_CONTACT
    return np.asarray(ch.log_times, np.int64), np.vstack(rows)
