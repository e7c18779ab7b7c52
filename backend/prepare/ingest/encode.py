"""Write joint-state logs: ROS 2 CDR / ROS 1 / JSON encoders and an MCAP writer.

Used by the simulator, the benchmarks and the tests to make logs that other
tools (Foxglove, ``ros2 bag``, ``mcap_ros2``) read as well.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from mcap.writer import CompressionType, Writer

JOINT_STATE_MSG = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""

ODOMETRY_MSG = """std_msgs/Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/PoseWithCovariance
Pose pose
float64[36] covariance
================================================================================
MSG: geometry_msgs/Pose
Point position
Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
================================================================================
MSG: geometry_msgs/TwistWithCovariance
Twist twist
float64[36] covariance
================================================================================
MSG: geometry_msgs/Twist
Vector3 linear
Vector3 angular
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""


_SEP = "=" * 80 + "\n"
# the sub-message definitions the odometry's text already holds, by name, to build others from
_DEFINED = {
    block.split("\n", 1)[0].removeprefix("MSG: "): block for block in ODOMETRY_MSG.split(_SEP)[1:]
}
IMU_MSG = _SEP.join(
    [
        "std_msgs/Header header\n"
        "geometry_msgs/Quaternion orientation\n"
        "float64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\n"
        "float64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\n"
        "float64[9] linear_acceleration_covariance\n",
        *(
            _DEFINED[name]
            for name in (
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/Quaternion",
                "geometry_msgs/Vector3",
            )
        ),
    ]
)


def _cdr_string(out: bytearray, text: str) -> None:
    out += b"\x00" * (-(len(out) - 4) % 4)
    raw = text.encode() + b"\x00"
    out += struct.pack("<I", len(raw)) + raw


def _cdr_doubles(out: bytearray, values: Sequence[float]) -> None:
    out += b"\x00" * (-(len(out) - 4) % 4)
    out += struct.pack("<I", len(values))
    if len(values):
        out += b"\x00" * (-(len(out) - 4) % 8)
        out += np.asarray(values, "<f8").tobytes()


def _split_ns(stamp_ns: int) -> tuple[int, int]:
    return stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000


def joint_state_cdr(
    stamp_ns: int,
    names: Sequence[str],
    position: Sequence[float],
    velocity: Sequence[float] = (),
    effort: Sequence[float] = (),
    *,
    frame_id: str = "",
) -> bytes:
    """One ``sensor_msgs/msg/JointState`` in little-endian CDR (with the 4-byte header)."""
    out = bytearray(b"\x00\x01\x00\x00")
    out += struct.pack("<iI", *_split_ns(stamp_ns))
    _cdr_string(out, frame_id)
    out += b"\x00" * (-(len(out) - 4) % 4)
    out += struct.pack("<I", len(names))
    for name in names:
        _cdr_string(out, name)
    for values in (position, velocity, effort):
        _cdr_doubles(out, values)
    return bytes(out)


def joint_state_ros1(
    stamp_ns: int,
    names: Sequence[str],
    position: Sequence[float],
    velocity: Sequence[float] = (),
    effort: Sequence[float] = (),
    *,
    frame_id: str = "",
    seq: int = 0,
) -> bytes:
    """One ``sensor_msgs/JointState`` in ROS 1 serialisation."""
    sec, nsec = _split_ns(stamp_ns)
    out = bytearray(struct.pack("<III", seq, sec, nsec))
    out += struct.pack("<I", len(frame_id.encode())) + frame_id.encode()
    out += struct.pack("<I", len(names))
    for name in names:
        out += struct.pack("<I", len(name.encode())) + name.encode()
    for values in (position, velocity, effort):
        out += struct.pack("<I", len(values)) + np.asarray(values, "<f8").tobytes()
    return bytes(out)


def joint_state_json(
    stamp_ns: int,
    names: Sequence[str],
    position: Sequence[float],
    velocity: Sequence[float] = (),
    effort: Sequence[float] = (),
    *,
    frame_id: str = "",
) -> bytes:
    """One JointState as the JSON that Foxglove's JSON channels carry."""
    sec, nsec = _split_ns(stamp_ns)
    return json.dumps(
        {
            "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame_id},
            "name": list(names),
            "position": list(map(float, position)),
            "velocity": list(map(float, velocity)),
            "effort": list(map(float, effort)),
        }
    ).encode()


def odometry_cdr(
    stamp_ns: int,
    position: Sequence[float],
    orientation_wxyz: Sequence[float],
    *,
    frame_id: str = "odom",
    child_frame_id: str = "body",
    twist: Sequence[float] | None = None,
) -> bytes:
    """One ``nav_msgs/msg/Odometry`` in CDR; pose in metres, orientation ``wxyz``; ``twist``
    (linear [m/s], angular [rad/s], in the child frame), zeros when not given."""
    out = bytearray(b"\x00\x01\x00\x00")
    out += struct.pack("<iI", *_split_ns(stamp_ns))
    _cdr_string(out, frame_id)
    _cdr_string(out, child_frame_id)
    out += b"\x00" * (-(len(out) - 4) % 8)
    w, x, y, z = orientation_wxyz
    out += struct.pack("<7d", *position, x, y, z, w)
    out += b"\x00" * (8 * 36)
    out += struct.pack("<6d", *twist) if twist is not None else b"\x00" * (8 * 6)
    out += b"\x00" * (8 * 36)
    return bytes(out)


