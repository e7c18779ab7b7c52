"""The robots' models in MuJoCo: Menagerie's folders, or for Spot the built-in fallback.

:func:`robot_spec` returns an editable ``mujoco.MjSpec`` (the simulator adds its terrain);
:func:`load_robot` a compiled :class:`RobotModel` with the index maps between the 12 joints
(in :data:`~prepare.robot.JOINTS` order), the model's ``qpos``/``qvel`` addresses and its
actuators, by the robot's description (:mod:`prepare.robot.robots`). Which model is in use
is reported by :func:`model_source` and recorded with each run. ``spot_spec``,
``load_spot`` and ``spot_geometry`` are Spot's.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
from pathlib import Path
from typing import Any, Literal

import numpy as np

from prepare.robot._fallback import fallback_mjcf
from prepare.robot.joints import DEFAULT_ROBOT, LEGS
from prepare.robot.kinematics import LOAD_N, STANCE_HEIGHT_M, LegGeometry
from prepare.robot.robots import (
    SPOT_LEG_M,
    SPOT_MASS_KG,
    RobotDescription,
    _model_file,
    describe,
)

log = logging.getLogger("prepare.robot")

Source = Literal["auto", "menagerie", "fallback"]
FEET: tuple[str, ...] = tuple(leg.upper() for leg in LEGS)  # Spot's foot geoms FL FR HL HR
HOME_JOINTS = np.array([0.0, 1.04, -1.8] * 4)  # Menagerie's Spot "home" key
MENAGERIE_NAME = DEFAULT_ROBOT


def menagerie_dir(robot: str = DEFAULT_ROBOT) -> tuple[Path | None, str]:
    """The robot's Menagerie folder (or None) and why it is or is not available."""
    path, why = _model_file(describe(robot).name)
    if path is None:
        return None, why
    root = os.environ.get("MENAGERIE_ROOT")
    return path.parent, why + (" (MENAGERIE_ROOT)" if root else "")


def model_source(source: Source = "auto", robot: str = DEFAULT_ROBOT) -> str:
    """``"menagerie"`` or ``"fallback"``: what :func:`load_robot` would use."""
    if source != "auto":
        return source
    return "menagerie" if menagerie_dir(robot)[0] is not None else "fallback"


def robot_spec(robot: str = DEFAULT_ROBOT, source: Source = "auto") -> tuple[Any, str]:
    """An editable ``mujoco.MjSpec`` of the robot, with an ``imu`` site, and its source."""
    # here, not at the top: keeps MuJoCo out of start-up
    import mujoco

    desc = describe(robot)
    chosen = model_source(source, robot)
    if chosen == "menagerie":
        path, why = _model_file(desc.name)
        if path is None:
            raise FileNotFoundError(f"the Menagerie model of {desc.name} is not available: {why}")
        spec = mujoco.MjSpec.from_file(str(path))
    elif desc.fallback:
        log.info("using the built-in fallback %s model (%s)", desc.display, menagerie_dir()[1])
        spec = mujoco.MjSpec.from_string(fallback_mjcf())
    else:
        raise FileNotFoundError(
            f"{desc.display} has no built-in model; Menagerie's {desc.name} is needed "
            f"(set MENAGERIE_ROOT): {menagerie_dir(robot)[1]}"
        )
    if desc.imu_site is None:
        spec.body(desc.base).add_site(name="imu", pos=list(desc.imu_pos))
    return spec, chosen


def spot_spec(source: Source = "auto") -> tuple[Any, str]:
    """Spot's :func:`robot_spec`."""
    return robot_spec(DEFAULT_ROBOT, source)


