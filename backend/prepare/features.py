"""The slip model's features: one definition for training and for the robot-side predictor.

Imports numpy and :mod:`prepare.robot.kinematics` only (no scikit-learn, MuJoCo or
database), so the standalone predictor computes exactly what the model was trained on.

A *sequence* is one run's ticks, (T, 36) in :data:`~prepare.robot.SIGNALS`
order, with NaN rows where the log had a gap. :func:`channels` appends the derived
kinematic channels; :func:`embed` is the time-delay embedding: the feature row of tick
``t`` holds ``channel[c]`` at ``t - lag`` for each ``(c, lag)`` column of the spec, and is
NaN when any of those samples is missing, so no row spans a gap or a run boundary.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from prepare.errors import BadRequest
from prepare.footcue import CUE_VERSION, check_cue_version, cue_names
from prepare.robot.joints import DEFAULT_ROBOT, LEGS, SIGNALS, positions
from prepare.robot.kinematics import LegGeometry, forward

KINEMATIC = tuple(f"{leg}_foot.departure" for leg in LEGS)  # m/s, see foot_departure


def log_lags(history: int, count: int) -> list[int]:
    """About ``count`` lags in ``[0, history)``, dense near now and sparse in the past."""
    if history <= 1:
        return [0]
    lags = np.unique(np.round(np.geomspace(1, history, count)).astype(int) - 1)
    return sorted(set(lags.tolist()) | {0, history - 1})


@dataclasses.dataclass(frozen=True)
class FeatureSpec:
    """What a model reads. history and lookahead in ticks of clock_ns [ns];
    columns: (channel index, lag) pairs into :meth:`channel_names`."""

    clock_ns: int
    history: int
    lookahead: int
    kinematic: bool
    columns: tuple[tuple[int, int], ...]
    geometry: dict[str, Any] | None = None  # LegGeometry.to_dict(), if kinematic
    foot_cues: bool = False  # the pooled stance-foot cues of prepare.footcue (after the rest)
    # which computation of those cues (prepare.footcue.CUE_VERSION); a spec stored before
    # versions existed has none and read version 1, the foot sphere's centre
    cue_version: int = 1
    robot: str = DEFAULT_ROBOT  # a model is for one robot; a spec stored before robots: Spot

    @classmethod
    def full(
        cls,
        *,
        clock_ns: int,
        history: int,
        lookahead: int,
        lags: list[int] | None = None,
        kinematic: bool = False,
        geometry: LegGeometry | None = None,
        foot_cues: bool = False,
        cue_version: int = CUE_VERSION,
        robot: str = DEFAULT_ROBOT,
    ) -> FeatureSpec:
        """Every channel at every lag of ``lags`` (default: all of 0 .. history-1)."""
        if (kinematic or foot_cues) and geometry is None:
            raise ValueError("kinematic features need the leg geometry")
        cues = len(cue_names(cue_version)) if foot_cues else 0
        n = len(SIGNALS) + (len(KINEMATIC) if kinematic else 0) + cues
        lags = list(range(max(history, 1))) if lags is None else lags
        return cls(
            clock_ns,
            max(history, 1),
            lookahead,
            kinematic,
            tuple((c, lag) for c in range(n) for lag in lags),
            geometry.to_dict() if geometry is not None and (kinematic or foot_cues) else None,
            foot_cues,
            check_cue_version(cue_version) if foot_cues else 1,
            robot,
        )

    def check_robot(self, robot: str, what: str) -> None:
        """Refuse ``what`` (a run, a log) of another robot than the model's."""
        if robot != self.robot:
            raise BadRequest(
                f"this model is for {self.robot}; {what} is {robot}'s: train a model on "
                f"{robot}'s labelled runs (prepare train --robot {robot})",
                model_robot=self.robot,
                robot=robot,
            )

    def channel_names(self) -> list[str]:
        return (
            list(SIGNALS)
            + (list(KINEMATIC) if self.kinematic else [])
            + (list(cue_names(self.cue_version)) if self.foot_cues else [])
        )

    def column_names(self) -> list[str]:
        names = self.channel_names()
        return [f"{names[c]}@-{lag}" for c, lag in self.columns]

    def subset(self, keep: np.ndarray) -> FeatureSpec:
        """The same spec with only the columns where ``keep`` (F,) bool is true (ablation)."""
        cols = tuple(c for c, k in zip(self.columns, keep) if k)
        return dataclasses.replace(self, columns=cols)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["columns"] = [list(c) for c in self.columns]
        d["signals"] = list(SIGNALS)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FeatureSpec:
        if d.get("signals", list(SIGNALS)) != list(SIGNALS):
            raise ValueError("the model's signal order differs from this version's SIGNALS")
        return cls(
            int(d["clock_ns"]),
            int(d["history"]),
            int(d["lookahead"]),
            bool(d["kinematic"]),
            tuple((int(c), int(lag)) for c, lag in d["columns"]),
            d.get("geometry"),
            bool(d.get("foot_cues", False)),
            check_cue_version(d.get("cue_version", 1)),
            str(d.get("robot", DEFAULT_ROBOT)),
        )


