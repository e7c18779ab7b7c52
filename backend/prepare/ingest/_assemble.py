"""From a container's channels to one (N, 36) table of a quadruped's signals."""

from __future__ import annotations

import dataclasses

import numpy as np

from prepare.errors import CorruptLog, NoJointStates, UndecodableEncoding, UnmappableJoints
from prepare.ingest._decode import (
    ARRAYS,
    JointStates,
    decode_joint_states,
    decode_objects,
    parse_odometry,
    schema_decoder,
)
from prepare.ingest._sensors import NO_CONTACT, NO_IMU, contact_samples, imu_samples
from prepare.ingest._sources import JOINT_STATE_TYPES, Channel, Contents
from prepare.ingest._tf import base_pose_from_tf
from prepare.robot import JOINTS, SIGNALS, canonical_joint, signal_index


@dataclasses.dataclass
class LogData:
    """Decoded but not yet cleaned samples of one log.

    ``stamps_ns``: (N,) header stamps on the log's clock. ``values``: (N, 36) in
    :data:`prepare.robot.SIGNALS` order, NaN where a message carried nothing.
    ``base_stamps_ns`` (M,) and ``base_pose`` (M, 7) ``x y z qw qx qy qz`` [m];
    ``base_twist`` (M, 6) ``vx vy vz wx wy wz`` in the body frame, or (0, 6) when the
    odometry carries none (all zeros) or the pose came from ``/tf``.
    """

    format: str
    source_topic: str
    stamps_ns: np.ndarray
    values: np.ndarray
    base_stamps_ns: np.ndarray
    base_pose: np.ndarray
    warnings: list[str]
    base_twist: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 6)))
    joint_names: dict[str, str] = dataclasses.field(default_factory=dict)  # canonical -> log's
    # the body IMU (K, 10) and the foot-contact sensors (C, 4) at their own stamps
    # (prepare.ingest._sensors); empty when the log has none
    imu_stamps_ns: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    imu: np.ndarray = dataclasses.field(default_factory=lambda: NO_IMU)
    contact_stamps_ns: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    contact: np.ndarray = dataclasses.field(default_factory=lambda: NO_CONTACT)


def _decoder_for(ch: Channel) -> JointStates:
    log_times = np.asarray(ch.log_times, np.int64)
    if ch.type in JOINT_STATE_TYPES or ch.encoding == "json":
        return decode_joint_states(ch.datas, log_times, ch.encoding)
    decode = schema_decoder(ch)

    def one(_i: int, data: bytes):
        msg = decode(data)
        header = getattr(msg, "header", None)
        stamp = getattr(header, "stamp", None)
        sec = getattr(stamp, "sec", getattr(stamp, "secs", 0)) or 0
        nsec = getattr(stamp, "nanosec", getattr(stamp, "nsecs", 0)) or 0
        return int(sec) * 1_000_000_000 + int(nsec), msg

    return decode_objects(ch.datas, log_times, one)


def pick_joint_channel(contents: Contents) -> Channel:
    joint = [c for c in contents.channels if c.role == "joint_state"]
    if not joint:
        found = ", ".join(c.describe() for c in contents.channels) or "none"
        raise NoJointStates(
            f"no joint-state channel (sensor_msgs/JointState or a schema with "
            f"name and position arrays) in this {contents.format} file; "
            f"channels found: {found}",
            channels=[c.describe() for c in contents.channels],
        )
    with_msgs = [c for c in joint if c.datas]
    if not with_msgs:
        raise NoJointStates(
            f"the joint-state channel {joint[0].describe()} has no messages",
            channels=[c.describe() for c in contents.channels],
        )
    best = max(with_msgs, key=lambda c: len(c.datas))
    if best.encoding not in ("cdr", "ros1", "json"):
        raise UndecodableEncoding(
            f"the joint-state channel {best.describe()} uses message encoding {best.encoding!r}, "
            "which cannot be decoded; expected cdr (ROS 2), ros1 or json",
            encoding=best.encoding,
        )
    return best


