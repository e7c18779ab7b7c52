"""Spot's leg kinematics in numpy: forward and inverse, in the body frame.

The geometry (hip offsets, upper-leg offset, knee offset, foot offset) is read
from a compiled MuJoCo model once (:meth:`LegGeometry.from_model`); the
functions then need only numpy, so the same code can run on a robot computer.
A leg is hip x (about body x), then hip y and knee (about the leg's y axes).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from prepare.robot.joints import LEGS


@dataclasses.dataclass(frozen=True)
class LegGeometry:
    """Offsets in metres, (4, 3) in LEGS order: hip in body, upper leg in hip,
    knee in upper leg, foot centre in lower leg."""

    hip: np.ndarray
    uleg: np.ndarray
    knee: np.ndarray
    foot: np.ndarray

    @classmethod
    def from_model(cls, spot) -> LegGeometry:
        # here, not at the top: keeps MuJoCo out of start-up
        import mujoco

        m = spot.model

        def pos(part: str) -> np.ndarray:
            return np.array(
                [
                    m.body_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_{part}")]
                    for leg in LEGS
                ]
            )

        return cls(pos("hip"), pos("uleg"), pos("lleg"), m.geom_pos[spot.foot_geom].copy())

    def to_dict(self) -> dict[str, list[list[float]]]:
        return {k: getattr(self, k).tolist() for k in ("hip", "uleg", "knee", "foot")}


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
