"""Detector evaluation against known slips (simulated ground truth): coverage vs effort."""

from __future__ import annotations

import numpy as np

from prepare.detect._items import coverage, detector_items, effort_reduction
from prepare.detect._signals import RunSignals


def curve(
    signals: RunSignals,
    scores: np.ndarray,
    slip_events: list[tuple[int, int]] | None,
    *,
    start_ns: int,
    end_ns: int,
    grid,
    detector: str = "paper",
    max_item_ns: int | None = None,
) -> list[dict[str, float]]:
    """(contamination, effort reduction, slip-event coverage, items) at each contamination,
    the items made as ``detector``'s are (on peaks, for those of ``PEAKED``; split at
    ``max_item_ns``). Without ``slip_events`` (a run with no ground truth: detection's own
    trade-off curve) the points have no coverage."""
    out = []
    for c in grid:
        w = detector_items(
            signals.t_ns,
            signals.valid,
            scores,
            detector,
            start_ns=start_ns,
            end_ns=end_ns,
            max_item_ns=max_item_ns,
            contamination=c,
        )
        point = {"contamination": c, "effort_reduction": effort_reduction(signals.t_ns, w)}
        if slip_events is not None:
            point["coverage"] = coverage(slip_events, w)
        out.append(point | {"items": len(w)})
    return out


def matched(points: list[dict[str, float]], effort: float) -> dict[str, float]:
    """The point of a curve with the most coverage among those at effort reduction >= ``effort``."""
    ok = [p for p in points if p["effort_reduction"] >= effort - 1e-12]
    if not ok:
        return {"contamination": 0.0, "effort_reduction": 1.0, "coverage": 0.0, "items": 0}
    return max(ok, key=lambda p: (p["coverage"], p["effort_reduction"]))
