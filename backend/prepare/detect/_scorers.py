"""Detectors: plain scorers ``(RunSignals) -> scores (M,)``; higher is more anomalous.

* ``paper``: the PrePARE paper's isolation forest over the standardised raw
  signals per sample (position, velocity, effort of the 12 joints).
* ``kinematic``: the along-ground speed of loaded feet from forward kinematics
  (the classic stance-foot-slip cue), the largest over the four feet, with a
  short window max so the 1 s window is centred on the whole slide.
* ``combined`` (the default): the kinematic cue (scaled by its 99th percentile)
  plus the paper's forest score (scaled to [0, 1]). On simulated logs it covers
  more slip events than either alone at the same effort reduction
  (``bench/detect.py``).

Register a new detector by adding a callable to :data:`DETECTORS`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from prepare.detect._features import RunSignals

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
    return -forest.score_samples(x)          # sklearn: lower is more abnormal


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
    p = _forest(signals, 50)          # half the trees: the forest only refines the ranking
    scale = np.percentile(k, 99) if np.any(k > 0) else 1.0
    p_unit = (p - p.min()) / max(float(np.ptp(p)), 1e-12)
    return k / max(scale, 1e-12) + p_unit


DETECTORS: dict[str, Scorer] = {"paper": paper, "kinematic": kinematic, "combined": combined}
NEEDS_KINEMATICS = {"kinematic", "combined"}      # the others skip forward kinematics
DEFAULT_DETECTOR = "combined"
