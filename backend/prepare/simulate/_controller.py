"""Two walks from one foot-trajectory generator, inverse kinematics and feed-forward terms.

The controller sees only the robot's own state (joint angles, base attitude and
velocity), never the ground's friction. Stance feet sweep backwards in the body frame,
swing feet follow a raised arc to a Raibert-style placement. The ``trot`` (the default)
alternates diagonal legs (FL+HR, FR+HL) with a linear sweep; the ``walk`` is slower, with
longer stance (duty 0.65-0.75, so three or four feet are down much of the time), each hind
foot lifting and landing a twentieth of a cycle after its diagonal fore foot, on a crouched,
wider stance with the feet placed behind the hips, so the shins turn otherwise in stance.
(A walk with one leg at a time, HL FL HR FR, fell over or dragged its swing foot without a
body sway this controller does not have; and stance sweeps other than linear move feet at
different phases of stance against each other, so both walks sweep linearly.)

Two feed-forward terms make the position servos track: the torque that carries the
body weight (``-J^T f`` over stance legs, as a target offset ``tau / kp``) and the servo's
damping (``kv/kp * qdot``). Spot's actuators are position servos; a robot whose motors take
torque (Go1's) gets the PD loop of its description, run at every physics step
(:class:`Servo`), as its own low-level controller runs it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from prepare.robot.kinematics import LegGeometry, forward, inverse
from prepare.robot.robots import describe
from prepare.robot.spot import SpotModel

PHASE = (0.0, 0.5, 0.5, 0.0)  # FL FR HL HR: a trot
WALK_PHASE = (0.0, 0.5, 0.55, 0.05)  # a walking trot: each hind foot lands after its fore
CONTROLLERS = ("trot", "walk")


@dataclasses.dataclass
class Gait:
    period_s: float = 0.5
    duty: float = 0.5
    swing_height_m: float = 0.09
    speed_mps: float = 0.0  # commanded forward speed, ramped towards target_speed_mps
    target_speed_mps: float = 0.5
    yaw_rate: float = 0.0  # commanded turn [rad/s], ramped towards target_yaw_rate
    target_yaw_rate: float = 0.0
    accel_mps2: float = 0.5
    attitude_gain: float = 0.8
    raibert_gain: float = 0.05
    phase: tuple[float, float, float, float] = PHASE
    width_m: float = 0.0  # feet placed this much further out than the hips
    crouch_m: float = 0.0  # the body this much lower than at home
    reach_m: float = 0.0  # feet placed this much ahead of home (negative: behind)


GAIT_FIELDS = ("period_s", "duty", "swing_height_m", "phase", "width_m", "crouch_m", "reach_m")
"""What a log's walk parameters (``prepare.simulate.WalkParams``) set of the gait."""


def _swing_x(s: np.ndarray, step: float, duty: float) -> np.ndarray:
    """Swing from -step/2 to +step/2 (cubic Hermite) that leaves and lands at the stance
    sweep's speed, so a landing foot meets the ground at rest instead of skidding."""
    tangent = -step * (1 - duty) / duty
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * (-step / 2) + h10 * tangent + h01 * (step / 2) + h11 * tangent


class Servo:
    """The joints' position servos: :attr:`target` [rad] per joint, applied every physics
    step. The gains are the position actuators' (Spot's) or the description's PD loop, whose
    torque is clipped to the motors' range."""

    def __init__(self, robot: SpotModel) -> None:
        m, pd = robot.model, describe(robot.name).servo
        self.robot, self.torque = robot, pd is not None
        if pd is None:
            self.kp = m.actuator_gainprm[robot.actuator, 0].copy()
            self.kv = -m.actuator_biasprm[robot.actuator, 2].copy()
        else:
            self.kp, self.kv = np.full(12, pd[0]), np.full(12, pd[1])
        self.low, self.high = m.actuator_ctrlrange[robot.actuator].T.copy()
        self.target = robot.home_joints.copy()

    def apply(self, data) -> None:
        r = self.robot
        if not self.torque:
            data.ctrl[r.actuator] = self.target
            return
        q, qd = data.qpos[r.qpos_adr], data.qvel[r.dof_adr]
        tau = self.kp * (self.target - q) - self.kv * qd
        data.ctrl[r.actuator] = np.clip(tau, self.low, self.high)