@dataclasses.dataclass(frozen=True)
class RobotModel:
    """A compiled robot with index maps; arrays are in :data:`JOINTS` order."""

    model: Any  # mujoco.MjModel (mujoco is imported lazily)
    source: str  # "menagerie" | "fallback"
    qpos_adr: np.ndarray  # (12,) int: qpos index of each joint
    dof_adr: np.ndarray  # (12,) int: qvel / qfrc index of each joint
    actuator: np.ndarray  # (12,) int: actuator of each joint
    foot_geom: np.ndarray  # (4,) int: FL FR HL HR foot geoms
    foot_body: np.ndarray  # (4,) int: the lower-leg body that carries each foot
    base_body: int
    joint_id: np.ndarray  # (12,) int: the model's joint of each canonical joint
    imu_site: int
    name: str = DEFAULT_ROBOT
    home_joints: np.ndarray = dataclasses.field(default_factory=lambda: HOME_JOINTS.copy())
    home_height_m: float = 0.46  # the base's height standing ("home" key): Spot's 0.46 m

    @classmethod
    def from_model(
        cls, model: Any, source: str, desc: RobotDescription | None = None
    ) -> RobotModel:
        # here, not at the top: keeps MuJoCo out of start-up
        import mujoco

        desc = desc or describe(DEFAULT_ROBOT)

        def ids(kind: Any, names: tuple[str, ...] | list[str]) -> np.ndarray:
            out = np.array([mujoco.mj_name2id(model, kind, n) for n in names], dtype=int)
            missing = [n for n, i in zip(names, out) if i < 0]
            if missing:
                raise ValueError(f"the {source} {desc.name} model has no {kind.name} {missing}")
            return out

        joints = ids(mujoco.mjtObj.mjOBJ_JOINT, desc.joints)
        feet = ids(mujoco.mjtObj.mjOBJ_GEOM, desc.feet)
        home = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        return cls(
            model,
            source,
            model.jnt_qposadr[joints].copy(),
            model.jnt_dofadr[joints].copy(),
            ids(mujoco.mjtObj.mjOBJ_ACTUATOR, desc.actuators),
            feet,
            model.geom_bodyid[feet].copy(),
            int(ids(mujoco.mjtObj.mjOBJ_BODY, [desc.base])[0]),
            joints,
            int(ids(mujoco.mjtObj.mjOBJ_SITE, [desc.imu_site or "imu"])[0]),
            desc.name,
            model.key_qpos[home][model.jnt_qposadr[joints]].copy() if home >= 0 else HOME_JOINTS,
            float(model.key_qpos[home][2]) if home >= 0 else 0.46,
        )

    @property
    def mass_kg(self) -> float:
        return float(self.model.body_mass.sum())

    def home_qpos(self, *, height: float = 0.46) -> np.ndarray:
        q = np.zeros(self.model.nq)
        q[2], q[3] = height, 1.0
        q[self.qpos_adr] = self.home_joints
        return q


SpotModel = RobotModel  # the name it had when Spot was the only robot


@functools.lru_cache(maxsize=4)
def load_robot(robot: str = DEFAULT_ROBOT, source: Source = "auto") -> RobotModel:
    """The robot alone (no floor), compiled; cached per process."""
    spec, chosen = robot_spec(robot, source)
    return RobotModel.from_model(spec.compile(), chosen, describe(robot))


def load_spot(source: Source = "auto") -> RobotModel:
    """Spot's :func:`load_robot`."""
    return load_robot(DEFAULT_ROBOT, source)


@functools.lru_cache(maxsize=4)
def robot_geometry(robot: str = DEFAULT_ROBOT, source: Source = "auto") -> LegGeometry:
    """The leg geometry of :func:`load_robot`, with the stance rule's scales: Spot's as set,
    another robot's scaled by its mass and leg length against Spot's (cached: the review page
    asks for it per item)."""
    model = load_robot(robot, source)
    geo = LegGeometry.from_model(model)
    if model.name == DEFAULT_ROBOT:
        return geo
    return geo.scaled(
        LOAD_N * model.mass_kg / SPOT_MASS_KG, STANCE_HEIGHT_M * geo.leg_length_m / SPOT_LEG_M
    )


def spot_geometry(source: Source = "auto") -> LegGeometry:
    """Spot's :func:`robot_geometry`."""
    return robot_geometry(DEFAULT_ROBOT, source)


def foot_positions(
    spot: SpotModel, joints: np.ndarray, *, base_pose: np.ndarray | None = None
) -> np.ndarray:
    """Foot centres [m] for joint angles ``joints`` (N, 12) [rad]: (N, 4, 3).

    In the body frame, or in the world frame with ``base_pose`` (N, 7) ``x y z qw qx qy qz``.
    """
    # here, not at the top: keeps MuJoCo out of start-up
    import mujoco

    joints = np.atleast_2d(joints)
    data = mujoco.MjData(spot.model)
    out = np.empty((len(joints), 4, 3))
    for i, q in enumerate(joints):
        data.qpos[:] = 0
        data.qpos[3] = 1.0
        if base_pose is not None:
            data.qpos[:7] = base_pose[i]
        data.qpos[spot.qpos_adr] = q
        mujoco.mj_kinematics(spot.model, data)
        out[i] = data.geom_xpos[spot.foot_geom]
    return out
