"""A quadruped's leg kinematics in numpy: forward and inverse, in the body frame.

The geometry (hip offsets, upper-leg offset, knee offset, foot offset) and the stance rule's
scales are read from a compiled MuJoCo model once (:meth:`LegGeometry.from_model`); the
functions then need only numpy, so the same code can run on a robot computer.
A leg is hip x (about body x), then hip y and knee (about the leg's y axes).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

# The stance rule's scales as they were set on Spot, the reference robot
# (:func:`prepare.robot.contact.planted`); other robots scale them by mass and leg length
LOAD_N = 40.0  # ground force along the vertical that counts as load
STANCE_HEIGHT_M = 0.025  # a planted foot is this close to its own lowest recent height
FOOT_RADIUS_M = 0.036  # Spot's foot sphere (Menagerie's ``foot`` geom class)
_SCALARS = ("foot_radius", "load_n", "stance_height_m")


@dataclasses.dataclass(frozen=True)
class LegGeometry:
    """Offsets in metres, (4, 3) in LEGS order: hip in body, upper leg in hip, knee in upper
    leg, foot centre in lower leg; the foot sphere's radius [m]; and the stance rule's
    scales for this robot: the load [N] and the height above its lowest [m] of a planted
    foot. Old cards carry offsets only, and were Spot's: the scalars default to Spot's."""

    hip: np.ndarray
    uleg: np.ndarray
    knee: np.ndarray
    foot: np.ndarray
    foot_radius: float = FOOT_RADIUS_M
    load_n: float = LOAD_N
    stance_height_m: float = STANCE_HEIGHT_M

    @classmethod
    def from_model(cls, robot: Any) -> LegGeometry:
        """The offsets of a compiled robot (:class:`prepare.robot.spot.RobotModel`): the
        bodies of its hip x, hip y and knee joints, and its foot geoms."""
        m = robot.model
        bodies = np.asarray(m.jnt_bodyid[robot.joint_id]).reshape(4, 3)
        _check_leg_chain(m, robot.joint_id, bodies)
        foot = np.array([_offset_in(m, g, b) for g, b in zip(robot.foot_geom, bodies[:, 2])])
        return cls(
            m.body_pos[bodies[:, 0]].copy(),
            m.body_pos[bodies[:, 1]].copy(),
            m.body_pos[bodies[:, 2]].copy(),
            foot,
            float(m.geom_size[robot.foot_geom[0], 0]),
        )

    def scaled(self, load_n: float, stance_height_m: float) -> LegGeometry:
        return dataclasses.replace(self, load_n=load_n, stance_height_m=stance_height_m)

    @property
    def leg_length_m(self) -> float:
        """Upper leg plus lower leg to the foot centre, the front left leg's [m]."""
        return float(np.linalg.norm(self.knee[0]) + np.linalg.norm(self.foot[0]))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            k: getattr(self, k).tolist() for k in ("hip", "uleg", "knee", "foot")
        }
        return out | {k: float(getattr(self, k)) for k in _SCALARS}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LegGeometry:
        """The inverse of :meth:`to_dict`; a card written before the scalars gets Spot's."""
        hip, uleg, knee, foot = (
            np.asarray(data[k], float) for k in ("hip", "uleg", "knee", "foot")
        )
        spot = {"foot_radius": FOOT_RADIUS_M, "load_n": LOAD_N, "stance_height_m": STANCE_HEIGHT_M}
        radius, load, height = (float(data.get(k, spot[k])) for k in _SCALARS)
        return cls(hip, uleg, knee, foot, radius, load, height)


def _check_leg_chain(m: Any, joint_id: np.ndarray, bodies: np.ndarray) -> None:
    """The analytic kinematics assume hip x about x, then hip y and knee about y, with the
    leg's bodies unrotated; a model built otherwise is refused, not silently misread."""
    axes = np.asarray(m.jnt_axis[joint_id]).reshape(4, 3, 3)
    want = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 1.0, 0]])
    if not np.allclose(axes, want[None]):
        raise ValueError(f"leg joint axes {axes.tolist()} are not hip x, hip y, knee y")
    if not np.allclose(m.body_quat[bodies.ravel()], [1.0, 0, 0, 0]):
        raise ValueError("a leg body of the model is rotated; the kinematics assume none is")


