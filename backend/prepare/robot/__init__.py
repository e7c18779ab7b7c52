"""The robots beneath every stage: the 12 joints, their names and the 36 signals, and the
robots the tool knows (:mod:`prepare.robot.robots`)."""

from prepare.robot.joints import (
    DEFAULT_ROBOT,
    JOINTS,
    KINDS,
    LEGS,
    SIGNALS,
    canonical_joint,
    efforts,
    knee_efforts,
    load_joint_map,
    parse_joint_map,
    positions,
    signal_index,
    velocities,
)
from prepare.robot.robots import ROBOTS, RobotDescription, describe, pick_robot

__all__ = [
    "DEFAULT_ROBOT",
    "JOINTS",
    "KINDS",
    "LEGS",
    "ROBOTS",
    "RobotDescription",
    "SIGNALS",
    "canonical_joint",
    "describe",
    "efforts",
    "knee_efforts",
    "load_joint_map",
    "parse_joint_map",
    "pick_robot",
    "positions",
    "signal_index",
    "velocities",
]