def imu_cdr(
    stamp_ns: int,
    gyro: Sequence[float],
    accel: Sequence[float],
    orientation_wxyz: Sequence[float] | None = None,
    *,
    frame_id: str = "imu",
) -> bytes:
    """One ``sensor_msgs/msg/Imu`` in CDR: gyro [rad/s] and accelerometer [m/s^2] in the
    body frame; without an orientation, ``orientation_covariance[0] = -1`` says so (REP 145)."""
    out = bytearray(b"\x00\x01\x00\x00")
    out += struct.pack("<iI", *_split_ns(stamp_ns))
    _cdr_string(out, frame_id)
    out += b"\x00" * (-(len(out) - 4) % 8)
    w, x, y, z = orientation_wxyz if orientation_wxyz is not None else (1.0, 0.0, 0.0, 0.0)
    cov = [0.0] * 9 if orientation_wxyz is not None else [-1.0] + [0.0] * 8
    out += struct.pack("<4d9d", x, y, z, w, *cov)
    out += struct.pack("<3d9d3d9d", *gyro, *([0.0] * 9), *accel, *([0.0] * 9))
    return bytes(out)


Encoding = Literal["cdr", "ros1", "json"]
_SCHEMA = {
    "cdr": ("sensor_msgs/msg/JointState", "ros2msg", "ros2"),
    "ros1": ("sensor_msgs/JointState", "ros1msg", "ros1"),
    "json": ("sensor_msgs/msg/JointState", "jsonschema", ""),
}
_ENCODERS = {"cdr": joint_state_cdr, "ros1": joint_state_ros1, "json": joint_state_json}


def _schema_text(encoding: Encoding) -> str:
    if encoding == "json":
        return json.dumps(
            {
                "type": "object",
                "properties": {
                    k: {"type": "array"} for k in ("name", "position", "velocity", "effort")
                },
            }
        )
    # ROS 1 message definitions name the header type without its package
    return (
        JOINT_STATE_MSG.replace("std_msgs/Header", "Header")
        if encoding == "ros1"
        else JOINT_STATE_MSG
    )


def _write_topic(writer: Writer, topic: str, schema: tuple[str, str], messages: list) -> None:
    """A ROS 2 topic of ``(stamp_ns, cdr bytes)`` messages, log time the stamp (none: none)."""
    if not messages:
        return
    sid = writer.register_schema(schema[0], "ros2msg", schema[1].encode())
    cid = writer.register_channel(topic, "cdr", sid)
    for stamp, data in messages:
        writer.add_message(cid, log_time=stamp, data=data, publish_time=stamp)


def _odometry_messages(odometry: list[tuple]) -> list[tuple[int, bytes]]:
    return [
        (int(t), odometry_cdr(int(t), xyz, wxyz, twist=twist[0] if twist else None))
        for t, xyz, wxyz, *twist in odometry
    ]


def _imu_messages(imu: list[tuple]) -> list[tuple[int, bytes]]:
    return [
        (int(t), imu_cdr(int(t), gyro, accel, wxyz[0] if wxyz else None))
        for t, gyro, accel, *wxyz in imu
    ]


def write_joint_state_mcap(
    path: str | Path,
    stamps_ns: Sequence[int] | np.ndarray,
    names: Sequence[str],
    position: np.ndarray,
    velocity: np.ndarray | None = None,
    effort: np.ndarray | None = None,
    *,
    encoding: Encoding = "cdr",
    topic: str = "/joint_states",
    odometry: Iterable[tuple] = (),
    imu: Iterable[tuple] = (),
    chunk_size: int = 1024 * 1024,
    compression: Literal["zstd", "lz4", "none"] = "zstd",
) -> Path:
    """Write an MCAP of JointState messages (and optional odometry) and return its path.

    ``position``/``velocity``/``effort``: (N, J) in rad, rad/s, N m, columns in
    ``names`` order. ``odometry``: ``(stamp_ns, xyz, wxyz)`` or ``(stamp_ns, xyz, wxyz,
    twist)`` tuples (CDR only); ``imu``: ``(stamp_ns, gyro, accel)`` or ``(stamp_ns, gyro,
    accel, wxyz)`` tuples, on ``/imu``. Log time equals the header stamp.
    """
    path = Path(path)
    schema_name, schema_encoding, profile = _SCHEMA[encoding]
    encode = _ENCODERS[encoding]
    with path.open("wb") as f:
        writer = Writer(f, chunk_size=chunk_size, compression=CompressionType[compression.upper()])
        writer.start(profile=profile, library="prepare-annotator")
        sid = writer.register_schema(schema_name, schema_encoding, _schema_text(encoding).encode())
        cid = writer.register_channel(topic, encoding, sid)
        empty = ()
        for i, stamp in enumerate(np.asarray(stamps_ns, np.int64).tolist()):
            data = encode(
                stamp,
                names,
                position[i],
                velocity[i] if velocity is not None else empty,
                effort[i] if effort is not None else empty,
            )
            writer.add_message(cid, log_time=stamp, data=data, publish_time=stamp, sequence=i)
        odom = _odometry_messages(list(odometry))
        _write_topic(writer, "/odom", ("nav_msgs/msg/Odometry", ODOMETRY_MSG), odom)
        _write_topic(writer, "/imu", ("sensor_msgs/msg/Imu", IMU_MSG), _imu_messages(list(imu)))
        writer.finish()
    return path
