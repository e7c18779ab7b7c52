"""Detectors: plain scorers ``(RunSignals) -> scores (M,)``; higher is more anomalous.

* ``paper``: the PrePARE paper's isolation forest over the standardised raw
  signals per sample (position, velocity, effort of the 12 joints).
* ``kinematic``: the along-ground speed of loaded feet from forward kinematics
  (the classic stance-foot-slip cue), the largest over the four feet, with a
  short window max so the 1 s window is centred on the whole slide.
* ``combined``: the kinematic cue (scaled by its 99th percentile) plus the paper's
  forest score (scaled to [0, 1]); the default before ``stance``.
* ``stance`` (the default): two physical cues of a foot moving while it bears load,
  each summed over the 1 s review window centred on the tick (an item is such a
  window: what ranks it is how much slip it holds, not one tick's peak) and scaled
  per run by median and MAD (so one threshold means the same on every run), then
  added: the ground speed of stance feet that two samples show, from measured joint
  velocities and efforts (:mod:`prepare.detect._contact`), and the body-frame
  departure of each loaded foot from the others (no odometry in it). Chosen on
  development logs (seeds 900-911); ``bench/detect.py`` measures it against the
  others on held-out logs with realistic sensors.

Register a new detector by adding a callable to :data:`DETECTORS`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from prepare.detect._signals import RunSignals

Scorer = Callable[[RunSignals], np.ndarray]
SEED = 0


def _standardise(x: np.ndarray) -> np.ndarray:
    present = ~np.all(np.isnan(x), axis=0)
    x = x[:, present]
    mu, sd = np.nanmean(x, axis=0), np.nanstd(x, axis=0)
    return np.nan_to_num((x - mu) / np.where(sd > 0, sd, 1.0))


def _forest(signals: RunSignals, trees: int) -> np.ndarray:
    from sklearn.ensemble import IsolationForest

    x = _standardise(signals.signals)
    forest = IsolationForest(n_estimators=trees, random_state=SEED, n_jobs=1).fit(x)
    return -forest.score_samples(x)  # sklearn: lower is more abnormal


def paper(signals: RunSignals) -> np.ndarray:
    """Isolation forest (100 trees) over the standardised signals (the paper's detector)."""
    return _forest(signals, 100)


def _window_max(x: np.ndarray, half: int) -> np.ndarray:
    if half <= 0:
        return x
    padded = np.pad(x, half, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).max(axis=1)


def kinematic(signals: RunSignals) -> np.ndarray:
    """Largest along-ground speed of a loaded foot [m/s], window max over +-1 tick."""
    return _window_max(signals.foot_slip_speed.max(axis=1), 1)


def combined(signals: RunSignals) -> np.ndarray:
    k = kinematic(signals)
    p = _forest(signals, 50)  # half the trees: the forest only refines the ranking
    scale = np.percentile(k, 99) if np.any(k > 0) else 1.0
    p_unit = (p - p.min()) / max(float(np.ptp(p)), 1e-12)
    return k / max(scale, 1e-12) + p_unit


BOX_NS = 1_000_000_000  # the review window: evidence is summed over it


def robust_scale(x: np.ndarray) -> np.ndarray:
    """(x - median) / MAD, so that a threshold means the same on every run. Where most
    ticks hold no evidence the MAD is 0; the mean absolute deviation stands in, then 1."""
    centre = float(np.median(x))
    spread = float(np.median(np.abs(x - centre)))
    if spread <= 0:
        spread = float(np.mean(np.abs(x - centre)))
    return (x - centre) / (spread if spread > 0 else 1.0)


def _window_sum(signals: RunSignals, per_tick: np.ndarray) -> np.ndarray:
    """Sum over the review window centred on each tick (gap ticks count nothing)."""
    period = int(np.median(np.diff(signals.t_ns))) if len(signals.t_ns) > 1 else BOX_NS
    width = max(1, int(round(BOX_NS / max(period, 1))) | 1)
    return np.convolve(np.where(signals.valid, per_tick, 0.0), np.ones(width), mode="same")


def stance(signals: RunSignals) -> np.ndarray:
    """Stance-foot ground speed plus body-frame foot departure, each summed over the 1 s
    window at each tick and robustly scaled."""
    if signals.stance_speed is None or signals.body_departure is None:
        raise ValueError(
            "the stance detector needs RunSignals computed with cues {'stance', 'body'}"
        )
    ground = _window_sum(signals, signals.stance_speed.max(axis=1))
    departure = _window_sum(signals, signals.body_departure.max(axis=1))
    return robust_scale(ground) + robust_scale(departure)


DETECTORS: dict[str, Scorer] = {
    "paper": paper,
    "kinematic": kinematic,
    "combined": combined,
    "stance": stance,
}
CUES: dict[str, frozenset[str]] = {
    "kinematic": frozenset({"departure"}),
    "combined": frozenset({"departure"}),
    "stance": frozenset({"stance", "body"}),
}  # others: none
DEFAULT_DETECTOR = "stance"
