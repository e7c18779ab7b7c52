"""The robots the tool knows: each is a MuJoCo Menagerie model file plus a small description.

A description says which of the model's joints make which leg (hip x, hip y, knee), which
geoms are the feet, the base body and the IMU site. Everything else, the leg geometry, the
foot radius, the mass and with them the stance rule's scales, is read off the compiled model
(:func:`prepare.robot.spot.robot_geometry`), so adding a robot is adding a description here.

Signals keep one canonical naming for every quadruped (legs ``fl fr hl hr``, joints
``hx hy kn``); :func:`pick_robot` chooses the robot of a log from its joint names when it is
not given.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
from pathlib import Path

from prepare.errors import UnknownRobot
from prepare.robot.joints import (
    JOINTS,
    LEGS,
    UNITREE_LEGS,
    UNITREE_PARTS,
    naming_scheme,
)
from prepare.settings import ROBOT_NAMES

# The stance rule was set on Spot (50.34 kg in all, legs of 0.657 m: Menagerie's model and
# the fallback alike); other robots get it scaled by their mass and leg length, so a Go1's
# 12.7 kg counts as loaded at 10 N, not at Spot's 40 N.
SPOT_MASS_KG = 50.34
SPOT_LEG_M = 0.65748


@dataclasses.dataclass(frozen=True)
class RobotDescription:
    """What the model file does not say by itself: names, in the canonical orders."""

    name: str  # Menagerie's folder name: the robot's id everywhere
    display: str
    xml: str  # the robot's file in its folder (no floor, no scene)
    joints: tuple[str, ...]  # the model's joint of each canonical joint, in JOINTS order
    actuators: tuple[str, ...]  # the model's actuator of each joint, in JOINTS order
    feet: tuple[str, ...]  # foot geoms, in LEGS order
    base: str  # the floating base body
    imu_site: str | None  # the model's IMU site, or None: one is added at ``imu_pos``
    imu_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)  # in the base body's frame [m]
    schemes: tuple[str, ...] = ()  # the log naming schemes that are this robot's
    fallback: bool = False  # a built-in model stands in where Menagerie is missing
    # a robot whose motors take torque: the joint PD loop's gains (kp [N m/rad], kd
    # [N m s/rad]) that make them position servos, as the robot's own low-level loop does;
    # None where the model's actuators are position servos already (Spot's)
    servo: tuple[float, float] | None = None


_UNITREE_LEG = {leg: unitree for unitree, leg in UNITREE_LEGS.items()}  # "hl" -> "RL"
_UNITREE_JOINT = {
    joint: f"{_UNITREE_LEG[joint[:2]]}_{part}"
    for part, kind in UNITREE_PARTS.items()
    for joint in JOINTS
    if joint.endswith(kind)
}  # "hl_kn" -> "RL_calf"

ROBOTS: dict[str, RobotDescription] = {
    "boston_dynamics_spot": RobotDescription(
        name="boston_dynamics_spot",
        display="Boston Dynamics Spot",
        xml="spot.xml",
        joints=JOINTS,
        actuators=JOINTS,
        feet=tuple(leg.upper() for leg in LEGS),
        base="body",
        # Spot's model has no IMU site; its body IMU sits near the body's centre
        imu_site=None,
        imu_pos=(0.0, 0.0, 0.0),
        schemes=("spot",),
        fallback=True,
    ),
    "unitree_go1": RobotDescription(
        name="unitree_go1",
        display="Unitree Go1",
        xml="go1.xml",
        joints=tuple(f"{_UNITREE_JOINT[j]}_joint" for j in JOINTS),
        actuators=tuple(_UNITREE_JOINT[j] for j in JOINTS),
        feet=tuple(_UNITREE_LEG[leg] for leg in LEGS),
        base="trunk",
        imu_site="imu",
        schemes=("unitree",),
        # kp as Menagerie's own position default for this model (100); on flat rock the
        # walking controller slid 1.8% of stance at kp 60, 0.4% at 100, and kp 20 (legged_gym's,
        # for a policy at 50 Hz) walked half as far (bench/README, issue 41)
        servo=(100.0, 2.5),
    ),
}
assert tuple(ROBOTS) == ROBOT_NAMES


def describe(name: str) -> RobotDescription:
    """The description of a known robot; :class:`UnknownRobot` naming the known ones otherwise."""
    if name not in ROBOTS:
        raise UnknownRobot(
            f"robot {name!r} is not one this tool knows; expected one of {', '.join(ROBOTS)}. "
            "To add a robot, add its description to prepare/robot/robots.py (see README, "
            "'Robots')",
            robot=name,
            robots=list(ROBOTS),
        )
    return ROBOTS[name]


def pick_robot(names: list[str], requested: str | None = None) -> str:
    """The robot of a log: ``requested`` when given, else the one known robot whose naming
    scheme the log's joint names use. Several or none: :class:`UnknownRobot` (422), which
    lists the candidates."""
    if requested:
        return describe(requested).name
    schemes = {s for n in names if (s := naming_scheme(n)) is not None}
    fits = [r.name for r in ROBOTS.values() if schemes & set(r.schemes)]
    if len(fits) == 1:
        return fits[0]
    why = (
        f"the log's joint names fit several robots ({', '.join(fits)})"
        if fits
        else "the log's joint names fit no known robot's naming (a joint map gives no robot)"
    )
    raise UnknownRobot(
        f"{why}; say which with --robot NAME (CLI) or the robot field (API), one of "
        f"{', '.join(ROBOTS)}. To add a robot, see the README's 'Robots'",
        robots=fits or list(ROBOTS),
    )


def model_file(name: str) -> Path | None:
    """The robot's MJCF in Menagerie (``MENAGERIE_ROOT`` or its cache), or None."""
    return _model_file(describe(name).name)[0]


@functools.lru_cache(maxsize=len(ROBOTS))
def _model_file(name: str) -> tuple[Path | None, str]:
    desc = ROBOTS[name]
    try:
        import mujoco_menagerie  # optional: without it, only the built-in fallback

        folder = Path(mujoco_menagerie.get(name).path(progress=None))
    except Exception as exc:  # no package, no cache, no internet: all mean "not available"
        return None, f"{type(exc).__name__}: {exc}"
    path = folder / desc.xml
    return (path, f"menagerie {name} from {folder}") if path.is_file() else (None, f"{path}?")


def model_sha256(name: str) -> str | None:
    """The SHA-256 of the robot's model file in use (None: the built-in fallback)."""
    return _model_sha256(describe(name).name)


@functools.lru_cache(maxsize=len(ROBOTS))
def _model_sha256(name: str) -> str | None:
    # every ingest records it: read the file once per process
    path = _model_file(name)[0]
    return hashlib.sha256(path.read_bytes()).hexdigest() if path is not None else None


def menagerie_status(name: str) -> str:
    """Where the robot's model comes from, or why Menagerie's is not available."""
    return _model_file(describe(name).name)[1]
