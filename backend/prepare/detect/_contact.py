"""The stance-foot ground-speed cue: how fast each planted foot moves over the ground.

Physics, per raw sample and foot ``i`` (numpy only):

* the foot's velocity relative to the body is ``J_i(q) q_dot`` from the *measured*
  joint velocities (differentiating noisy positions over jittered stamps is noise);
* the ground's force on the foot is ``-J_i^-T tau_i`` from the efforts;
* what slides is the sphere's contact point: its velocity relative to the body is
  ``J_i q_dot + w_shin x (r down)`` (:func:`prepare.robot.contact.contact_points`), so a
  foot rolling as its shin turns is not taken for a slide;
* the contact point's world velocity is ``v_base + w x r_i + (that)`` with the base twist
  from odometry where the log has it. Where it does not, the planted feet themselves are the
  reference: a rigid body's velocity fitted to them, and each foot's departure from it;
* a foot is in stance by :func:`prepare.robot.contact.planted` ("low and loaded"), its
  lowest height taken over a window centred on the sample (after the fact);
* a slip lasts tens of milliseconds, so a foot's speed counts only where two consecutive
  stance samples show it.

:func:`ground_speed` puts these together for one run's raw samples.
"""

from __future__ import annotations

import numpy as np

from prepare.detect._imu import (
    BodySensors,
    at_stamps,
    common_mode,
    contact_stance,
    gyro_bias,
    inertial_velocity,
    rotation_residual,
)
from prepare.robot.contact import (
    LOW_WINDOW_S,
    contact_points,
    contact_state,
    leg_jacobians,
    planted,
    rigid_residual,
)
from prepare.robot.joints import efforts, positions, velocities
from prepare.robot.kinematics import LegGeometry, quat_to_matrix


def running_min(x: np.ndarray, t_s: np.ndarray, window_s: float) -> np.ndarray:
    """Minimum of each column over the centred window ``[t - w/2, t + w/2]`` (N, K)."""
    # here, not at the top: keeps SciPy out of start-up
    from scipy.ndimage import minimum_filter1d

    dt = float(np.median(np.diff(t_s))) if len(t_s) > 1 else 1.0
    size = max(1, int(round(window_s / max(dt, 1e-6))) | 1)
    return minimum_filter1d(x, size=size, axis=0, mode="nearest")


HOLD_S = 0.01  # a foot's speed counts once it has been planted this long
# Without efforts "loaded" cannot be read; a foot that is low and lifting or landing faster
# than this along the vertical is not planted. Set on the real Go1 trot (a development log):
# it kept 94% of its kinematically planted samples under the slip line against 82% without.
STILL_MPS = 0.2
STILL_S = 0.02  # the vertical rate is smoothed over this long (differentiated positions)


def stance(
    feet_up: np.ndarray, load_up: np.ndarray, t_s: np.ndarray, geo: LegGeometry | None = None
) -> np.ndarray:
    """(N, 4) bool: planted ("low and loaded"), the lowest height over a centred window.
    ``feet_up`` is each foot's height along the vertical, ``load_up`` the ground force along
    it (NaN: effort not logged, then "low and still": :data:`STILL_MPS`); the scales are
    ``geo``'s (Spot's without it)."""
    down = planted(feet_up, running_min(feet_up, t_s, LOW_WINDOW_S), load_up, geo)
    if np.isfinite(load_up).any() or len(t_s) < 3:
        return down
    # here, not at the top: keeps SciPy out of start-up
    from scipy.ndimage import uniform_filter1d

    dt = float(np.median(np.diff(t_s)))
    rate = np.abs(np.gradient(feet_up, t_s, axis=0))
    size = max(1, int(round(STILL_S / max(dt, 1e-6))) | 1)
    return down & (uniform_filter1d(rate, size=size, axis=0, mode="nearest") < STILL_MPS)


def settled(down: np.ndarray, t_s: np.ndarray, hold_s: float = HOLD_S) -> np.ndarray:
    """(N, 4) bool: planted for at least ``hold_s`` (at 50 Hz: this sample and the one
    before). The truth counts a foot in stance once loaded for 40 ms, so a landing's skid is
    not a slip; here too: on development logs it raised the events held at effort reduction
    0.7 from 0.79 to 0.85, where waiting a sample longer lost the walk's early slips. Only
    the speed waits: the planted feet that are the reference do not."""
    n = np.arange(len(down))[:, None]
    start = np.maximum.accumulate(np.where(down, 0, n + 1), axis=0)  # first planted sample
    since = t_s[np.minimum(start, len(down) - 1)]
    return down & (t_s[:, None] - since >= hold_s - 1e-9)


