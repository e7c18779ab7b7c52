"""What the robot's own sensors and the ground truth see at each physics step: each foot's
load and the sliding speed of its contact point, and the body IMU."""

from __future__ import annotations

import numpy as np

from prepare.robot.spot import SpotModel

TIMESTEP_S = 0.002
STANCE_MIN_S = 0.04  # a foot is in stance once loaded this long (a landing skid is not a slip)


class Feet:
    """Per physics step: load and contact-point sliding speed of each foot."""

    def __init__(self, model, spot: SpotModel, load_n: float) -> None:
        # here, not at the top: keeps MuJoCo out of start-up
        import mujoco

        self.m, self.spot, self.mj, self.load_n = model, spot, mujoco, load_n
        self.index = {int(g): i for i, g in enumerate(spot.foot_geom)}
        self.vel = np.zeros(6)
        self.loaded_steps = np.zeros(4, int)

    def measure(self, data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Load [N], contact-point sliding speed [m/s] and stance flag of each foot."""
        load, speed = self._contacts(data)
        self.loaded_steps = np.where(load > self.load_n, self.loaded_steps + 1, 0)
        return load, speed, self.loaded_steps * TIMESTEP_S >= STANCE_MIN_S

    def _contacts(self, data) -> tuple[np.ndarray, np.ndarray]:
        load, speed = np.zeros(4), np.zeros(4)
        n = data.ncon
        if n == 0:
            return load, speed
        geoms = data.contact.geom[:n]
        forces = data.efc_force[data.contact.efc_address[:n]]
        for c in range(n):
            leg = self.index.get(int(geoms[c, 0]), self.index.get(int(geoms[c, 1])))
            if leg is None or forces[c] <= load[leg]:
                continue
            load[leg] = forces[c]
            gid = self.spot.foot_geom[leg]
            self.mj.mj_objectVelocity(self.m, data, self.mj.mjtObj.mjOBJ_GEOM, gid, self.vel, 0)
            w, r = self.vel[:3], data.contact.pos[c] - data.geom_xpos[gid]
            # material point of the sphere at the contact: v + w x r (written out: np.cross is slow)
            v = self.vel[3:] + (
                w[1] * r[2] - w[2] * r[1],
                w[2] * r[0] - w[0] * r[2],
                w[0] * r[1] - w[1] * r[0],
            )
            normal = data.contact.frame[c, :3]
            tangential = v - normal * (v @ normal)
            speed[leg] = float(np.sqrt(tangential @ tangential))
        return load, speed


def imu_reading(model, data, spot: SpotModel) -> np.ndarray:
    """(7,): time [s], the base's angular velocity (a free joint's is in the body frame) and
    the proper acceleration an accelerometer at the robot's imu site reads, in the body frame:
    the origin's world acceleration less the gravity in force (slopes tilt it), plus the lever
    arm's ``a x r + w x (w x r)`` (zero for Spot's and Go1's sites, at the origin)."""
    rot = data.xmat[spot.base_body].reshape(3, 3)  # body to world
    w, alpha = data.qvel[3:6], data.qacc[3:6]
    r = model.site_pos[spot.imu_site]
    acc = rot.T @ (data.qacc[:3] - model.opt.gravity) + np.cross(alpha, r)
    acc = acc + np.cross(w, np.cross(w, r))
    return np.concatenate([[data.time], w, acc])


def long_runs(flags: np.ndarray, min_len: int) -> np.ndarray:
    """Keep only runs of True at least ``min_len`` long."""
    out = np.zeros_like(flags)
    padded = np.concatenate(([False], flags, [False]))
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    for start, end in zip(edges[::2], edges[1::2]):
        if end - start >= min_len:
            out[start:end] = True
    return out
