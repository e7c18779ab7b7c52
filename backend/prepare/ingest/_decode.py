"""Decode joint-state and odometry messages (ROS 2 CDR, ROS 1, JSON) into arrays.

Speed matters: logs hold hours at 50 Hz or more. One message of each wire
layout is parsed in Python to find where its stamp and arrays sit; every other
message of the same byte length whose names and array counts match it
byte-for-byte is then read with numpy in one vectorised pass. Messages that
differ fall back to the per-message parser, so the result is the same either way.
"""

from __future__ import annotations

import dataclasses
import json
import struct
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from prepare.errors import CorruptLog, UndecodableEncoding

ARRAYS = ("position", "velocity", "effort")


@dataclasses.dataclass
class Layout:
    """Where one message's fields sit. Offsets index the message bytes."""

    stamp: tuple[int, int]  # (sec, nanosec) when the layout comes from a parse
    names: tuple[str, ...]
    fixed: tuple[int, int]  # bytes [a, b) that must equal the template (frame id, names)
    counts: tuple[int, ...]  # offset of each array's element count
    arrays: tuple[tuple[int, int], ...]  # (data offset, element count) per array
    values: tuple[np.ndarray, ...]  # the decoded arrays of this message


class _Cursor:
    def __init__(self, buf: bytes, base: int, endian: str) -> None:
        self.buf, self.base, self.pos, self.e = buf, base, base, endian

    def align(self, n: int) -> None:
        if n > 1:
            self.pos = self.base + -(-(self.pos - self.base) // n) * n

    def u32(self) -> int:
        (v,) = struct.unpack_from(self.e + "I", self.buf, self.pos)
        self.pos += 4
        return v

    def string(self, cdr: bool) -> str:
        if cdr:
            self.align(4)
        n = self.u32()
        if n > len(self.buf) - self.pos:
            raise ValueError("string runs past the end of the message")
        raw = self.buf[self.pos : self.pos + n]
        self.pos += n
        return (
            raw.rstrip(b"\x00").decode("utf-8", "replace")
            if cdr
            else raw.decode("utf-8", "replace")
        )

    def doubles(self, cdr: bool) -> tuple[int, int, int]:
        if cdr:
            self.align(4)
        count_at = self.pos
        n = self.u32()
        if cdr and n:
            self.align(8)
        if 8 * n > len(self.buf) - self.pos:
            raise ValueError("array runs past the end of the message")
        at = self.pos
        self.pos += 8 * n
        return count_at, at, n


def parse_joint_state(buf: bytes, encoding: str) -> Layout:
    """Parse one ``sensor_msgs/JointState`` in ``cdr`` or ``ros1`` wire format."""
    try:
        if encoding == "cdr":
            if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
                raise ValueError(f"CDR encapsulation {buf[:2].hex()} is not plain CDR (0000/0001)")
            cur = _Cursor(buf, 4, "<" if buf[1] == 1 else ">")
            sec, nsec = struct.unpack_from(cur.e + "iI", buf, 4)
            cur.pos = 12
        else:
            cur = _Cursor(buf, 0, "<")
            _seq, sec, nsec = struct.unpack_from("<III", buf, 0)
            cur.pos = 12
        cdr = encoding == "cdr"
        cur.string(cdr)  # frame_id
        if cdr:
            cur.align(4)
        names = tuple(cur.string(cdr) for _ in range(cur.u32()))
        fixed_end = cur.pos
        spans = [cur.doubles(cdr) for _ in ARRAYS]
    except (struct.error, ValueError) as exc:
        raise CorruptLog(f"a JointState message cannot be decoded as {encoding}: {exc}") from None
    dtype = np.dtype(cur.e + "f8")
    values = tuple(np.frombuffer(buf, dtype, n, at).astype(np.float64) for _, at, n in spans)
    return Layout(
        (sec, nsec),
        names,
        (12, fixed_end),
        tuple(c for c, _, _ in spans),
        tuple((at, n) for _, at, n in spans),
        values,
    )


@dataclasses.dataclass
class JointStates:
    """Decoded joint-state messages of one channel.

    ``stamps_ns``: (N,) header stamps; ``groups``: per distinct joint-name tuple,
    the message indices and their (n, J) position/velocity/effort arrays (None
    where the messages carry none).
    """

    stamps_ns: np.ndarray
    groups: list[tuple[tuple[str, ...], np.ndarray, list[np.ndarray | None]]]


def decode_joint_states(
    datas: Sequence[bytes], log_times: np.ndarray, encoding: str
) -> JointStates:
    """Decode JointState messages; a zero header stamp falls back to the log time."""
    if encoding == "json":
        return _decode_json(datas, log_times)
    if encoding not in ("cdr", "ros1"):
        raise UndecodableEncoding(
            f"message encoding {encoding!r} cannot be decoded; expected cdr, ros1 or json",
            encoding=encoding,
        )
    n = len(datas)
    stamps = np.zeros(n, np.int64)
    rows: dict[tuple[str, ...], list[tuple[np.ndarray, list[np.ndarray]]]] = {}
    lengths = np.fromiter(map(len, datas), np.int64, n)
    for length in np.unique(lengths):
        idx = np.flatnonzero(lengths == length)
        _decode_same_length(datas, idx, int(length), encoding, stamps, rows)
    _fill_zero_stamps(stamps, log_times)
    return JointStates(stamps, _merge_rows(rows))


def _decode_same_length(datas, idx, length, encoding, stamps, rows) -> None:
    template = parse_joint_state(datas[idx[0]], encoding)
    joined = (
        b"".join(datas) if len(idx) == len(datas) else b"".join([datas[i] for i in idx.tolist()])
    )
    mat = np.frombuffer(joined, np.uint8).reshape(len(idx), length)
    tmpl = np.frombuffer(datas[idx[0]], np.uint8)
    a, b = template.fixed
    same = (mat[:, a:b] == tmpl[a:b]).all(axis=1)
    for c in template.counts:
        same &= (mat[:, c : c + 4] == tmpl[c : c + 4]).all(axis=1)
    little = encoding == "ros1" or datas[idx[0]][1] == 1
    e = "<" if little else ">"
    if same.any():
        good = mat[same]
        ok_idx = idx[same]
        sec = np.ascontiguousarray(good[:, 4:8]).view(e + ("i4" if encoding == "cdr" else "u4"))
        nsec = np.ascontiguousarray(good[:, 8:12]).view(e + "u4")
        stamps[ok_idx] = sec[:, 0].astype(np.int64) * 1_000_000_000 + nsec[:, 0]
        arrays = [
            np.ascontiguousarray(good[:, at : at + 8 * k]).view(e + "f8").astype(np.float64)
            if k
            else None
            for at, k in template.arrays
        ]
        rows.setdefault(template.names, []).append((ok_idx, arrays))
    for i in idx[~same]:
        one = parse_joint_state(datas[i], encoding)
        stamps[i] = one.stamp[0] * 1_000_000_000 + one.stamp[1]
        arrays = [v[None, :] if v.size else None for v in one.values]
        rows.setdefault(one.names, []).append((np.array([i]), arrays))


def _merge_rows(rows) -> list[tuple[tuple[str, ...], np.ndarray, list[np.ndarray | None]]]:
    groups = []
    for names, parts in rows.items():
        index = np.concatenate([p[0] for p in parts])
        merged: list[np.ndarray | None] = []
        for k in range(len(ARRAYS)):
            pieces = [p[1][k] for p in parts]
            if all(x is None for x in pieces):
                merged.append(None)
                continue
            full = [
                x
                if x is not None and x.shape[1] == len(names)
                else np.full((len(p[0]), len(names)), np.nan)
                for x, p in zip(pieces, parts)
            ]
            merged.append(np.concatenate(full))
        groups.append((names, index, merged))
    return groups


def _fill_zero_stamps(stamps: np.ndarray, log_times: np.ndarray) -> None:
    zero = stamps == 0
    stamps[zero] = log_times[zero]


def _stamp_of(header: dict) -> int:
    stamp = header.get("stamp", {}) if isinstance(header, dict) else {}
    sec = stamp.get("sec", stamp.get("secs", 0))
    nsec = stamp.get("nanosec", stamp.get("nsecs", 0))
    return int(sec) * 1_000_000_000 + int(nsec)


def _decode_json(datas: Sequence[bytes], log_times: np.ndarray) -> JointStates:
    def one(i: int, data: bytes):
        msg = json.loads(data)
        return _stamp_of(msg.get("header", {})), msg

    return decode_objects(datas, log_times, one)


def decode_objects(
    datas: Sequence[bytes],
    log_times: np.ndarray,
    decode: Callable[[int, bytes], tuple[int, object]],
) -> JointStates:
    """The slow path for any message with ``name`` and ``position`` (JSON, dynamic schemas).

    ``decode(i, data)`` returns ``(stamp_ns, message)``; the message is a dict or
    an object with ``name``, ``position`` and optional ``velocity`` and ``effort``.
    """
    n = len(datas)
    stamps = np.zeros(n, np.int64)
    rows: dict[tuple[str, ...], list[tuple[np.ndarray, list[np.ndarray | None]]]] = {}
    for i, data in enumerate(datas):
        try:
            stamps[i], msg = decode(i, data)
            get = msg.get if isinstance(msg, dict) else lambda k, m=msg: getattr(m, k, None)
            names = tuple(str(x) for x in get("name") or ())
            arrays = [_as_row(get(k), len(names), k) for k in ARRAYS]
        except (ValueError, TypeError, AttributeError, KeyError, struct.error) as exc:
            raise CorruptLog(f"joint-state message {i} cannot be decoded: {exc}") from None
        rows.setdefault(names, []).append((np.array([i]), arrays))
    _fill_zero_stamps(stamps, log_times)
    return JointStates(stamps, _merge_rows(rows))


def _as_row(values, width: int, kind: str) -> np.ndarray | None:
    if values is None or len(values) == 0:
        return None
    row = np.asarray([np.nan if v is None else v for v in values], dtype=np.float64)
    if row.shape != (width,):
        raise ValueError(f"{kind} has {row.size} values for {width} joint names")
    return row[None, :]


def parse_odometry(buf: bytes, encoding: str) -> tuple[int, np.ndarray, np.ndarray]:
    """Stamp [ns], base pose ``(x, y, z, qw, qx, qy, qz)`` [m] and twist ``(vx, vy, vz, wx,
    wy, wz)`` [m/s, rad/s] in the child frame of a nav_msgs/Odometry."""
    try:
        if encoding == "json":
            msg = json.loads(buf)
            p, q = msg["pose"]["pose"]["position"], msg["pose"]["pose"]["orientation"]
            pose = [p["x"], p["y"], p["z"], q["w"], q["x"], q["y"], q["z"]]
            tw = msg.get("twist", {}).get("twist", {})
            lin, ang = tw.get("linear", {}), tw.get("angular", {})
            twist = [float(d.get(k, 0.0)) for d in (lin, ang) for k in "xyz"]
            return (
                _stamp_of(msg.get("header", {})),
                np.asarray(pose, np.float64),
                np.asarray(twist, np.float64),
            )
        cdr = encoding == "cdr"
        if cdr:
            cur = _Cursor(buf, 4, "<" if buf[1] == 1 else ">")
            sec, nsec = struct.unpack_from(cur.e + "iI", buf, 4)
        elif encoding == "ros1":
            cur = _Cursor(buf, 0, "<")
            _seq, sec, nsec = struct.unpack_from("<III", buf, 0)
        else:
            raise UndecodableEncoding(
                f"odometry encoding {encoding!r} cannot be decoded", encoding=encoding
            )
        cur.pos = 12
        cur.string(cdr)  # frame_id
        cur.string(cdr)  # child_frame_id
        if cdr:
            cur.align(8)
        x, y, z, qx, qy, qz, qw = struct.unpack_from(cur.e + "7d", buf, cur.pos)
        # the pose's 36 covariances, then the twist; a message cut short before it has none
        at = cur.pos + 8 * 43
        rates = struct.unpack_from(cur.e + "6d", buf, at) if len(buf) >= at + 48 else (0.0,) * 6
    except (struct.error, ValueError, KeyError, TypeError, IndexError) as exc:
        raise CorruptLog(f"an Odometry message cannot be decoded as {encoding}: {exc}") from None
    return sec * 1_000_000_000 + nsec, np.array([x, y, z, qw, qx, qy, qz]), np.array(rates)


def schema_decoder(ch) -> Callable[[bytes], Any]:
    """A decoder of ``ch``'s messages (a :class:`~prepare.ingest._sources.Channel`) from the
    schema the log carries: any ROS 2 (CDR) or ROS 1 message type, as objects."""
    if ch.encoding == "cdr":
        # here, not at the top: keeps mcap-ros2-support out of start-up
        from mcap_ros2.decoder import DecoderFactory as Ros2Factory

        factory: Any = Ros2Factory()
    elif ch.encoding == "ros1":
        # here, not at the top: keeps mcap-ros1-support out of start-up
        from mcap_ros1.decoder import DecoderFactory as Ros1Factory

        factory = Ros1Factory()
    else:
        raise UndecodableEncoding(
            f"message encoding {ch.encoding!r} cannot be decoded; expected cdr, ros1 or json",
            encoding=ch.encoding,
        )
    # here, not at the top: keeps mcap out of start-up
    from mcap.records import Schema

    schema = Schema(id=0, data=ch.schema, encoding=ch.schema_encoding, name=ch.type)
    decode = factory.decoder_for(ch.encoding, schema)
    if decode is None:
        raise UndecodableEncoding(f"channel {ch.describe()} cannot be decoded")
    return decode
