"""Slip spans narrowed by the detection's own cue, where a span is longer than one slip.

An annotator may mark one span over an item's slips: two steps' slides and the stance
between them. Training would then learn that stance as a slip. Inside a span longer than
GATE_MIN_NS, a tick stays a slip only within GATE_PAD_NS of a tick the run's detection
flagged on a speed cue (``stance``: a stance foot's contact point sliding above the slip
line); the rest of the span is left out of training, neither slip nor no slip. A span in
which the cue flagged nothing stays whole: the cue is blind to some slides (without
odometry), and the annotator saw one there.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sqlite_utils

from prepare.detect import SPEED, flagged_ticks
from prepare.settings import Settings

# set before any measurement, not tuned: longer than most single slips of the simulator's
# truth (50-200 ms), and one tick of the default clock either side of a flag
GATE_MIN_NS = 300_000_000
GATE_PAD_NS = 60_000_000


def speed_flags(db: sqlite_utils.Database, settings: Settings, run_id: int) -> np.ndarray | None:
    """Times [ns] of the ticks the run's active detection flagged, when its score is a speed
    (None: no detection, no stored scores, or a detector whose score is no speed)."""
    found = flagged_ticks(db, settings, run_id)
    return found[1] if found is not None and found[0] in SPEED else None


def gate_spans(
    t_ns: np.ndarray,
    y: np.ndarray,
    slips: Sequence[tuple[int, int]],
    flagged: np.ndarray | None,
    clock_ns: int,
) -> tuple[np.ndarray, int]:
    """``y`` (from :func:`~prepare.train._dataset.tick_labels`) with the ticks of long
    spans far from every flagged tick set to -1, and how many were."""
    if flagged is None or not len(slips):
        return y, 0
    # a tick stands for (t - clock, t]: near a flag when a flag falls in that, padded
    lo = np.searchsorted(flagged, t_ns - clock_ns - GATE_PAD_NS, side="right")
    hi = np.searchsorted(flagged, t_ns + GATE_PAD_NS, side="right")
    near = hi > lo
    spanned, kept = np.zeros(len(t_ns), bool), np.zeros(len(t_ns), bool)
    for a, b in slips:  # a tick any span keeps stays a slip, whatever an overlapping one says
        i, j = np.searchsorted(t_ns, [a, b + clock_ns])
        spanned[i:j] = True
        whole = b - a <= GATE_MIN_NS or not near[i:j].any()
        kept[i:j] |= True if whole else near[i:j]
    cut = spanned & ~kept & (y == 1)
    out = y.copy()
    out[cut] = -1
    return out, int(cut.sum())
