"""Detectors: plain scorers ``(RunSignals) -> scores (M,)``; higher is more anomalous.

* ``paper``: the PrePARE paper's isolation forest over the standardised raw
  signals per sample (position, velocity, effort of the 12 joints).
* ``kinematic``: the along-ground speed of loaded feet from forward kinematics
  (the classic stance-foot-slip cue), the largest over the four feet, with a
  short window max so the 1 s window is centred on the whole slide.
* ``combined``: the kinematic cue (scaled by its 99th percentile) plus the paper's
  forest score (scaled to [0, 1]); the default before ``stance``.
* ``stance`` (the default): the ground speed [m/s] of the contact point of each stance
  foot that two samples show, from measured joint velocities and efforts
  (:mod:`prepare.detect._contact`), the largest over the feet in each tick, less the run's
  noise floor (:func:`prepare.detect._contact.noise_floor`: what resting feet show one
  sample in ten). An excess speed has a physical meaning, so its operating point is a speed
  (``PREPARE_SLIP_CUE_MPS``), the same on every log, and its items are centred on the cue's
  peaks (:data:`PEAKED`, :func:`prepare.detect._items.peaks`). Without the floor, one speed
  meant effort reduction 0.12 on held-out logs with noisy odometry and 0.69 on those
  without any (trot seeds 7001-7024, walk 8101-8112); on development logs the floor raised
  the events held at effort reduction 0.7 from 0.85 to 0.92. Chosen on development logs
  (trot seeds 900-911, walk seeds 950-955); ``bench/detect.py`` measures it against the
  others on held-out logs of both walking controllers.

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
    # here, not at the top: keeps scikit-learn out of start-up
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


def stance(signals: RunSignals) -> np.ndarray:
    """The largest contact-point ground speed of a stance foot in each tick above the run's
    noise floor [m/s]."""
    if signals.stance_speed is None:
        raise ValueError("the stance detector needs RunSignals computed with cues {'stance'}")
    floor = float((signals.cue or {}).get("noise_floor_mps", 0.0))
    return np.where(signals.valid, np.maximum(signals.stance_speed.max(axis=1) - floor, 0.0), 0.0)


DETECTORS: dict[str, Scorer] = {
    "paper": paper,
    "kinematic": kinematic,
    "combined": combined,
    "stance": stance,
}
CUES: dict[str, frozenset[str]] = {
    "kinematic": frozenset({"departure"}),
    "combined": frozenset({"departure"}),
    "stance": frozenset({"stance"}),
}  # others: none
DEFAULT_DETECTOR = "stance"
PEAKED = frozenset({"stance"})  # detectors whose items are centred on peaks of their score
SPEED = frozenset({"stance"})  # detectors whose score is a speed [m/s]: their operating
# point is PREPARE_SLIP_CUE_MPS, the others' PREPARE_CONTAMINATION