class Trot:
    def __init__(self, spot: SpotModel, gait: Gait | None = None) -> None:
        # here, not at the top: keeps MuJoCo out of start-up
        import mujoco

        self.spot, self.gait = spot, gait or Gait()
        self.geo = LegGeometry.from_model(spot)
        self.servo = Servo(spot)
        self.home_feet = forward(self.geo, spot.home_joints)
        g = self.gait
        self.home_feet[:, 1] += np.sign(self.home_feet[:, 1]) * g.width_m
        self.home_feet[:, 0] += g.reach_m
        self.home_feet[:, 2] += g.crouch_m
        self.phase = np.asarray(g.phase, float)
        m = spot.model
        self.kp, self.kv = self.servo.kp, self.servo.kv
        self.mass = float(m.body_subtreemass[spot.base_body])
        self._jac = np.zeros((3, m.nv))
        self._mj = mujoco
        self._prev: np.ndarray | None = None
        self._last_t: float | None = None
        self.phase0 = 0.0

    def reset(self, t: float) -> None:
        self._prev, self._last_t, self.phase0 = None, None, t
        self.gait.speed_mps = self.gait.yaw_rate = 0.0  # start from standing still

    def stance(self, t: float) -> np.ndarray:
        return ((t - self.phase0) / self.gait.period_s + self.phase) % 1.0 < self.gait.duty

    def _ramp(self, dt: float) -> None:
        g = self.gait
        g.speed_mps += np.clip(
            g.target_speed_mps - g.speed_mps, -g.accel_mps2 * dt, g.accel_mps2 * dt
        )
        g.yaw_rate += np.clip(g.target_yaw_rate - g.yaw_rate, -dt, dt)

    def targets(self, model, data) -> np.ndarray:
        """Position targets (12,) [rad] for the actuators at ``data.time``."""
        g = self.gait
        dt = data.time - self._last_t if self._last_t is not None else model.opt.timestep
        self._last_t = data.time
        self._ramp(dt)
        ph = ((data.time - self.phase0) / g.period_s + self.phase) % 1.0
        stance = ph < g.duty
        rot = data.xmat[self.spot.base_body].reshape(3, 3)
        v_body = rot.T @ data.qvel[:3]
        roll, pitch = np.arctan2(rot[2, 1], rot[2, 2]), -np.arcsin(np.clip(rot[2, 0], -1, 1))
        step = g.speed_mps * g.period_s * g.duty
        feet = self.home_feet.copy()
        s_st = ph / g.duty
        s_sw = (ph - g.duty) / (1 - g.duty)
        feet[:, 0] += np.where(
            stance,
            step / 2 - step * s_st,
            _swing_x(np.clip(s_sw, 0, 1), step, g.duty)
            + g.raibert_gain * (v_body[0] - g.speed_mps),
        )
        feet[:, 1] += np.where(stance, 0.0, g.raibert_gain * v_body[1])
        # turning: stance feet rotate about the body centre against the turn, swing feet with it
        t_stance = g.period_s * g.duty
        psi = g.yaw_rate * t_stance * np.where(stance, 0.5 - s_st, s_sw - 0.5)
        c, s = np.cos(psi), np.sin(psi)
        feet[:, 0], feet[:, 1] = c * feet[:, 0] - s * feet[:, 1], s * feet[:, 0] + c * feet[:, 1]
        lift = np.clip(s_sw, 0, 1)
        feet[:, 2] += np.where(stance, 0.0, g.swing_height_m * 16 * lift**2 * (1 - lift) ** 2)
        feet[:, 2] -= g.attitude_gain * (feet[:, 0] * np.sin(pitch) - feet[:, 1] * np.sin(roll))
        q = inverse(self.geo, feet)
        qdot = np.zeros(12) if self._prev is None else (q - self._prev) / max(dt, 1e-6)
        self._prev = q
        return q + self._weight_offsets(model, data, stance) + self.kv / self.kp * qdot

    def _weight_offsets(self, model, data, stance: np.ndarray) -> np.ndarray:
        out = np.zeros(12)
        n = max(1, int(stance.sum()))
        force = np.array([0.0, 0.0, self.mass * 9.81 / n])
        for leg in np.flatnonzero(stance):
            self._mj.mj_jac(
                model,
                data,
                self._jac,
                None,
                data.geom_xpos[self.spot.foot_geom[leg]],
                self.spot.foot_body[leg],
            )
            cols = self.spot.dof_adr[3 * leg : 3 * leg + 3]
            out[3 * leg : 3 * leg + 3] = (
                -(self._jac[:, cols].T @ force) / self.kp[3 * leg : 3 * leg + 3]
            )
        return out
