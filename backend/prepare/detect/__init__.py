"""Detect: score a run's ticks and turn anomalies into review items.

>>> from prepare.detect import DETECTORS
>>> sorted(DETECTORS)
['combined', 'kinematic', 'paper', 'stance']

Every flagged sample gets a 1 s window centred on it; overlapping windows merge
into items ``[start_ns, end_ns)`` on the log's clock; everything outside items
counts as normal. Re-running detection replaces a run's anomaly items (labels
belong to time ranges, so they survive; blind audits are kept with their sampling
share, and leases on the items that go are released).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import sqlite_utils
from typing_extensions import TypedDict

from prepare.detect._budget import within_budget
from prepare.detect._evaluate import curve
from prepare.detect._items import (
    MAX_CONTAMINATION,
    WINDOW_NS,
    candidates,
    check_operating_point,
    coverage,
    covered,
    detector_items,
    effort_reduction,
    events,
    flag,
    inside,
    merge_items,
    overlapping,
    peaks,
    windows,
)
from prepare.detect._records import Detection
from prepare.detect._scorers import CUES, DEFAULT_DETECTOR, DETECTORS, PEAKED, SPEED
from prepare.detect._signals import RunSignals, foot_slip_speed, run_signals
from prepare.detect._stored import _store, get_detection, release_held
from prepare.detect._tracks import (
    FootTracks,
    RangeTracks,
    foot_tracks,
    range_tracks,
    write_tracks_csv,
)
from prepare.errors import UnknownDetector
from prepare.ingest import StoredArrays, get_run, load_arrays
from prepare.records import Ns, record
from prepare.robot.contact import SLIP_SPEED_MPS
from prepare.robot.joints import DEFAULT_ROBOT
from prepare.robot.spot import robot_geometry
from prepare.settings import Settings

__all__ = [
    "DEFAULT_DETECTOR",
    "DETECTORS",
    "MAX_CONTAMINATION",
    "Detection",
    "FootTracks",
    "RangeTracks",
    "SLIP_SPEED_MPS",
    "ScoreTrace",
    "RunSignals",
    "PEAKED",
    "SPEED",
    "WINDOW_NS",
    "candidates",
    "check_operating_point",
    "coverage",
    "covered",
    "describe_operating_point",
    "detect_run",
    "detector_items",
    "effort_reduction",
    "events",
    "flag",
    "flagged_ticks",
    "foot_tracks",
    "write_tracks_csv",
    "release_held",
    "range_tracks",
    "foot_slip_speed",
    "get_detection",
    "inside",
    "load_scores",
    "merge_items",
    "operating_point",
    "overlapping",
    "peaks",
    "score_arrays",
    "score_trace",
    "tradeoff",
    "windows",
]

TRADEOFF_GRID = (0.005, 0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3)


@record()
class ScoreTrace(TypedDict):
    """The anomaly score per model tick (null where a tick was not scored), and the lowest
    score the detection flagged (ticks at or above it are in items)."""

    t_ns: list[Ns]
    score: list[float | None]
    cutoff: float | None
    unit: str  # "m/s" for the stance cue, "" for a score without a unit
    meaning: str  # the score in one sentence, for the review page


# what the score of each detector is, in words (the review page's anomaly plot says it)
SCORE_MEANING = {
    "stance": (
        "m/s",
        "the fastest stance foot's speed over the ground less the run's resting noise",
    ),
}
FOREST_MEANING = ("", "how unusual the joints' signals are to an isolation forest (no unit)")


def score_arrays(
    arrays: StoredArrays, detector: str, period_ns: int, robot: str = DEFAULT_ROBOT
) -> tuple[RunSignals, np.ndarray]:
    """Signals and per-tick scores of one run's arrays, with ``robot``'s kinematics."""
    if detector not in DETECTORS:
        raise UnknownDetector(
            f"unknown detector {detector!r}; expected one of {', '.join(sorted(DETECTORS))}",
            detector=detector,
        )
    geo = robot_geometry(robot) if CUES.get(detector) else None
    signals = run_signals(arrays, geo, period_ns, CUES.get(detector, frozenset()))
    return signals, DETECTORS[detector](signals)


def operating_point(
    settings: Settings, detector: str, contamination: float | None, threshold: float | None
) -> tuple[float | None, float | None]:
    """(contamination, threshold) a detection uses: those given, else the detector's default,
    a speed (``PREPARE_SLIP_CUE_MPS``) for a detector scoring in m/s, a share of ticks
    (``PREPARE_CONTAMINATION``) for the others."""
    check_operating_point(contamination, threshold)
    if contamination is None and threshold is None:
        if detector in SPEED:
            return None, settings.slip_cue_mps
        return settings.contamination, None
    return contamination, threshold


def describe_operating_point(settings: Settings, detector: str | None = None) -> str:
    """The default operating point of ``detector`` (default: ``PREPARE_DETECTOR``), in words,
    as the dashboard shows it for a site whose audits have not chosen one."""
    c, t = operating_point(settings, detector or settings.detector, None, None)
    if t is not None:
        # words for a lead's page; the setting is in the README's table
        return f"{t:g} m/s above the run's noise floor (the site's default slip-cue speed)"
    return f"the top {c:.1%} of ticks (the site's default share of anomalous ticks)"


def tradeoff(
    signals: RunSignals,
    scores: np.ndarray,
    start_ns: int,
    end_ns: int,
    max_item_ns: int | None = None,
    detector: str = "paper",
) -> list[dict[str, float]]:
    """Effort reduction and item count at each contamination of :data:`TRADEOFF_GRID` (the
    operating curve), the items split as detection splits them: :func:`curve` without
    ground truth."""
    return curve(
        signals,
        scores,
        None,
        start_ns=start_ns,
        end_ns=end_ns,
        grid=TRADEOFF_GRID,
        detector=detector,
        max_item_ns=max_item_ns,
    )


def detect_run(
    db: sqlite_utils.Database,
    settings: Settings,
    run_id: int,
    *,
    detector: str | None = None,
    contamination: float | None = None,
    threshold: float | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> Detection:
    """Score run ``run_id`` and store its review items; returns the new active detection."""
    report = progress or (lambda _f, _s: None)
    detector = detector or settings.detector
    contamination, threshold = operating_point(settings, detector, contamination, threshold)
    run = get_run(db, run_id)
    report(0.1, f"scoring with {detector}")
    signals, scores = score_arrays(
        load_arrays(settings.data_dir, run), detector, run.model_clock_ns, run.robot
    )
    report(0.7, "items")
    max_item_ns = int(round(settings.max_item_s * 1e9))
    items = detector_items(
        signals.t_ns,
        signals.valid,
        scores,
        detector,
        start_ns=run.start_ns,
        end_ns=run.end_ns,
        max_item_ns=max_item_ns,
        contamination=contamination,
        threshold=threshold,
    )
    params = {
        "contamination": contamination,
        "threshold": threshold,
        "unit": "m/s" if detector in SPEED else None,
        "peaks": detector in PEAKED,
        "window_ns": WINDOW_NS,
        "max_item_ns": max_item_ns,
        "odometry": signals.has_odometry,
        "cue": signals.cue,
        "tradeoff": tradeoff(signals, scores, run.start_ns, run.end_ns, max_item_ns, detector),
    }
    items, held = within_budget(signals.t_ns, items, settings.min_effort_reduction)
    ticks_in = int(inside(signals.t_ns, items).sum())
    params["budget"] = {
        "min_effort_reduction": settings.min_effort_reduction,
        "held": len(held),
        "held_ticks": int(inside(signals.t_ns, held).sum()),
        "released": False,
    }
    det = _store(db, run_id, detector, params, len(signals.t_ns), ticks_in, items, held)
    _save_scores(settings, det.id, signals.t_ns, scores)
    return det


def _scores_path(settings: Settings, detection_id: int):
    return settings.data_dir / "scores" / f"detection-{detection_id}.npz"


def _save_scores(settings: Settings, detection_id: int, t_ns, scores) -> None:
    # the review page plots the per-tick score; temp file and rename, never half-written
    path = _scores_path(settings, detection_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, t_ns=np.asarray(t_ns, np.int64), score=np.asarray(scores, np.float32))
    tmp.replace(path)


def load_scores(
    db: sqlite_utils.Database, settings: Settings, run_id: int
) -> tuple[str, np.ndarray, np.ndarray] | None:
    """The active detection's detector, tick times and scores of a run (None when the run
    has no detection or it predates stored scores)."""
    found = _active_scores(db, settings, run_id)
    return None if found is None else (found[0], found[1], found[2])


def _active_scores(
    db: sqlite_utils.Database, settings: Settings, run_id: int
) -> tuple[str, np.ndarray, np.ndarray, float | None] | None:
    """:func:`load_scores` and the lowest score the detection flagged."""
    row = db.execute(
        "SELECT id, detector, params FROM detections WHERE run_id = ? AND active = 1", [run_id]
    ).fetchone()
    path = _scores_path(settings, row[0]) if row else None
    if path is None or not path.exists():
        return None
    t, score, cutoff = _scores_file(str(path), path.stat().st_mtime_ns, row[2])
    return row[1], t, score, cutoff


@functools.lru_cache(maxsize=8)
def _scores_file(
    path: str, mtime_ns: int, params: str
) -> tuple[np.ndarray, np.ndarray, float | None]:
    # the review page asks for every item's trace: read a detection's scores once (they are
    # written once, and the detection's params with them); shared, so read-only
    with np.load(path) as z:
        t, score = z["t_ns"], z["score"].astype(np.float64)
    t.setflags(write=False)
    score.setflags(write=False)
    return t, score, _cutoff(json.loads(params) if params else {}, score)


def flagged_ticks(
    db: sqlite_utils.Database, settings: Settings, run_id: int
) -> tuple[str, np.ndarray] | None:
    """The active detection's detector and the sorted times [ns] of the ticks it flagged
    (None when the run has no detection or it predates stored scores)."""
    if (found := _active_scores(db, settings, run_id)) is None:
        return None
    detector, t, score, cutoff = found
    return detector, t[score >= cutoff] if cutoff is not None else t[:0]


def score_trace(
    db: sqlite_utils.Database, settings: Settings, run_id: int, start_ns: int, end_ns: int
) -> ScoreTrace | None:
    """The active detection's anomaly score in [start_ns, end_ns): {t_ns, score} (None when
    the run has no detection or it predates stored scores)."""
    found = _active_scores(db, settings, run_id)
    if found is None:
        return None
    detector, t, score, cutoff = found
    lo, hi = np.searchsorted(t, [start_ns, end_ns])
    unit, meaning = SCORE_MEANING.get(detector, FOREST_MEANING)
    return {
        "unit": unit,
        "meaning": meaning,
        "t_ns": t[lo:hi].tolist(),
        "score": [round(v, 5) if math.isfinite(v) else None for v in score[lo:hi].tolist()],
        "cutoff": None if cutoff is None else round(cutoff, 5),
    }


def _cutoff(p: dict[str, Any], score: np.ndarray) -> float | None:
    """The lowest score a detection with params ``p`` flagged (None: it flagged nothing)."""
    valid = np.isfinite(score)
    if not valid.any() or (p.get("contamination") is None and p.get("threshold") is None):
        return None
    flags = flag(score, valid, contamination=p.get("contamination"), threshold=p.get("threshold"))
    return float(score[flags].min()) if flags.any() else None  # exact: flagged_ticks compares