def foot_departure(geo: LegGeometry, joints: np.ndarray, clock_ns: int) -> np.ndarray:
    """How fast each foot moves against the others in the body frame [m/s]: (T, 12) -> (T, 4).

    Feet planted on the ground share the body's motion, so a foot departing from the
    mean of the four is swinging or slipping. Backward differences only: the value at
    ``t`` uses ``t`` and ``t - 1``, as the predictor can; the first row is NaN.
    """
    feet = forward(geo, joints)[..., :2]  # (T, 4, 2)
    vel = np.full(feet.shape, np.nan)
    vel[1:] = np.diff(feet, axis=0) / (clock_ns / 1e9)
    return _departure(vel)


def _departure(vel: np.ndarray) -> np.ndarray:
    rel = vel - vel.mean(axis=-2, keepdims=True)
    return np.linalg.norm(rel, axis=-1)


class DepartureStep:
    """:func:`foot_departure` one new tick at a time, for the predictor's hot path.

    The same arithmetic in the same order as :func:`~prepare.robot.kinematics.forward` and
    :func:`foot_departure`, on Python floats: numpy's per-call overhead on (4,)-sized arrays
    cost 30 us a tick, this costs 5 us, and the results are bit-identical (tested), which
    the model needs: its features must be the very ones it was trained on.
    """

    def __init__(self, geo: LegGeometry, clock_ns: int) -> None:
        self.dt = clock_ns / 1e9
        self.legs = [
            (
                float(geo.hip[k, 0] + geo.uleg[k, 0]),
                float(geo.hip[k, 1]),
                float(geo.knee[k, 0]),
                float(geo.knee[k, 2]),
                float(geo.foot[k, 2]),
                float(geo.uleg[k, 1] + geo.knee[k, 1] + geo.foot[k, 1]),
            )
            for k in range(4)
        ]
        self.prev: list[tuple[float, float]] | None = None

    def reset(self) -> None:
        """Forget the previous tick (after a gap): the next departure is NaN."""
        self.prev = None

    def step(self, joints) -> list[float]:
        """(12,) joint positions [rad] of the new tick -> 4 departures [m/s] (NaN after
        :meth:`reset` or a non-finite input)."""
        q = np.asarray(joints[:12], dtype=np.float64).tolist()
        prev = self.prev
        if not all(math.isfinite(v) for v in q):  # a gap tick: NaN, as in training
            self.prev = None
            return [math.nan] * 4
        feet = self.prev = [self._foot(k, q[3 * k], q[3 * k + 1], q[3 * k + 2]) for k in range(4)]
        if prev is None:
            return [math.nan] * 4
        vel = [((a[0] - b[0]) / self.dt, (a[1] - b[1]) / self.dt) for a, b in zip(feet, prev)]
        mx = (vel[0][0] + vel[1][0] + vel[2][0] + vel[3][0]) / 4
        my = (vel[0][1] + vel[1][1] + vel[2][1] + vel[3][1]) / 4
        return [math.sqrt((vx - mx) * (vx - mx) + (vy - my) * (vy - my)) for vx, vy in vel]

    def _foot(self, k: int, hx: float, hy: float, kn: float) -> tuple[float, float]:
        h0, h1, kx, kz, fz, y = self.legs[k]
        c1, s1 = math.cos(hy), math.sin(hy)
        c2, s2 = math.cos(hy + kn), math.sin(hy + kn)
        x = kx * c1 + kz * s1 + fz * s2
        z = -kx * s1 + kz * c1 + fz * c2
        return h0 + x, h1 + math.cos(hx) * y - math.sin(hx) * z


