"""What the body IMU and the foot-contact sensors give the stance-foot cue (numpy and SciPy):

* the body's rotation rate, the gyro less its bias, estimated where the robot stands still
  (every foot planted, the joints quiet); with it the planted feet need fit only the body's
  velocity, so a slide across a trot's diagonal (two planted feet, whose line the feet alone
  cannot tell a rotation about) is seen;
* the vertical in the body frame: the IMU's orientation where it gives one, else a
  complementary filter of gyro and accelerometer (roll and pitch; the accelerometer's
  gravity corrects the integrated gyro over ``ATTITUDE_TAU_S``);
* the body's velocity between the planted feet's fixes: the accelerometer's integral in a
  level frame (gravity taken out along the vertical, the heading from the gyro), pulled
  towards the planted feet's velocity over ``VELOCITY_TAU_S``. A slide of every planted foot
  at once moves the feet's velocity but not the integral, so it shows too;
* stance from contact sensors: a foot is planted where its sensor reads over a fifth of its
  own 95th percentile, a rule that fits raw force counts and 0/1 flags alike.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

ATTITUDE_TAU_S = 1.0  # longer than a stride, so gait accelerations barely tilt the vertical
QUIET_RAD_S = 0.1  # joints slower than this on every leg, every foot planted: standing
MIN_QUIET = 50  # standing samples needed to estimate the gyro's bias
CONTACT_SHARE = 0.2  # of a sensor's 95th percentile: its stance threshold
# the accelerometer carries the body's velocity this long between the planted feet's fixes:
# chosen on the 24 development logs without odometry (trot 900-911 and 912-923, walk 950-961)
# among 0.08-0.4 s, the one whose default kept the most events in items at ER 0.60 or more
# (bench/README, issue 41)
VELOCITY_TAU_S = 0.15
# the inertial velocity's departure from the planted feet's counts beyond this percentile of
# the run's own: leg-model and tilt errors make it depart all the time on a real robot (on the
# real Go1 trot 0.75 of planted samples stayed under the slip line with all of it, 0.89 with
# this, 0.94 with the gyro alone); chosen with VELOCITY_TAU_S (bench/README)
COMMON_MODE_PERCENTILE = 75.0
GAP_S = 0.1  # the velocity filter starts again after a gap in the joint states this long
GRAVITY = 9.81


@dataclasses.dataclass(frozen=True)
class BodySensors:
    """A run's IMU (K, 10) and foot-contact sensors (C, 4) with their stamps (ns), as
    :class:`~prepare.ingest.StoredArrays` keeps them; empty arrays for what the log lacks."""

    imu_t: np.ndarray
    imu: np.ndarray
    contact_t: np.ndarray
    contact: np.ndarray

    @classmethod
    def of(cls, arrays, first_ns: int | None = None, last_ns: int | None = None) -> BodySensors:
        """The sensors of a run's arrays, within ``[first_ns, last_ns]`` when given."""
        parts = []
        for t_name, x_name in (("imu_t_ns", "imu"), ("contact_t_ns", "contact")):
            t = np.asarray(getattr(arrays, t_name))
            lo, hi = 0, len(t)
            if first_ns is not None and last_ns is not None:
                lo, hi = (int(v) for v in np.searchsorted(t, [first_ns, last_ns], "right"))
                lo = max(lo - 1, 0)
            parts += [t[lo:hi], np.asarray(getattr(arrays, x_name)[lo:hi], float)]
        return cls(*parts)

    @functools.cached_property
    def up(self) -> np.ndarray:
        """The world's up in the body frame at the IMU's samples (K, 3), unit vectors
        (:func:`vertical`; once per sensors: the vertical and the reference both read it)."""
        up = vertical(self.imu_t, self.imu)
        return up / np.linalg.norm(up, axis=1, keepdims=True).clip(1e-12)

    @property
    def has_imu(self) -> bool:
        return len(self.imu_t) >= 2

    @property
    def has_contact(self) -> bool:
        return len(self.contact_t) >= 2