def _offset_in(m: Any, geom: int, body: int) -> np.ndarray:
    """Position of ``geom``'s centre in ``body``'s frame, through unrotated child bodies
    (Spot's foot is a geom of the lower leg, Go1's a body of its own below the calf)."""
    pos, b = np.array(m.geom_pos[geom], float), int(m.geom_bodyid[geom])
    while b != body:
        if b == 0 or not np.allclose(m.body_quat[b], [1.0, 0, 0, 0]):
            raise ValueError(f"foot geom {geom} does not hang unrotated below body {body}")
        pos, b = pos + m.body_pos[b], int(m.body_parentid[b])
    return pos


def forward(geo: LegGeometry, joints: np.ndarray) -> np.ndarray:
    """Foot centres in the body frame [m]: joints (..., 12) [rad] -> (..., 4, 3)."""
    q = np.asarray(joints, float).reshape(*np.shape(joints)[:-1], 4, 3)
    hx, hy, kn = q[..., 0], q[..., 1], q[..., 2]
    # sagittal plane of the leg (x forward, z up), after hip y and knee
    kx, kz = geo.knee[:, 0], geo.knee[:, 2]
    fz = geo.foot[:, 2]
    c1, s1 = np.cos(hy), np.sin(hy)
    c2, s2 = np.cos(hy + kn), np.sin(hy + kn)
    x = kx * c1 + kz * s1 + fz * s2
    z = -kx * s1 + kz * c1 + fz * c2
    y = geo.uleg[:, 1] + geo.knee[:, 1] + geo.foot[:, 1]
    c0, s0 = np.cos(hx), np.sin(hx)
    out = np.empty(q.shape)
    out[..., 0] = geo.hip[:, 0] + geo.uleg[:, 0] + x
    out[..., 1] = geo.hip[:, 1] + c0 * y - s0 * z
    out[..., 2] = geo.hip[:, 2] + s0 * y + c0 * z
    return out


def inverse(geo: LegGeometry, feet: np.ndarray) -> np.ndarray:
    """Joint angles (..., 12) [rad] that put the foot centres at ``feet`` (..., 4, 3) [m].

    Targets out of reach are pulled onto the reachable sphere; knees bend backwards
    (negative angle), as Spot's do.
    """
    p = np.asarray(feet, float) - geo.hip - geo.uleg * np.array([1.0, 0.0, 1.0])
    d = geo.uleg[:, 1] + geo.knee[:, 1] + geo.foot[:, 1]
    py, pz = p[..., 1], p[..., 2]
    r2 = np.maximum(py**2 + pz**2, d**2 + 1e-9)
    zs = -np.sqrt(r2 - d**2)
    hx = np.arctan2(pz, py) - np.arctan2(zs, d)
    kx, kz, fz = geo.knee[:, 0], geo.knee[:, 2], geo.foot[:, 2]
    l1, l2 = np.hypot(kx, kz), -fz
    beta = np.arctan2(-kx, -kz)  # upper-leg tilt: its direction angle at hy = 0
    x = p[..., 0]
    dist = np.clip(np.hypot(x, zs), abs(l1 - l2) + 1e-6, l1 + l2 - 1e-6)
    cos_g = np.clip((dist**2 - l1**2 - l2**2) / (2 * l1 * l2), -1.0, 1.0)
    gamma = -np.arccos(cos_g)
    kn = beta + gamma
    phi = np.arctan2(-x, -zs)
    delta = np.arctan2(l2 * np.sin(gamma), l1 + l2 * np.cos(gamma))
    hy = phi - beta - delta
    hx = (hx + np.pi) % (2 * np.pi) - np.pi
    return np.stack([hx, hy, kn], axis=-1).reshape(*np.shape(feet)[:-2], 12)


def quat_to_matrix(wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) ``w x y z``."""
    w, x, y, z = np.moveaxis(np.asarray(wxyz, float), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def feet_in_world(geo: LegGeometry, joints: np.ndarray, base_pose: np.ndarray) -> np.ndarray:
    """Foot centres in the world [m]: joints (N, 12), base pose (N, 7) ``x y z qw qx qy qz``."""
    body = forward(geo, joints)  # (N, 4, 3)
    rot = quat_to_matrix(base_pose[:, 3:])  # (N, 3, 3)
    return base_pose[:, None, :3] + np.einsum("nij,nkj->nki", rot, body)