def leg_geometry(spec: FeatureSpec) -> LegGeometry | None:
    """The link geometry carried in the spec (None when it needs no kinematics)."""
    if spec.geometry is None:
        return None
    return LegGeometry.from_dict(spec.geometry)


def spec_geometry(spec: FeatureSpec) -> LegGeometry:
    """The link geometry of a spec whose channels need it (kinematic or foot cues)."""
    geo = leg_geometry(spec)
    if geo is None:
        raise ValueError("the feature spec has kinematic channels but carries no leg geometry")
    return geo


def channels(
    spec: FeatureSpec,
    seq: np.ndarray,
    geo: LegGeometry | None = None,
    cues: np.ndarray | None = None,
) -> np.ndarray:
    """(T, 36) ticks -> (T, C) channels the spec's columns index. ``geo``
    saves rebuilding :func:`leg_geometry` on every call (the predictor's hot path);
    ``cues`` (T, 12 or 16) are the ticks' pooled foot cues (:func:`prepare.footcue.tick_cues`),
    which a spec with ``foot_cues`` needs: they come from the raw samples, not ``seq``."""
    seq = np.asarray(seq, dtype=np.float64)
    if seq.ndim != 2 or seq.shape[1] != len(SIGNALS):
        raise ValueError(f"samples must have shape (T, {len(SIGNALS)}), got {seq.shape}")
    parts = [seq]
    if spec.kinematic:
        parts.append(foot_departure(geo or spec_geometry(spec), positions(seq), spec.clock_ns))
    if spec.foot_cues:
        if cues is None or len(cues) != len(seq):
            raise ValueError("this model reads the pooled foot cues: pass cues= for every tick")
        parts.append(np.asarray(cues, dtype=np.float64))
    return parts[0] if len(parts) == 1 else np.column_stack(parts)


def _column_array(spec: FeatureSpec) -> np.ndarray:
    """spec.columns as an (F, 2) array of (channel, lag)."""
    return np.asarray(spec.columns, dtype=np.int64).reshape(-1, 2)


def embed(spec: FeatureSpec, chans: np.ndarray, ends: np.ndarray | None = None) -> np.ndarray:
    """Time-delay embedding: (T, C) channels -> (N, F) float32 rows ending at ``ends`` (N,)
    tick indices (default every tick). A row is NaN where its history is incomplete."""
    t = np.arange(len(chans)) if ends is None else np.asarray(ends)
    cols = _column_array(spec)
    idx = t[:, None] - cols[None, :, 1]
    ok = (idx >= 0).all(axis=1)
    out = chans[np.clip(idx, 0, None), cols[None, :, 0]].astype(np.float32)
    out[~ok] = np.nan
    return out


def last_row_index(spec: FeatureSpec, n_ticks: int) -> np.ndarray:
    """Flat indices into a C-contiguous (n_ticks, C) channel buffer that give :func:`embed`'s
    row ending at its last tick: ``buf.ravel()[idx]`` (F,). The predictor takes its row this
    way, one ``take`` instead of fancy indexing each tick."""
    cols = _column_array(spec)
    if (cols[:, 1] >= n_ticks).any():
        raise ValueError(f"a lag of {int(cols[:, 1].max())} ticks needs more than {n_ticks} ticks")
    return (n_ticks - 1 - cols[:, 1]) * len(spec.channel_names()) + cols[:, 0]


def history_intact(valid: np.ndarray, history: int) -> np.ndarray:
    """(T,) bool: ticks whose whole history ``[t - history + 1, t]`` is valid (no gap)."""
    bad = np.concatenate([[0], np.cumsum(~np.asarray(valid, bool))])
    t = np.arange(len(valid))
    lo = t - history + 1
    return (lo >= 0) & (bad[t + 1] - bad[np.clip(lo, 0, None)] == 0)
