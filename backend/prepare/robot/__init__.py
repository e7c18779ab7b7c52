"""The robot beneath every stage: Spot's 12 joints, their names and the 36 signals."""

from prepare.robot.joints import (
    JOINTS,
    KINDS,
    LEGS,
    SIGNALS,
    canonical_joint,
    load_joint_map,
    parse_joint_map,
    signal_index,
)

__all__ = ["JOINTS", "KINDS", "LEGS", "SIGNALS", "canonical_joint", "load_joint_map",
           "parse_joint_map", "signal_index"]