def at_stamps(t: np.ndarray, src_t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Columns of ``x`` (K, C) at ``src_t`` interpolated onto ``t`` (N,) -> (N, C)."""
    rel, src = (t - src_t[0]).astype(float), (src_t - src_t[0]).astype(float)
    return np.column_stack([np.interp(rel, src, x[:, c]) for c in range(x.shape[1])])


def vertical(imu_t: np.ndarray, imu: np.ndarray) -> np.ndarray:
    """The world's up in the body frame at each IMU sample (K, 3), unit vectors."""
    q = imu[:, 6:10]
    if np.isfinite(q).all():
        w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
        # the third row of the body-to-world rotation: world z seen from the body
        return np.column_stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)])
    # here, not at the top: keeps SciPy out of start-up
    from scipy.signal import lfilter

    gyro, acc = imu[:, :3], imu[:, 3:6]
    dt = float(np.median(np.diff(imu_t))) / 1e9 if len(imu_t) > 1 else 0.005
    roll_acc = np.arctan2(acc[:, 1], acc[:, 2])
    pitch_acc = np.arctan2(-acc[:, 0], np.hypot(acc[:, 1], acc[:, 2]))
    roll_gyro, pitch_gyro = np.cumsum(gyro[:, 0]) * dt, np.cumsum(gyro[:, 1]) * dt
    a = dt / (ATTITUDE_TAU_S + dt)  # one pole: the accelerometer's part low-passed
    lo = [a], [1.0, a - 1.0]
    roll = roll_gyro + lfilter(*lo, roll_acc - roll_gyro, zi=[(1 - a) * roll_acc[0]])[0]
    pitch = pitch_gyro + lfilter(*lo, pitch_acc - pitch_gyro, zi=[(1 - a) * pitch_acc[0]])[0]
    return np.column_stack(
        [-np.sin(pitch), np.sin(roll) * np.cos(pitch), np.cos(roll) * np.cos(pitch)]
    )


def gyro_bias(gyro: np.ndarray, planted: np.ndarray, joint_rates: np.ndarray) -> np.ndarray | None:
    """The gyro's bias (3,): its median where the robot stands still (every foot planted,
    every joint slower than ``QUIET_RAD_S``), or None with fewer than ``MIN_QUIET`` such
    samples (the gyro is then taken as it reads)."""
    quiet = planted.all(axis=1) & (np.abs(np.nan_to_num(joint_rates)) < QUIET_RAD_S).all(axis=1)
    if quiet.sum() < MIN_QUIET:
        return None
    return np.median(gyro[quiet], axis=0)


