"""The Spot model in MuJoCo: Menagerie's ``boston_dynamics_spot``, or the built-in fallback.

:func:`spot_spec` returns an editable ``mujoco.MjSpec`` (the simulator adds its
terrain); :func:`load_spot` a compiled :class:`SpotModel` with the index maps
between the 12 joints (in :data:`~prepare.robot.JOINTS` order), the model's
``qpos``/``qvel`` addresses and its actuators. Which model is in use is
reported by :func:`model_source` and recorded with each run.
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
from prepare.robot.joints import JOINTS, LEGS
from prepare.robot.kinematics import LegGeometry

log = logging.getLogger("prepare.robot")

Source = Literal["auto", "menagerie", "fallback"]
FEET: tuple[str, ...] = tuple(leg.upper() for leg in LEGS)  # foot geoms FL FR HL HR
HOME_JOINTS = np.array([0.0, 1.04, -1.8] * 4)  # Menagerie's "home" key
MENAGERIE_NAME = "boston_dynamics_spot"


@functools.lru_cache(maxsize=1)
def menagerie_dir() -> tuple[Path | None, str]:
    """Menagerie's Spot folder (or None) and why it is or is not available."""
    try:
        import mujoco_menagerie  # optional: without it, the built-in fallback model

        path = Path(mujoco_menagerie.get(MENAGERIE_NAME).path(progress=None))
    except Exception as exc:  # no package, no cache, no internet: all mean "use the fallback"
        return None, f"{type(exc).__name__}: {exc}"
    if not (path / "spot.xml").is_file():
        return None, f"{path} has no spot.xml"
    root = os.environ.get("MENAGERIE_ROOT")
    return path, f"menagerie {MENAGERIE_NAME} from {path}" + (" (MENAGERIE_ROOT)" if root else "")


def model_source(source: Source = "auto") -> str:
    """``"menagerie"`` or ``"fallback"``: what :func:`load_spot` would use."""
    if source != "auto":
        return source
    return "menagerie" if menagerie_dir()[0] is not None else "fallback"


def spot_spec(source: Source = "auto"):
    """An editable ``mujoco.MjSpec`` of Spot and the source it came from."""
    # here, not at the top: keeps MuJoCo out of start-up
    import mujoco

    chosen = model_source(source)
    if chosen == "menagerie":
        folder, why = menagerie_dir()
        if folder is None:
            raise FileNotFoundError(f"the Menagerie Spot model is not available: {why}")
        return mujoco.MjSpec.from_file(str(folder / "spot.xml")), "menagerie"
    log.info("using the built-in fallback Spot model (Menagerie: %s)", menagerie_dir()[1])
    return mujoco.MjSpec.from_string(fallback_mjcf()), "fallback"


@dataclasses.dataclass(frozen=True)
class SpotModel:
    """A compiled Spot with index maps; arrays are in :data:`JOINTS` order."""

    model: Any  # mujoco.MjModel (mujoco is imported lazily)
    source: str  # "menagerie" | "fallback"
    qpos_adr: np.ndarray  # (12,) int: qpos index of each joint
    dof_adr: np.ndarray  # (12,) int: qvel / qfrc index of each joint
    actuator: np.ndarray  # (12,) int: actuator of each joint
    foot_geom: np.ndarray  # (4,) int: FL FR HL HR foot geoms
    foot_body: np.ndarray  # (4,) int: the lower-leg body that carries each foot
    base_body: int

    @classmethod
    def from_model(cls, model, source: str) -> SpotModel:
        # here, not at the top: keeps MuJoCo out of start-up
        import mujoco

        def ids(kind, names):
            out = np.array([mujoco.mj_name2id(model, kind, n) for n in names], dtype=int)
            missing = [n for n, i in zip(names, out) if i < 0]
            if missing:
                raise ValueError(f"the {source} Spot model has no {kind.name} named {missing}")
            return out

        joints = ids(mujoco.mjtObj.mjOBJ_JOINT, JOINTS)
        feet = ids(mujoco.mjtObj.mjOBJ_GEOM, FEET)
        return cls(
            model,
            source,
            model.jnt_qposadr[joints].copy(),
            model.jnt_dofadr[joints].copy(),
            ids(mujoco.mjtObj.mjOBJ_ACTUATOR, JOINTS),
            feet,
            model.geom_bodyid[feet].copy(),
            int(ids(mujoco.mjtObj.mjOBJ_BODY, ["body"])[0]),
        )

    def home_qpos(self, *, height: float = 0.46) -> np.ndarray:
        q = np.zeros(self.model.nq)
        q[2], q[3] = height, 1.0
        q[self.qpos_adr] = HOME_JOINTS
        return q


@functools.lru_cache(maxsize=2)
def load_spot(source: Source = "auto") -> SpotModel:
    """Spot alone (no floor), compiled; cached per process."""
    spec, chosen = spot_spec(source)
    return SpotModel.from_model(spec.compile(), chosen)


@functools.lru_cache(maxsize=2)
def spot_geometry(source: Source = "auto") -> LegGeometry:
    """The leg geometry of :func:`load_spot` (cached: the review page asks for it per item)."""
    return LegGeometry.from_model(load_spot(source))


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
