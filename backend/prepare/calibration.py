"""p_slip that means a probability: the monotone map from the forest's vote share to the
observed slip rate, fitted on grouped out-of-fold predictions and carried by the model card.

The forest is trained on oversampled, subsampled rows, so its vote share is not the slip
rate of a real log: 0.5 there meant nothing in particular. An isotonic fit on the
out-of-fold vote shares of every evaluation tick (real class balance, no tick the fold's
model saw) turns it into one: after it, p_slip 0.5 means even odds.

Numpy only (the robot's computer runs :mod:`prepare.predict.online` with numpy and
onnxruntime); :func:`fit` alone needs scikit-learn.
"""

from __future__ import annotations

import bisect
import dataclasses
from typing import Any

import numpy as np

__all__ = ["PAPER_THRESHOLD", "Calibration", "fit", "from_card", "reliability", "threshold_rule"]

BINS = 10
PAPER_THRESHOLD = 0.5  # the paper's tau: safe mode when p_slip > 0.5


@dataclasses.dataclass(frozen=True)
class Calibration:
    """A piecewise-linear, non-decreasing map [0, 1] -> [0, 1] through ``(x, y)``; inputs
    outside ``x`` are clipped, as scikit-learn's ``IsotonicRegression(out_of_bounds="clip")``."""

    x: tuple[float, ...]
    y: tuple[float, ...]
    method: str = "isotonic"

    def __post_init__(self) -> None:
        if len(self.x) != len(self.y) or not self.x:
            raise ValueError(
                f"calibration x and y must be equal and non-empty: {len(self.x)}, {len(self.y)}"
            )
        if any(b < a for a, b in zip(self.x, self.x[1:])):
            raise ValueError("calibration x must be non-decreasing")

    def __call__(self, p: np.ndarray) -> np.ndarray:
        """Calibrated p for an array (NaN stays NaN)."""
        return np.interp(np.asarray(p, float), self.x, self.y)

    def one(self, p: float) -> float:
        """The same for one value, without numpy's per-call cost (the predictor's hot path)."""
        x, y = self.x, self.y
        if p <= x[0]:
            return y[0]
        if p >= x[-1]:
            return y[-1]
        i = bisect.bisect_right(x, p)
        x0, x1 = x[i - 1], x[i]
        return y[i - 1] if x1 == x0 else y[i - 1] + (y[i] - y[i - 1]) * (p - x0) / (x1 - x0)

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "x": list(self.x), "y": list(self.y)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Calibration:
        return cls(tuple(float(v) for v in d["x"]), tuple(float(v) for v in d["y"]), d["method"])


def from_card(card: dict[str, Any]) -> Calibration | None:
    """The card's (or a model's metrics') calibration, or None for a model trained before
    calibration or without slips to calibrate on (its p_slip is the forest's vote share)."""
    cal = card.get("calibration")
    return None if not cal or not cal.get("method") else Calibration.from_dict(cal)


def fit(p: np.ndarray, y: np.ndarray) -> Calibration:
    """Isotonic regression of the slip label on the out-of-fold vote share."""
    # here, not at the top: keeps scikit-learn out of start-up
    from sklearn.isotonic import IsotonicRegression

    iso = IsotonicRegression(y_min=0.0, y_max=1.0, out_of_bounds="clip").fit(p, y)
    return Calibration(
        tuple(float(v) for v in iso.X_thresholds_), tuple(float(v) for v in iso.y_thresholds_)
    )


def reliability(p: np.ndarray, y: np.ndarray, bins: int = BINS) -> dict[str, Any]:
    """Predicted against observed slip rate in ``bins`` equal bins of p, and the Brier score.
    Bins without ticks are left out."""
    p, y = np.asarray(p, float), np.asarray(y, float)
    idx = np.minimum((p * bins).astype(int), bins - 1)
    rows = []
    for b in range(bins):
        sel = idx == b
        if sel.any():
            rows.append(
                {
                    "lo": b / bins,
                    "hi": (b + 1) / bins,
                    "ticks": int(sel.sum()),
                    "predicted": round(float(p[sel].mean()), 4),
                    "observed": round(float(y[sel].mean()), 4),
                }
            )
    brier = float(np.mean((p - y) ** 2)) if len(p) else None
    return {"bins": rows, "brier": brier, "ticks": int(len(p))}


def threshold_rule(metrics: dict[str, Any], threshold: float | None = None) -> str:
    """Which safe-mode threshold applies and what p_slip means, in words, for a model's
    metrics (or card): ``threshold`` given means an operator's override."""
    rec = metrics.get("threshold", PAPER_THRESHOLD)
    what = (
        "calibrated p_slip"
        if (metrics.get("calibration") or {}).get("method")
        else "the forest's vote share (a model trained before calibration)"
    )
    if threshold is not None and threshold != rec:
        return f"p_slip > {threshold:g}, set by the operator (the card recommends {rec:g}); {what}"
    events = metrics.get("events") or (metrics.get("metrics") or {}).get("events") or {}
    why = events.get("chosen_by") or "chosen at training"
    return f"p_slip > {rec:g}, the card's recommendation ({why}; the paper's is 0.5); {what}"