def contact_stance(t: np.ndarray, contact_t: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """(N, 4) bool at stamps ``t``: each foot's sensor over :data:`CONTACT_SHARE` of its own
    95th percentile, the sensor's latest sample at or before each stamp."""
    top = np.nanpercentile(contact, 95, axis=0)
    on = contact > CONTACT_SHARE * np.where(top > 0, top, np.inf)
    idx = np.clip(np.searchsorted(contact_t, t, side="right") - 1, 0, len(contact_t) - 1)
    return on[idx]


def rotation_residual(
    rel: np.ndarray, feet: np.ndarray, planted: np.ndarray, omega: np.ndarray
) -> np.ndarray:
    """Each foot's velocity against the body's motion (N, 4, 3), the rotation rate
    ``omega`` (N, 3) known: a planted foot satisfies ``v + w x r_i + rel_i = 0``, so ``v`` is
    the planted feet's mean of ``-(w x r_i + rel_i)``; NaN in rows with fewer than two."""
    d = rel + np.cross(omega[:, None, :], feet)
    w = planted.astype(float)[..., None]
    count = w.sum(axis=1)
    v = -(d * w).sum(axis=1) / np.maximum(count, 1)
    res = d + v[:, None, :]
    return np.where((count >= 2)[:, :, None], res, np.nan)


def _level(v: np.ndarray, up: np.ndarray, yaw: np.ndarray, back: bool = False) -> np.ndarray:
    """Body-frame vectors ``v`` (K, 3) in the level frame: the tilt that takes ``up`` (unit,
    body frame) to z, then the heading ``yaw`` [rad] about z; ``back`` undoes it. Written on
    vectors (Rodrigues' formula): a (K, 3, 3) rotation per sample made detection 4.6x the
    isolation forest alone."""
    axis = np.column_stack([up[:, 1], -up[:, 0], np.zeros(len(up))])  # up x z
    sin = np.hypot(up[:, 0], up[:, 1])
    cos = up[:, 2]
    k = axis / np.where(sin > 1e-12, sin, 1.0)[:, None]
    cy, sy = np.cos(yaw), np.sin(yaw)
    if back:  # heading back first, then the tilt back (a rotation by -angle about k)
        v = np.column_stack([cy * v[:, 0] + sy * v[:, 1], -sy * v[:, 0] + cy * v[:, 1], v[:, 2]])
        sin = -sin
    kv = (k * v).sum(axis=1, keepdims=True)
    # k x v written out (k has no z): np.cross was a fifth of this function's time
    kxv = np.column_stack(
        [k[:, 1] * v[:, 2], -k[:, 0] * v[:, 2], k[:, 0] * v[:, 1] - k[:, 1] * v[:, 0]]
    )
    out = v * cos[:, None] + kxv * sin[:, None] + k * kv * (1 - cos)[:, None]
    if back:
        return out
    return np.column_stack(
        [cy * out[:, 0] - sy * out[:, 1], sy * out[:, 0] + cy * out[:, 1], out[:, 2]]
    )


def inertial_velocity(
    t: np.ndarray,
    imu_t: np.ndarray,
    imu: np.ndarray,
    up: np.ndarray,
    omega_bias: np.ndarray,
    v_feet: np.ndarray,
) -> np.ndarray:
    """The body's velocity (N, 3) in the body frame at stamps ``t``: the accelerometer's
    integral, pulled towards the planted feet's ``v_feet`` (N, 3; NaN where fewer than two
    are planted) with time constant :data:`VELOCITY_TAU_S`. ``up`` is the vertical at the
    IMU's samples (K, 3), ``omega_bias`` the gyro's bias."""
    # here, not at the top: keeps SciPy out of start-up
    from scipy.integrate import cumulative_trapezoid
    from scipy.signal import lfilter

    src = (imu_t - imu_t[0]).astype(float) / 1e9
    yaw_rate = np.einsum("kj,kj->k", imu[:, :3] - omega_bias, up)  # about the vertical
    yaw = cumulative_trapezoid(yaw_rate, src, initial=0.0)
    acc = _level(imu[:, 3:6], up, yaw) - [0.0, 0.0, GRAVITY]
    vel = cumulative_trapezoid(acc, src, axis=0, initial=0.0)
    rel = (t - imu_t[0]).astype(float) / 1e9
    gain = np.column_stack([np.interp(rel, src, vel[:, c]) for c in range(3)])
    up_t = np.column_stack([np.interp(rel, src, up[:, c]) for c in range(3)])
    up_t /= np.linalg.norm(up_t, axis=1, keepdims=True).clip(1e-12)
    yaw_t = np.interp(rel, src, yaw)
    feet_w = _level(v_feet, up_t, yaw_t)
    ok = np.isfinite(feet_w).all(axis=1)
    if not ok.any():
        return np.full_like(v_feet, np.nan)
    idx = np.flatnonzero(ok)
    feet_w = np.column_stack([np.interp(rel, rel[idx], feet_w[idx, c]) for c in range(3)])
    dt = np.diff(rel, prepend=rel[0])
    alpha = np.median(dt[1:]) / VELOCITY_TAU_S if len(t) > 1 else 1.0
    out = np.empty_like(feet_w)
    starts = np.concatenate([[0], np.flatnonzero(dt > GAP_S), [len(t)]])
    for a, b in zip(starts[:-1], starts[1:]):
        step = np.diff(gain[a:b], axis=0, prepend=gain[a : a + 1])
        u = (1 - alpha) * step + alpha * feet_w[a:b]
        zi = (1 - alpha) * feet_w[a]
        out[a:b] = lfilter([1.0], [1.0, alpha - 1.0], u, axis=0, zi=zi[None, :])[0]
    return _level(out, up_t, yaw_t, back=True)


def common_mode(v: np.ndarray, v_feet: np.ndarray) -> np.ndarray:
    """The body's velocity (N, 3) the feet are judged against: the planted feet's own
    ``v_feet`` (the inertial ``v`` where fewer than two are planted), plus the inertial
    velocity's departure from it beyond the run's :data:`COMMON_MODE_PERCENTILE` (a slide of
    every planted foot at once departs far beyond it)."""
    base = np.where(np.isfinite(v_feet), v_feet, v)
    e = v - base
    size = np.linalg.norm(e, axis=1)
    floor = np.percentile(size, COMMON_MODE_PERCENTILE) if len(size) else 0.0
    return base + e * np.clip(1 - floor / np.maximum(size, 1e-12), 0, 1)[:, None]
