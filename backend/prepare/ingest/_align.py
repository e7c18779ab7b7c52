"""Clean the raw samples and put them on the uniform tick clock.

Raw stamps are kept as they are (after sorting and dropping duplicates) for
replay. The tick clock starts at the first stamp and ticks every
``period_ns``; each signal is linearly interpolated onto it, and a tick
that falls in a gap longer than ``max_gap_ns`` is marked invalid, so no
window of later stages ever spans a gap.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from prepare.errors import BadSamples
from prepare.ingest._assemble import LogData
from prepare.robot import JOINTS, SIGNALS, signal_index


@dataclasses.dataclass(frozen=True)
class StoredArrays:
    """A run's arrays (as stored: memory-mapped unless loaded with ``mmap=False``). Times
    are int64 ns on the log's clock.

    raw_t_ns (N,), raw_values (N, 36); tick_t_ns (M,), tick_values (M, 36),
    tick_valid (M,) bool; base_t_ns (B,), base_pose (B, 7) ``x y z qw qx qy qz``;
    tick_base_pose (M, 7) or (0, 7) without odometry; base_twist (B, 6) ``vx vy vz wx wy
    wz`` in the body frame, or (0, 6) when the odometry has no twist (and for runs
    ingested before it was kept); imu_t_ns (K,), imu (K, 10) ``wx wy wz ax ay az qw qx qy
    qz`` (:mod:`prepare.ingest._sensors`) and tick_imu (M, 6), its gyro and accelerometer on
    the tick clock (NaN outside the IMU's span), or (0, ...) without an IMU; contact_t_ns (C,),
    contact (C, 4) the foot-contact sensors in LEGS order, or (0, 4).
    """

    raw_t_ns: np.ndarray
    raw_values: np.ndarray
    tick_t_ns: np.ndarray
    tick_values: np.ndarray
    tick_valid: np.ndarray
    base_t_ns: np.ndarray
    base_pose: np.ndarray
    tick_base_pose: np.ndarray
    base_twist: np.ndarray
    imu_t_ns: np.ndarray
    imu: np.ndarray
    tick_imu: np.ndarray
    contact_t_ns: np.ndarray
    contact: np.ndarray

    def odometry_near(self, first_ns: int, last_ns: int) -> slice:
        """The odometry samples that interpolate ``[first_ns, last_ns]`` exactly: one either
        side (np.interp holds the end values), and two at least, so a range past the
        odometry's end still has a pose to hold."""
        t = np.asarray(self.base_t_ns)
        lo, hi = (int(v) for v in np.searchsorted(t, [first_ns, last_ns]))
        lo = max(0, min(lo - 1, len(t) - 2))
        return slice(lo, max(hi + 1, lo + 2))


@dataclasses.dataclass(frozen=True)
class RunArrays(StoredArrays):
    """A run's arrays as ingest made them, with what it found: the signals the log had, those
    it derived, and its warnings (these go to the run's row, not to the arrays' files)."""

    signals_present: list[str]
    signals_derived: list[str]
    warnings: list[str]


def _sort_dedup(t: np.ndarray, x: np.ndarray, what: str, warnings: list[str]):
    if len(t) and np.any(np.diff(t) < 0):
        order = np.argsort(t, kind="stable")
        t, x = t[order], x[order]
        warnings.append(f"{what}: stamps were not in order; sorted them")
    if len(t):
        keep = np.concatenate(([True], np.diff(t) != 0))
        if not keep.all():
            warnings.append(
                f"{what}: dropped {int((~keep).sum())} samples with duplicate stamps "
                "(kept the first of each)"
            )
            t, x = t[keep], x[keep]
    return t, x


def _drop_bad(t, x, max_bad_fraction: float, warnings: list[str]):
    x = np.where(np.isinf(x), np.nan, x)
    present = ~np.all(np.isnan(x), axis=0)
    bad = np.isnan(x[:, present]).any(axis=1)
    n_bad = int(bad.sum())
    if n_bad:
        share = n_bad / len(t)
        if share > max_bad_fraction:
            raise BadSamples(
                f"{n_bad} of {len(t)} samples ({share:.0%}) have NaN or inf values; "
                f"more than PREPARE_MAX_BAD_FRACTION={max_bad_fraction:g} allows",
                bad_samples=n_bad,
                samples=len(t),
            )
        warnings.append(f"dropped {n_bad} samples with NaN or inf values")
        t, x = t[~bad], x[~bad]
    return t, x, present


def _derive_velocity(t, x, present, derived: list[str]) -> None:
    seconds = (t - t[0]) / 1e9
    for joint in JOINTS:
        p, v = signal_index(joint, "position"), signal_index(joint, "velocity")
        if present[p] and not present[v]:
            x[:, v] = np.gradient(x[:, p], seconds)
            present[v] = True
            derived.append(SIGNALS[v])


def _sensor(t, x, needed: int, ticks, name: str, warnings: list[str]):
    """A sensor's samples sorted, without duplicate stamps or samples whose first ``needed``
    fields are not finite (said on the run; nothing else is lost), and those fields on the
    tick clock (NaN outside the sensor's span). Fewer than two good samples: none."""
    t, x = _sort_dedup(np.asarray(t, np.int64), np.asarray(x, float), name, warnings)
    good = np.isfinite(x[:, :needed]).all(axis=1) if len(x) else np.zeros(0, bool)
    if len(x) and not good.all():
        warnings.append(f"{name}: dropped {int((~good).sum())} of {len(x)} samples with NaN or inf")
        t, x = t[good], x[good]
    if len(t) < 2:
        return np.zeros(0, np.int64), np.zeros((0, x.shape[1])), np.zeros((0, needed))
    inside = (ticks >= t[0]) & (ticks <= t[-1])
    on_ticks = np.where(inside[:, None], _interp(ticks, t, x[:, :needed]), np.nan)
    return t, x, on_ticks


def tick_clock(t: np.ndarray, period_ns: int, max_gap_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """Ticks ``t[0] + k * period_ns`` over ``[t[0], t[-1]]`` and whether each is outside gaps."""
    ticks = t[0] + np.arange((t[-1] - t[0]) // period_ns + 1, dtype=np.int64) * period_ns
    right = np.clip(np.searchsorted(t, ticks, side="left"), 0, len(t) - 1)
    left = np.clip(right - 1, 0, len(t) - 1)
    exact = t[right] == ticks
    valid = exact | ((t[right] - t[left]) <= max_gap_ns)
    return ticks, valid


def _interp(ticks: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.full((len(ticks), x.shape[1]), np.nan)
    tt, tk = (t - t[0]).astype(np.float64), (ticks - t[0]).astype(np.float64)
    for c in range(x.shape[1]):
        if not np.isnan(x[0, c]):
            out[:, c] = np.interp(tk, tt, x[:, c])
    return out


def align(log: LogData, *, period_ns: int, max_gap_ns: int, max_bad_fraction: float) -> RunArrays:
    warnings = list(log.warnings)
    t, x = _sort_dedup(log.stamps_ns.astype(np.int64), log.values, "joint states", warnings)
    t, x, present = _drop_bad(t, x, max_bad_fraction, warnings)
    if len(t) < 2:
        raise BadSamples(f"the log has {len(t)} usable joint-state samples; at least 2 are needed")
    x = x.copy()
    derived: list[str] = []
    _derive_velocity(t, x, present, derived)
    ticks, valid = tick_clock(t, period_ns, max_gap_ns)
    values = _interp(ticks, t, x)
    has_twist = len(log.base_twist) == len(log.base_pose) > 0
    base = np.hstack([log.base_pose, log.base_twist]) if has_twist else log.base_pose
    bt, base = _sort_dedup(log.base_stamps_ns, base, "odometry", warnings)
    bp, twist = base[:, :7], (base[:, 7:] if has_twist else np.zeros((0, 6)))
    tick_pose = np.zeros((0, 7))
    if len(bt) >= 2:
        tick_pose = _interp(ticks, bt, bp)
        q = tick_pose[:, 3:]
        tick_pose[:, 3:] = q / np.linalg.norm(q, axis=1, keepdims=True).clip(1e-12)
    gaps = int(np.sum(np.diff(t) > max_gap_ns))
    if gaps:
        warnings.append(
            f"{gaps} gaps longer than {max_gap_ns / 1e6:g} ms; the tick clock "
            "does not interpolate across them"
        )
    imu_t, imu, tick_imu = _sensor(log.imu_stamps_ns, log.imu, 6, ticks, "IMU", warnings)
    contact_t, contact, _ = _sensor(
        log.contact_stamps_ns, log.contact, 4, ticks, "foot contact", warnings
    )
    return RunArrays(
        raw_t_ns=t,
        raw_values=x,
        tick_t_ns=ticks,
        tick_values=values,
        tick_valid=valid,
        base_t_ns=bt,
        base_pose=bp,
        tick_base_pose=tick_pose,
        base_twist=twist,
        imu_t_ns=imu_t,
        imu=imu,
        tick_imu=tick_imu,
        contact_t_ns=contact_t,
        contact=contact,
        signals_present=[s for s, p in zip(SIGNALS, present) if p],
        signals_derived=derived,
        warnings=warnings,
    )
