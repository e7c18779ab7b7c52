"""Per-sample inputs of the scorers, on the tick clock.

``RunSignals`` bundles what a scorer may use: the 36 signals on the tick clock
(the paper's input) and kinematic cues computed at the raw rate and pooled
onto the tick clock (the largest value within each tick), because slips last
tens of milliseconds and would blur if interpolated first:

* ``stance_speed``: the ground speed of each stance foot from measured joint
  velocities and efforts (:mod:`prepare.detect._contact`);
* ``foot_slip_speed``: the older cue, the along-ground speed of loaded feet from
  differentiated foot positions (world frame with odometry, else each loaded foot against
  the others), for the ``kinematic`` and ``combined`` detectors.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from prepare.detect._contact import ground_speed
from prepare.detect._imu import BodySensors
from prepare.ingest import StoredArrays
from prepare.robot.joints import knee_efforts, positions
from prepare.robot.kinematics import LegGeometry, feet_in_world, forward

# The "loaded foot" rule of the older cue (foot_slip_speed, which feeds the kinematic and
# combined detectors): near the *lowest foot* with a knee under torque. The
# stance detector uses the one stance rule instead, prepare.robot.contact.planted (near the
# foot's *own* lowest recent height, with the ground force from -J^-T tau).
NEAR_LOWEST_FOOT_M = 0.03  # a foot this close to the lowest foot may bear load
KNEE_LOAD_NM = 15.0  # and does when its knee carries this much torque


@dataclasses.dataclass
class RunSignals:
    """Inputs for scoring one run. Times int64 ns on the log's clock.

    ``t_ns`` (M,) ticks; ``valid`` (M,) outside gaps; ``signals`` (M, 36)
    with NaN columns for absent signals; ``foot_slip_speed`` (M, 4) [m/s]: the
    largest along-ground speed of each loaded foot within the tick (world frame
    with odometry, else relative to the other loaded feet); ``has_odometry``;
    ``stance_speed`` (M, 4) [m/s]: the largest two-sample ground speed of each
    stance foot within the tick, and ``cue`` how it was computed (the vertical and
    the velocity reference: see :func:`prepare.detect._contact.ground_speed`).
    """

    t_ns: np.ndarray
    valid: np.ndarray
    signals: np.ndarray
    foot_slip_speed: np.ndarray
    has_odometry: bool
    stance_speed: np.ndarray | None = None
    cue: dict | None = None
    stance: np.ndarray | None = None  # (M, 4) bool: a foot planted at some sample of the tick


def _pool_max(raw_t: np.ndarray, raw_x: np.ndarray, ticks: np.ndarray, period: int) -> np.ndarray:
    """Max of the (non-negative) raw rows within each tick's [tick - p/2, tick + p/2).

    Ticks are uniform with step ``period`` (even), so one tick's end is the next one's start.
    """
    lo = np.searchsorted(raw_t, ticks - period // 2)
    hi = np.searchsorted(raw_t, ticks + period // 2)
    padded = np.vstack([raw_x, np.zeros((1, raw_x.shape[1]))])  # reduceat needs idx < len
    pooled = np.maximum.reduceat(padded, np.minimum(lo, len(raw_x)), axis=0)
    return np.where((hi > lo)[:, None], pooled, 0.0)


def _stance(feet_z: np.ndarray) -> np.ndarray:
    return feet_z - feet_z.min(axis=1, keepdims=True) < NEAR_LOWEST_FOOT_M


def _loaded(feet_z: np.ndarray, knee_effort: np.ndarray) -> np.ndarray:
    """Loaded feet: near the lowest foot and, where effort is logged, a knee under load."""
    low = _stance(feet_z)
    if np.isnan(knee_effort).all():
        return low
    return low & (np.abs(np.nan_to_num(knee_effort)) > KNEE_LOAD_NM)


def foot_slip_speed(
    geo: LegGeometry,
    raw_t: np.ndarray,
    joints: np.ndarray,
    base_t: np.ndarray,
    base_pose: np.ndarray,
    knee_effort: np.ndarray | None = None,
) -> tuple[np.ndarray, bool]:
    """Along-ground speed [m/s] of each loaded foot at each raw sample: (N, 4), odometry used."""
    seconds = (raw_t - raw_t[0]) / 1e9
    knee = np.full((len(raw_t), 4), np.nan) if knee_effort is None else knee_effort
    if len(base_t) >= 2:
        pose = np.column_stack([np.interp(raw_t, base_t, base_pose[:, c]) for c in range(7)])
        pose[:, 3:] /= np.linalg.norm(pose[:, 3:], axis=1, keepdims=True).clip(1e-12)
        feet = feet_in_world(geo, joints, pose)  # (N, 4, 3)
        vel = np.gradient(feet[:, :, :2], seconds, axis=0)
        speed = np.linalg.norm(vel, axis=2)
        loaded = _loaded(feet[:, :, 2], knee)
        return np.where(loaded, speed, 0.0), True
    feet = forward(geo, joints)  # body frame
    vel = np.gradient(feet[:, :, :2], seconds, axis=0)
    loaded = _loaded(feet[:, :, 2], knee)
    count = loaded.sum(axis=1, keepdims=True).clip(1)
    mean = (vel * loaded[:, :, None]).sum(axis=1, keepdims=True) / count[:, :, None]
    # planted feet share the body's motion; a slipping one departs from the others
    speed = np.linalg.norm(vel - mean, axis=2)
    return np.where(loaded & (count >= 2), speed, 0.0), False


def run_signals(
    arrays: StoredArrays,
    geo: LegGeometry | None,
    period_ns: int,
    cues: frozenset[str] = frozenset(),
) -> RunSignals:
    """Scorer inputs. ``cues`` names the kinematic cues to compute with ``geo``:
    ``"departure"`` (``foot_slip_speed``) and ``"stance"`` (``stance_speed``); the others
    are left at zero (or None)."""
    ticks = np.asarray(arrays.tick_t_ns)
    odom = len(arrays.base_t_ns) >= 2
    out = RunSignals(
        ticks,
        np.asarray(arrays.tick_valid),
        np.asarray(arrays.tick_values),
        np.zeros((len(ticks), 4)),
        odom,
    )
    if geo is None or not cues:
        return out
    raw_t = np.asarray(arrays.raw_t_ns)
    raw = np.asarray(arrays.raw_values)
    base_t, base_pose = np.asarray(arrays.base_t_ns), np.asarray(arrays.base_pose)
    if "departure" in cues:
        speed, _ = foot_slip_speed(geo, raw_t, positions(raw), base_t, base_pose, knee_efforts(raw))
        out.foot_slip_speed = _pool_max(raw_t, speed, ticks, period_ns)
    if "stance" in cues:
        twist = np.asarray(arrays.base_twist)
        sensors = BodySensors.of(arrays)
        speed, down, out.cue = ground_speed(geo, raw_t, raw, base_t, base_pose, twist, sensors)
        out.stance_speed = _pool_max(raw_t, speed, ticks, period_ns)
        out.stance = _pool_max(raw_t, down.astype(float), ticks, period_ns) > 0
    return out
