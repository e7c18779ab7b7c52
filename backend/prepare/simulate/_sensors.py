"""Sensor models: what a log's topics carry of a walk's true state.

``realistic`` (the default) draws, per log, the imperfections real legged robots show:
encoder noise and a constant bias per joint, measured (not differentiated) joint
velocities with noise, efforts with noise and a gain error per joint, odometry that
jitters, drifts, jumps on corrections and lags the joint states (or is missing: one log
in four), stamp jitter and dropped messages on each topic. ``legacy`` is the earlier,
kinder model (small noise, exact odometry on the joint stamps) for tests that need it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from prepare.errors import BadRequest
from prepare.robot.kinematics import quat_to_matrix

SENSOR_MODELS = ("realistic", "legacy")
ODOMETRY_MODES = ("noisy", "none", "exact")
NO_ODOMETRY_SHARE = 0.25


@dataclasses.dataclass(frozen=True)
class Sensors:
    """One log's sensor draw; angles [rad], lengths [m], times [ns], shares in [0, 1]."""

    model: str
    odometry: str  # "noisy" | "none" | "exact"
    encoder_noise: float
    encoder_bias: tuple[float, ...]  # (12,) constant per joint
    velocity_noise: float  # [rad/s]
    effort_noise: float  # [N m]
    effort_gain: tuple[float, ...]  # (12,) 1 +- gain error
    stamp_jitter_ns: int  # header stamps late by U[0, jitter)
    joint_drop: float
    odom_drop: float = 0.0
    odom_latency_ns: int = 0  # odometry stamped this much after its state
    odom_jitter: float = 0.0  # white position noise per sample [m]
    odom_drift: float = 0.0  # random-walk drift [m / sqrt(s)]
    odom_jumps_per_min: float = 0.0  # corrections: persistent jumps
    odom_jump: float = 0.0  # [m] sigma of a jump
    odom_angle_noise: float = 0.0  # white attitude noise per sample [rad]
    odom_yaw_drift: float = 0.0  # [rad / sqrt(s)]
    twist_noise: float = 0.0  # linear twist [m/s]
    gyro_noise: float = 0.0  # angular twist [rad/s]

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


LEGACY = Sensors("legacy", "exact", 5e-4, (0.0,) * 12, 0.02, 0.3, (1.0,) * 12, 1_000_000, 0.003)


def draw(
    rng: np.random.Generator, model: str = "realistic", odometry: str | None = None
) -> Sensors:
    """A sensor draw for one log; ``odometry`` forces one condition (else one log in four has
    none). The same ``rng`` state gives the same draw whatever ``odometry`` forces."""
    if model not in SENSOR_MODELS:
        raise BadRequest(
            f"unknown sensor model {model!r}; expected one of {', '.join(SENSOR_MODELS)}"
        )
    if odometry is not None and odometry not in ODOMETRY_MODES:
        raise BadRequest(
            f"unknown odometry condition {odometry!r}; expected one of {', '.join(ODOMETRY_MODES)}"
        )
    if model == "legacy":
        return (
            LEGACY
            if odometry in (None, "exact")
            else dataclasses.replace(LEGACY, odometry=odometry)
        )
    u = lambda a, b, n=None: np.round(rng.uniform(a, b, n), 6)  # noqa: E731
    missing = rng.random() < NO_ODOMETRY_SHARE
    return Sensors(
        model="realistic",
        odometry=odometry or ("none" if missing else "noisy"),
        encoder_noise=float(u(0.5e-3, 2e-3)),
        encoder_bias=tuple(u(-5e-3, 5e-3, 12).tolist()),
        velocity_noise=float(u(0.02, 0.06)),
        effort_noise=float(u(0.2, 0.6)),
        effort_gain=tuple((1 + u(-0.02, 0.02, 12)).tolist()),
        stamp_jitter_ns=int(rng.integers(1_000_000, 5_000_001)),
        joint_drop=float(u(0.001, 0.01)),
        odom_drop=float(u(0.001, 0.01)),
        odom_latency_ns=int(rng.integers(1_000_000, 6_000_001)),
        odom_jitter=float(u(1e-3, 5e-3)),
        odom_drift=float(u(2e-3, 1e-2)),
        odom_jumps_per_min=float(u(0.2, 2.0)),
        odom_jump=float(u(0.005, 0.03)),
        odom_angle_noise=float(u(1e-3, 5e-3)),
        odom_yaw_drift=float(u(1e-3, 5e-3)),
        twist_noise=float(u(0.02, 0.08)),
        gyro_noise=float(u(0.005, 0.03)),
    )


