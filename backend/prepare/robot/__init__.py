"""The robot beneath every stage: Spot's 12 joints, their names and the 36 signals."""

from prepare.robot.joints import (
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

__all__ = [
    "JOINTS",
    "KINDS",
    "LEGS",
    "SIGNALS",
    "canonical_joint",
    "efforts",
    "knee_efforts",
    "load_joint_map",
    "parse_joint_map",
    "positions",
    "signal_index",
    "velocities",
]