def to_signals(
    states: JointStates,
    joint_map: dict[str, str] | None,
    warnings: list[str],
    names_out: dict[str, str] | None = None,
) -> np.ndarray:
    """Scatter each name group's arrays into the 36 signal columns; ``names_out`` gets each
    canonical joint's name in the log."""
    values = np.full((len(states.stamps_ns), len(SIGNALS)), np.nan)
    unmapped: set[str] = set()
    mapped: set[str] = set()
    for names, index, arrays in states.groups:
        joints = [canonical_joint(n, joint_map) for n in names]
        seen: dict[str, str] = {}
        for name, joint in zip(names, joints):
            if joint is None:
                unmapped.add(name)
            elif joint in seen:
                raise UnmappableJoints(
                    f"joint names {seen[joint]!r} and {name!r} both map to "
                    f"{joint}; fix the joint map",
                    joints=[seen[joint], name],
                )
            else:
                seen[joint] = name
        for kind, block in zip(ARRAYS, arrays):
            if block is None:
                continue
            for col, joint in enumerate(joints):
                if joint is not None:
                    values[index, signal_index(joint, kind)] = block[:, col]
        mapped.update(j for j in joints if j)
        if names_out is not None:
            names_out.update(seen)
    _check_mapping(mapped, unmapped, warnings)
    return values


def _check_mapping(mapped: set[str], unmapped: set[str], warnings: list[str]) -> None:
    names = sorted(unmapped)[:SHOWN_NAMES]  # stored with a job's error: bounded
    if not mapped:
        raise UnmappableJoints(
            f"none of the joint names {_some(unmapped)} maps to a leg joint "
            f"({', '.join(JOINTS)}); pass a joint map"
            ': a JSON file {"<name in the log>": "<joint>"} with --joint-map '
            "FILE (CLI) or the joint_map form field (API); see examples/joint-maps/",
            unmapped=names,
        )
    missing = [j for j in JOINTS if j not in mapped]
    if missing:
        raise UnmappableJoints(
            f"the log maps to only {len(mapped)} of the 12 leg joints; missing {missing}"
            + (
                f"; unmapped names in the log: {_some(unmapped)}. Pass a joint map with "
                "--joint-map FILE"
                if unmapped
                else ""
            ),
            missing=missing,
            unmapped=names,
        )
    if unmapped:
        warnings.append(f"ignored joints that are not leg joints: {_some(unmapped)}")


SHOWN_NAMES = 20


def _some(names: set[str], shown: int = SHOWN_NAMES) -> str:
    """A bounded list of names for a stored message: the first ``shown``, and how many."""
    first = sorted(names)[:shown]
    more = len(names) - shown
    return f"{first}" + (f" and {more} more ({len(names)} names)" if more > 0 else "")


_NO_TWIST = np.zeros((0, 6))


def base_pose(contents: Contents, warnings: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamps, poses and twists of the base (the twist (0, 6) when the log has none)."""
    odom = [c for c in contents.channels if c.role == "odometry" and c.datas]
    if not odom:
        return (*_tf_pose(contents, warnings), _NO_TWIST)
    ch = max(odom, key=lambda c: len(c.datas))
    try:
        parsed = [parse_odometry(d, ch.encoding) for d in ch.datas]
    except (CorruptLog, UndecodableEncoding) as exc:
        warnings.append(f"base pose from {ch.topic} ignored: {exc.message}")
        return np.zeros(0, np.int64), np.zeros((0, 7)), _NO_TWIST
    stamps = np.array([s for s, _, _ in parsed], np.int64)
    stamps = np.where(stamps == 0, np.asarray(ch.log_times, np.int64), stamps)
    twist = np.stack([w for _, _, w in parsed])
    # a publisher that never fills the twist writes zeros: that is no twist, not a still robot
    return stamps, np.stack([p for _, p, _ in parsed]), twist if np.any(twist) else _NO_TWIST


def _tf_pose(contents: Contents, warnings: list[str]) -> tuple[np.ndarray, np.ndarray]:
    msgs = [(d, c.encoding) for c in contents.channels if c.role == "tf" for d in c.datas]
    if not msgs:
        return np.zeros(0, np.int64), np.zeros((0, 7))
    try:
        stamps, pose, chain = base_pose_from_tf(msgs)
    except CorruptLog as exc:
        warnings.append(f"base pose from /tf ignored: {exc.message}")
        return np.zeros(0, np.int64), np.zeros((0, 7))
    if chain:
        warnings.append(f"base pose from the TF chain {chain}")
    return stamps, pose


def assemble(contents: Contents, joint_map: dict[str, str] | None) -> LogData:
    warnings = list(contents.warnings)
    ch = pick_joint_channel(contents)
    states = _decoder_for(ch)
    names: dict[str, str] = {}
    values = to_signals(states, joint_map, warnings, names)
    stamps, pose, twist = base_pose(contents, warnings)
    imu_t, imu = imu_samples(contents, warnings)
    contact_t, contact = contact_samples(contents, warnings)
    return LogData(
        contents.format,
        ch.topic,
        states.stamps_ns,
        values,
        stamps,
        pose,
        warnings,
        twist,
        names,
        imu_t,
        imu,
        contact_t,
        contact,
    )