def two_samples(speed: np.ndarray, stance: np.ndarray) -> np.ndarray:
    """Speed of a stance foot that two consecutive stance samples show: at sample ``k`` the
    larger of min(s[k-1], s[k]) and min(s[k], s[k+1]), counting only stance samples.
    Single-sample spikes vanish (a toe-off's brief skid among them: the simulator's slips
    last at least 30 ms); a slide keeps its speed. (N, 4) -> (N, 4), 0 off stance."""
    on = np.where(stance, np.nan_to_num(speed), 0.0)
    zero = np.zeros_like(on[:1])
    return np.maximum(
        np.minimum(on, np.vstack([zero, on[:-1]])), np.minimum(on, np.vstack([on[1:], zero]))
    )


def world_rotation(raw_t: np.ndarray, base_t: np.ndarray, base_pose: np.ndarray) -> np.ndarray:
    """Body-to-world rotations (N, 3, 3) at the raw stamps from the odometry's attitude."""
    q = np.column_stack([np.interp(raw_t, base_t, base_pose[:, c]) for c in range(3, 7)])
    return quat_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True).clip(1e-12))


RAYLEIGH_P90 = 1.82  # p90 / median of the norm of 2-D Gaussian noise: sqrt(ln 10 / ln 2)


def noise_floor(speed: np.ndarray, down: np.ndarray) -> float:
    """The speed [m/s] that a run's planted feet exceed one sample in ten from sensor noise
    alone: :data:`RAYLEIGH_P90` times the median of ``speed`` (the two-sample speed, 0 on a
    foot's first planted sample) over its planted samples. Most of the time a planted foot
    rests, so what it shows is noise (encoders, velocities, the odometry's twist): on the
    development logs the median was about 0.01 m/s against the planted feet, 0.02-0.035
    against exact odometry and 0.035-0.065 against noisy odometry. From the median, so a run
    on ice that slips a third of the time does not raise it. 0 with no planted sample."""
    on = speed[down]
    return float(RAYLEIGH_P90 * np.median(on)) if on.size else 0.0


