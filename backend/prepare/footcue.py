"""The stance-foot slip cue as the slip model reads it: causal, unscaled, joint states only.

Detection ranks whole windows after the fact and may use odometry and per-run scaling; the
robot's predictor has neither the future nor the run. So here, per raw joint sample
(numpy and :mod:`prepare.robot` only, for the robot-side predictor):

* each foot's velocity relative to the body (``J q_dot``) and ground force (``-J^-T tau``)
  in the body frame (:mod:`prepare.robot.contact`);
* a foot is planted by :func:`prepare.robot.contact.planted` ("low and loaded"), its lowest
  height taken over the *past* ``LOW_WINDOW_NS`` only, the load along the body's z axis;
* its slide speed is its along-ground departure from the rigid motion of the planted feet,
  counted where this sample and the previous one show it (single-sample spikes vanish);
  since cue version 2 (:data:`CUE_VERSION`) of the sphere's contact point, as detection
  measures it (:func:`prepare.robot.contact.contact_points`); version 1 measured the
  sphere's centre and read a missing effort as no load, and models trained on it keep it;
* since version 3, how much of the friction a planted foot uses: its ground force along the
  ground over the force into it, ``|F_xy| / F_z`` in the body frame (0 off stance). A foot
  pushing at the friction cone's edge is about to slide, which the kinematic slide speed
  cannot see when only two feet are down (a rigid motion explains any motion of two points
  but a change of their distance);
* pooled within each tick over the raw samples in ``(tick - clock, tick]``:
  the largest slide speed, the mean slide speed and the largest load, per foot, and since
  version 3 the largest friction use. A slip of 30 ms is a sample or two: interpolating
  onto the 60 ms clock would average it away.

:func:`tick_cues` computes this for a run's arrays; :class:`CueStream` for a live stream
for the predictor, with the same functions, so both give the same numbers.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from prepare.robot.contact import (
    LOW_WINDOW_S,
    contact_points,
    contact_state,
    leg_jacobians,
    planted,
    rigid_residual,
)
from prepare.robot.joints import LEGS, efforts, positions, velocities
from prepare.robot.kinematics import LegGeometry

LOW_WINDOW_NS = int(LOW_WINDOW_S * 1e9)  # detection's window, but only the past of it
# what new models read: 1 the sphere's centre, 2 its contact point, 3 (the default since
# 2026-12-22) adds the friction use; a preset may ask for an older one (Preset.cue_version)
CUE_VERSION = 3
CUE_VERSIONS = (1, 2, 3)


def check_cue_version(v: object) -> int:
    """``v`` as a cue version, or ValueError naming it and the known ones."""
    if v not in CUE_VERSIONS or isinstance(v, bool):
        raise ValueError(f"unknown foot-cue version {v!r}; expected one of {CUE_VERSIONS}")
    return int(v)  # type: ignore[call-overload]


NAMES = tuple(
    f"{leg}_foot.{what}" for what in ("slide_max", "slide_mean", "load_max") for leg in LEGS
)  # the cues of versions 1 and 2
NAMES_V3 = NAMES + tuple(f"{leg}_foot.friction_max" for leg in LEGS)


def cue_names(version: int = CUE_VERSION) -> tuple[str, ...]:
    """The pooled cues of one version, in the order :func:`tick_cues` gives them."""
    return NAMES_V3 if check_cue_version(version) >= 3 else NAMES


def sample_state(
    geo: LegGeometry, x: np.ndarray, version: int = CUE_VERSION
) -> tuple[np.ndarray, ...]:
    """(N, 36) samples -> feet (N, 4, 3), velocity relative to the body (N, 4, 3) and the
    ground's force on each foot (N, 4, 3), all in the body frame (its z the load). From
    version 2 the feet are the spheres' contact points below the body (NaN force: efforts
    not logged); version 1: their centres (NaN force: 0)."""
    q, qd = positions(x), velocities(x)
    feet, jac = leg_jacobians(geo, q)
    rel, force = contact_state(jac, qd, efforts(x))
    if version == 1:
        return feet, rel, np.nan_to_num(force, nan=0.0)
    down = np.broadcast_to([0.0, 0.0, -1.0], (len(feet), 3))
    feet, rel = contact_points(feet, rel, q, qd, down, geo.foot_radius)
    return feet, rel, force


def _planted(
    geo: LegGeometry, z: np.ndarray, lowest: np.ndarray, load: np.ndarray, version: int
) -> np.ndarray:
    if version == 1:
        return (z - lowest < geo.stance_height_m) & (load > geo.load_n)
    return planted(z, lowest, load, geo)


def _load_cue(load: np.ndarray) -> np.ndarray:
    return np.nan_to_num(load, nan=0.0)  # the pooled load channel: 0 where not logged


def friction_use(force: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """``|F_xy| / F_z`` of each planted foot (N, 4) from its ground force (N, 4, 3) in the
    body frame; 0 off stance and where the efforts are not logged."""
    fz = force[..., 2]
    ok = planted & (fz > 0)  # a NaN force (no efforts) fails the comparison
    along = np.hypot(np.where(ok, force[..., 0], 0.0), np.where(ok, force[..., 1], 0.0))
    return np.where(ok, along / np.where(ok, fz, 1.0), 0.0)


def slide_speed(feet: np.ndarray, rel: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """Along-ground (body x-y) speed of each planted foot against the others' rigid motion
    (N, 4); 0 off stance or with fewer than two planted feet."""
    res = rigid_residual(rel, feet, planted)
    speed = np.sqrt(res[..., 0] * res[..., 0] + res[..., 1] * res[..., 1])
    return np.where(planted & np.isfinite(speed), speed, 0.0)


def causal_min(z: np.ndarray, t_ns: np.ndarray, window_ns: int) -> np.ndarray:
    """Each column's minimum over the samples in ``(t - window, t]`` (N, K): a sparse table,
    so it is exact (the same set as :class:`CueStream`'s deques) and vectorised."""
    n = len(z)
    lo = np.searchsorted(t_ns, t_ns - window_ns, side="right")
    length = np.arange(n) - lo + 1
    table = [z]
    while (1 << len(table)) <= length.max(initial=1):
        prev, half = table[-1], 1 << (len(table) - 1)
        table.append(np.minimum(prev, np.vstack([prev[half:], prev[-1:].repeat(half, 0)])))
    level = np.floor(np.log2(length)).astype(int)
    out = np.empty_like(z)
    for j in np.unique(level):
        rows = np.flatnonzero(level == j)
        a, b = lo[rows], rows - (1 << j) + 1
        out[rows] = np.minimum(table[j][a], table[j][b])
    return out


def sample_cues(
    geo: LegGeometry, t_ns: np.ndarray, x: np.ndarray, version: int = CUE_VERSION
) -> np.ndarray:
    """Per raw sample (N, 8; from version 3 (N, 12)): two-sample slide speed (4), load (4)
    and friction use (4)."""
    feet, rel, force = sample_state(geo, x, version)
    z = feet[..., 2]
    down = _planted(geo, z, causal_min(z, t_ns, LOW_WINDOW_NS), force[..., 2], version)
    return _cues(feet, rel, force, down, np.zeros((1, 4)), version)[0]


def _cues(
    feet: np.ndarray,
    rel: np.ndarray,
    force: np.ndarray,
    down: np.ndarray,
    prev: np.ndarray,
    version: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The per-sample cues of consecutive samples and the last one's slide speed, which the
    next sample's two-sample rule needs (``prev``: the one before the first sample)."""
    speed = slide_speed(feet, rel, down)
    parts = [np.minimum(speed, np.vstack([prev, speed[:-1]])), _load_cue(force[..., 2])]
    if version >= 3:
        parts.append(friction_use(force, down))
    return np.hstack(parts), speed[-1:]


def tick_cues(
    geo: LegGeometry,
    raw_t: np.ndarray,
    raw: np.ndarray,
    ticks: np.ndarray,
    clock_ns: int,
    version: int = CUE_VERSION,
) -> np.ndarray:
    """The pooled cues of every tick (M, 12; from version 3 (M, 16)) in :func:`cue_names`
    order; 0 where no raw sample falls in a tick. Only the raw samples the ticks need are
    read (a sample's cue depends on the ``LOW_WINDOW_NS`` before it and on the previous
    sample), so a part of a run gets the numbers the whole run would."""
    width = len(cue_names(version))
    if not len(ticks):
        return np.zeros((0, width))
    first = max(
        int(np.searchsorted(raw_t, ticks[0] - clock_ns - LOW_WINDOW_NS, side="right")) - 2, 0
    )
    last = int(np.searchsorted(raw_t, ticks[-1], side="right"))
    raw_t, raw = np.asarray(raw_t[first:last]), np.asarray(raw[first:last], float)
    cues = sample_cues(geo, raw_t, raw, version)
    lo = np.searchsorted(raw_t, ticks - clock_ns, side="right")
    hi = np.searchsorted(raw_t, ticks, side="right")
    out = np.zeros((len(ticks), width))
    for k in np.flatnonzero(hi > lo):  # a tick holds a handful of samples
        part = cues[lo[k] : hi[k]]
        out[k] = pool(part)
    return out


def pool(part: np.ndarray) -> np.ndarray:
    """(n, 8 or 12) samples of one tick -> (12 or 16,): slide max, slide mean, load max and
    from version 3 friction use max."""
    slide, rest = part[:, :4], part[:, 4:]
    return np.concatenate([slide.max(axis=0), slide.sum(axis=0) / len(part), rest.max(axis=0)])


class CueStream:
    """:func:`tick_cues` for a live stream (the predictor's path): samples are kept as they
    come and worked on together when their tick is taken. numpy costs about as much for one
    row as for thirty here (0.9 ms a call on this machine, almost all of it per-call
    overhead), so once per tick instead of once per sample; only the window minimum and
    the two-sample rule run sample by sample, in Python."""

    def __init__(self, geo: LegGeometry, clock_ns: int, version: int = CUE_VERSION) -> None:
        self.geo, self.clock, self.version = geo, clock_ns, check_cue_version(version)
        self.reset()

    def reset(self) -> None:
        # per foot, the ascending minima of the window (a monotonic deque: each sample is
        # added and dropped once, however high the joint-state rate)
        self.lows: list[deque[tuple[int, float]]] = [deque() for _ in range(4)]
        self.prev = np.zeros((1, 4))
        self.pending: list[tuple[int, np.ndarray]] = []

    def _lowest(self, t_ns: int, z: np.ndarray) -> list[float]:
        """Each foot's lowest height over ``(t - LOW_WINDOW_NS, t]``, this sample included."""
        out = []
        for k, q in enumerate(self.lows):
            v = float(z[k])
            while q and q[-1][1] >= v:
                q.pop()
            q.append((t_ns, v))
            while q[0][0] <= t_ns - LOW_WINDOW_NS:
                q.popleft()
            out.append(q[0][1])
        return out

    def push(self, t_ns: int, x: np.ndarray) -> None:
        """Add one finite (36,) sample, in stamp order."""
        self.pending.append((t_ns, x))

    def take(self) -> np.ndarray:
        """The pooled cues of the samples pushed since the last call (a tick's), (12,) or
        from version 3 (16,)."""
        if not self.pending:
            return np.zeros(len(cue_names(self.version)))
        x = np.vstack([x for _, x in self.pending])
        feet, rel, force = sample_state(self.geo, x, self.version)
        z = feet[..., 2]
        lowest = np.array([self._lowest(t, z[k]) for k, (t, _) in enumerate(self.pending)])
        down = _planted(self.geo, z, lowest, force[..., 2], self.version)
        cues, self.prev = _cues(feet, rel, force, down, self.prev, self.version)
        self.pending = []
        return pool(cues)