@dataclasses.dataclass(frozen=True)
class ImuSensor:
    """One log's body IMU: white noise, a constant bias and a bias that drifts (a random
    walk), per axis, for the gyro [rad/s] and the accelerometer [m/s^2]; its stamps late by a
    latency and jitter, some messages dropped. No orientation (a raw IMU's)."""

    gyro_noise: float
    gyro_bias: tuple[float, float, float]
    gyro_drift: float  # [rad/s / sqrt(s)]
    accel_noise: float
    accel_bias: tuple[float, float, float]
    accel_drift: float  # [m/s^2 / sqrt(s)]
    latency_ns: int
    jitter_ns: int
    drop: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def draw_imu(rng: np.random.Generator) -> ImuSensor:
    """An IMU draw for one log, within what legged robots' MEMS IMUs show (Spot's, Unitree's):
    taken after every other draw of the log, so its other topics stay as they were."""
    u = lambda a, b, n=None: np.round(rng.uniform(a, b, n), 6)  # noqa: E731
    return ImuSensor(
        gyro_noise=float(u(0.002, 0.01)),
        gyro_bias=tuple(u(-0.01, 0.01, 3).tolist()),
        gyro_drift=float(u(1e-4, 1e-3)),
        accel_noise=float(u(0.02, 0.1)),
        accel_bias=tuple(u(-0.1, 0.1, 3).tolist()),
        accel_drift=float(u(1e-3, 1e-2)),
        latency_ns=int(rng.integers(0, 3_000_001)),
        jitter_ns=int(rng.integers(200_000, 1_000_001)),
        drop=float(u(0.0, 0.005)),
    )


def imu(s: ImuSensor, rng: np.random.Generator, t_s: np.ndarray, true: np.ndarray) -> np.ndarray:
    """IMU readings (K, 6) gyro, accelerometer of the true (K, 6) at true times ``t_s``."""
    n = len(t_s)
    dt = np.diff(t_s, prepend=t_s[0] if n else 0.0).clip(0, 1.0)
    walk = lambda sigma: np.cumsum(rng.normal(0, 1, (n, 3)) * (sigma * np.sqrt(dt))[:, None], 0)  # noqa: E731
    gyro = true[:, :3] + np.asarray(s.gyro_bias) + walk(s.gyro_drift)
    acc = true[:, 3:] + np.asarray(s.accel_bias) + walk(s.accel_drift)
    gyro = gyro + rng.normal(0, s.gyro_noise, (n, 3))
    return np.column_stack([gyro, acc + rng.normal(0, s.accel_noise, (n, 3))])


def joints(
    s: Sensors,
    rng: np.random.Generator,
    position: np.ndarray,
    velocity: np.ndarray,
    effort: np.ndarray,
) -> dict[str, np.ndarray]:
    """Joint-state readings of the true (N, 12) position, velocity and effort."""
    bias, gain = np.asarray(s.encoder_bias), np.asarray(s.effort_gain)
    return {
        "position": position + bias + rng.normal(0, s.encoder_noise, position.shape),
        "velocity": velocity + rng.normal(0, s.velocity_noise, velocity.shape),
        "effort": effort * gain + rng.normal(0, s.effort_noise, effort.shape),
    }


def odometry(
    s: Sensors, rng: np.random.Generator, t_ns: np.ndarray, pose: np.ndarray, vel: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Odometry readings at true times ``t_ns``: pose (N, 7) ``x y z qw qx qy qz`` and twist
    (N, 6) in the body frame (ROS's child frame), from the true pose and MuJoCo's free-joint
    velocity (linear in the world, angular in the body)."""
    rot = _quat_matrix(pose[:, 3:])
    twist = np.column_stack([np.einsum("nji,nj->ni", rot, vel[:, :3]), vel[:, 3:]])
    if s.odometry == "exact":
        return pose.copy(), twist
    n = len(t_ns)
    seconds = (t_ns - t_ns[0]) / 1e9
    dt = np.diff(seconds, prepend=seconds[0]).clip(0, 1.0)  # a seam's gap adds at most 1 s
    drift = np.cumsum(rng.normal(0, 1, (n, 3)) * (s.odom_drift * np.sqrt(dt))[:, None], axis=0)
    drift[:, 2] *= 0.3
    jumps = rng.random(n) < s.odom_jumps_per_min * dt / 60
    steps = np.where(jumps[:, None], rng.normal(0, s.odom_jump, (n, 3)) * [1, 1, 0.3], 0.0)
    xyz = pose[:, :3] + drift + np.cumsum(steps, axis=0) + rng.normal(0, s.odom_jitter, (n, 3))
    yaw = np.cumsum(rng.normal(0, 1, n) * s.odom_yaw_drift * np.sqrt(dt))
    angles = rng.normal(0, s.odom_angle_noise, (n, 3))
    angles[:, 2] += yaw
    quat = _quat_mul(_quat_from_rotvec(angles), pose[:, 3:])
    twist = twist + np.column_stack(
        [rng.normal(0, s.twist_noise, (n, 3)), rng.normal(0, s.gyro_noise, (n, 3))]
    )
    return np.column_stack([xyz, quat]), twist


def _quat_from_rotvec(v: np.ndarray) -> np.ndarray:
    angle = np.linalg.norm(v, axis=1, keepdims=True)
    axis = v / np.where(angle > 0, angle, 1.0)
    return np.column_stack([np.cos(angle / 2), axis * np.sin(angle / 2)])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.column_stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    return quat_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
