"""What every container reader returns: the raw messages of the channels we want."""

from __future__ import annotations

import dataclasses
import json

JOINT_STATE_TYPES = {"sensor_msgs/msg/JointState", "sensor_msgs/JointState"}
ODOMETRY_TYPES = {"nav_msgs/msg/Odometry", "nav_msgs/Odometry"}
TF_TYPES = {"tf2_msgs/msg/TFMessage", "tf2_msgs/TFMessage"}
IMU_TYPES = {"sensor_msgs/msg/Imu", "sensor_msgs/Imu"}
# the foot-contact messages of the robots known (prepare.ingest._sensors reads their fields)
CONTACT_TYPES = {
    "unitree_legged_msgs/msg/LowState",
    "unitree_legged_msgs/LowState",
    "spot_msgs/msg/FootStateArray",
    "spot_msgs/FootStateArray",
}


@dataclasses.dataclass
class Channel:
    """One topic of a log and, once read, its messages (bytes and log times in ns)."""

    topic: str
    type: str  # schema name, e.g. sensor_msgs/msg/JointState
    encoding: str  # message encoding: cdr | ros1 | json | ...
    schema_encoding: str = ""
    schema: bytes = b""
    datas: list[bytes] = dataclasses.field(default_factory=list)
    log_times: list[int] = dataclasses.field(default_factory=list)

    @property
    def role(self) -> str | None:
        """``joint_state``, ``odometry``, ``tf``, ``imu``, ``contact`` or None (a channel we do
        not read)."""
        if self.type in JOINT_STATE_TYPES or _has_name_and_position(self):
            return "joint_state"
        if self.type in ODOMETRY_TYPES:
            return "odometry"
        if self.type in TF_TYPES:
            return "tf"
        if self.type in IMU_TYPES:
            return "imu"
        if self.type in CONTACT_TYPES:
            return "contact"
        return None

    def describe(self) -> str:
        return f"{self.topic} ({self.type or 'no schema'}, {self.encoding or 'no encoding'})"


def _has_name_and_position(ch: Channel) -> bool:
    """Any schema whose top-level fields include ``name`` and ``position`` arrays."""
    if ch.schema_encoding in ("ros2msg", "ros1msg"):
        top = ch.schema.decode("utf-8", "replace").split("=====")[0]
        fields = {
            tuple(line.split()[:2])
            for line in top.splitlines()
            if line.strip() and not line.lstrip().startswith("#") and len(line.split()) >= 2
        }
        return ("string[]", "name") in fields and ("float64[]", "position") in fields
    if ch.schema_encoding == "jsonschema":
        try:
            props = json.loads(ch.schema).get("properties", {})
        except (ValueError, AttributeError):
            return False
        return isinstance(props, dict) and "name" in props and "position" in props
    return False


@dataclasses.dataclass
class Contents:
    """The channels of one log file, with messages read for those with a role."""

    format: str
    channels: list[Channel]
    warnings: list[str] = dataclasses.field(default_factory=list)