def ground_speed(
    geo: LegGeometry,
    raw_t: np.ndarray,
    raw: np.ndarray,
    base_t: np.ndarray,
    base_pose: np.ndarray,
    base_twist: np.ndarray,
    sensors: BodySensors | None = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Along-ground speed [m/s] of each stance foot that two samples show (N, 4), the stance
    of each foot (N, 4) bool, and how it
    was computed: ``{"vertical": "odometry" | "imu" | "body", "reference": "odometry twist" |
    "imu gyro and accelerometer" | "imu gyro" | "planted feet", "stance": ..., "point":
    "contact", "noise_floor_mps": ...}``
    (:func:`stance_ground_speed`, :func:`noise_floor`).
    ``raw`` is (N, 36) in SIGNALS order; a run without measured velocities has them derived
    at ingest, without efforts the load gate is left out."""
    speed, down, how = stance_ground_speed(geo, raw_t, raw, base_t, base_pose, base_twist, sensors)
    floor = round(noise_floor(speed, down), 5)
    return speed, down, {**how, "noise_floor_mps": floor, "meaning": meaning(how)}


def stance_ground_speed(
    geo: LegGeometry,
    raw_t: np.ndarray,
    raw: np.ndarray,
    base_t: np.ndarray,
    base_pose: np.ndarray,
    base_twist: np.ndarray,
    sensors: BodySensors | None = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """:func:`ground_speed` with the stance of each foot (N, 4) bool beside it. What the log
    has decides (``how``): the vertical from the odometry, else the IMU, else the body's z;
    stance from contact sensors, else "low and loaded" (low alone without efforts); the
    reference from the odometry's twist, else the gyro, else the planted feet."""
    t_s = (raw_t - raw_t[0]) / 1e9
    q, qd = positions(raw), velocities(raw)
    centres, jac = leg_jacobians(geo, q)
    rel, force = contact_state(jac, qd, efforts(raw))
    has_pose = len(base_t) >= 2
    # the gyro and accelerometer at the joints' stamps, once, for the vertical and the reference
    imu = (
        at_stamps(raw_t, sensors.imu_t, sensors.imu[:, :6])
        if sensors is not None and sensors.has_imu
        else None
    )
    up, vertical = _vertical(raw_t, base_t, base_pose, sensors if imu is not None else None)
    feet, rel = contact_points(centres, rel, q, qd, -up, geo.foot_radius)
    if sensors is not None and sensors.has_contact:
        down, rule = contact_stance(raw_t, sensors.contact_t, sensors.contact), "contact sensors"
    else:
        load = np.einsum("nj,nlj->nl", up, force)
        down = stance(np.einsum("nj,nlj->nl", up, feet), load, t_s, geo)
        rule = "low and loaded" if np.isfinite(load).any() else "low and still (no efforts)"
    if has_pose and len(base_twist) == len(base_t):
        twist = np.column_stack([np.interp(raw_t, base_t, base_twist[:, c]) for c in range(6)])
        vel = twist[:, None, :3] + np.cross(twist[:, None, 3:], feet) + rel
        reference = "odometry twist"
    elif imu is not None:
        vel, reference = _imu_residual(raw_t, sensors, imu[:, :3], rel, feet, down, qd)
    else:
        vel = rigid_residual(rel, feet, down)
        reference = "planted feet"
    along = vel - up[:, None, :] * np.einsum("nlj,nj->nl", vel, up)[..., None]
    speed = np.linalg.norm(along, axis=2)
    how = {"vertical": vertical, "reference": reference, "stance": rule, "point": "contact"}
    return two_samples(speed, settled(down, t_s)), down, how


def _vertical(
    raw_t: np.ndarray, base_t: np.ndarray, base_pose: np.ndarray, sensors: BodySensors | None
) -> tuple[np.ndarray, str]:
    """The world's up in the body frame at the raw stamps (N, 3), and where it came from."""
    if len(base_t) >= 2:
        return world_rotation(raw_t, base_t, base_pose)[:, 2, :], "odometry"
    if sensors is not None:
        # at the IMU's own rate (filtering at the joints' rate moved which peaks the review
        # budget keeps: the demo's share in items 0.71 -> 0.64), then onto the joints' stamps
        up = at_stamps(raw_t, sensors.imu_t, sensors.up)
        return up / np.linalg.norm(up, axis=1, keepdims=True).clip(1e-12), "imu"
    return np.broadcast_to([0.0, 0.0, 1.0], (len(raw_t), 3)), "body"


IMU_REFERENCE = "imu gyro and accelerometer"


def _imu_residual(raw_t, sensors, gyro, rel, feet, down, qd) -> tuple[np.ndarray, str]:
    """Each foot's velocity against the body's motion (N, 4, 3): the gyro's rotation rate
    and the accelerometer's velocity between the planted feet's fixes."""
    bias = gyro_bias(gyro, down, qd)
    b = bias if bias is not None else np.zeros(3)
    omega = gyro - b
    unknown = "" if bias is not None else " (bias not estimated: no standing)"
    if not np.isfinite(sensors.imu[:, 3:6]).all():  # a gyro alone: the planted feet's velocity
        return rotation_residual(rel, feet, down, omega), "imu gyro" + unknown
    what = IMU_REFERENCE + unknown
    d = rel + np.cross(omega[:, None, :], feet)
    w = down.astype(float)[..., None]
    count = w.sum(axis=1)
    v_feet = np.where(count >= 2, -(d * w).sum(axis=1) / np.maximum(count, 1), np.nan)
    v = inertial_velocity(raw_t, sensors.imu_t, sensors.imu, sensors.up, b, v_feet)
    return d + common_mode(v, v_feet)[:, None, :], what


_REFERENCE_MEANS = {
    "odometry twist": "Feet are judged against the odometry's twist: any foot's slide shows, "
    "as far as the odometry is true.",
    "imu gyro": "Feet are judged against the gyro's rotation and the planted feet's velocity: "
    "a slide shows even across a trot's diagonal; leg-model and timing errors add noise.",
    IMU_REFERENCE: "Feet are judged against the body's motion from the IMU (the gyro's "
    "rotation, the accelerometer's velocity between the planted feet's fixes): a slide shows "
    "across a trot's diagonal and when every planted foot slides at once; leg-model, tilt and "
    "timing errors add noise.",
    "planted feet": "Feet are judged against each other only: a slide that a turn of the body "
    "could explain (two planted feet on a trot's diagonal) does not show, so recall is lower.",
}
_STANCE_MEANS = {
    "contact sensors": " Stance is the foot sensors'.",
    "low and loaded": " Stance is low and loaded, from kinematics and efforts.",
    "low and still (no efforts)": " Without efforts stance is low and still: a foot touching "
    "down or lifting off may count as planted for a few samples, and show as speed.",
}


def meaning(how: dict) -> str:
    """One sentence on what the reference and the stance rule mean for recall."""
    ref = how["reference"].split(" (")[0]
    return _REFERENCE_MEANS.get(ref, "") + _STANCE_MEANS.get(how["stance"], "")
