"""The one estimator of detector recall: the dashboard's figure and the recall rule's.

Review samples two strata of each run: the detector's anomaly items (each reviewed item is
one of ``units`` items) and blind audits of the 1 s windows called normal (one of ``units``
normal windows). In each stratum, the slips confirmed in the reviewed units stand for
``units / reviewed`` times as many, split into those the detector holds (*caught*) and
those it does not (*missed*). Recall is caught / (caught + missed), both sides scaled to
the whole run the same way and counted in slips, never items: while review is under way
the found side is as incomplete as the missed side.

The interval carries the uncertainty of every stratum. The slips of the units not yet
reviewed are unknown: per stratum and side, the rate of slips per unit has a Gamma
posterior (Poisson counts, Jeffreys' prior of a half on the side the stratum can hold,
widened by the counts' overdispersion: slips cluster), and
the recall's 95% interval is the 2.5-97.5% range of ``DRAWS`` joint draws (seeded, so the
same numbers give the same interval). A stratum reviewed in full adds no uncertainty; three
audit windows leave a wide one.
"""

from __future__ import annotations

import dataclasses

import numpy as np

DRAWS = 4000


@dataclasses.dataclass(frozen=True)
class Stratum:
    """A stratum's size: ``units`` in all, ``reviewed`` of them."""

    units: int
    reviewed: int


@dataclasses.dataclass(frozen=True)
class StratumCounts:
    """One stratum of review: ``units`` in all, ``reviewed`` of them, and the slips confirmed
    in those, ``caught`` by the detector and ``missed``. ``kind`` says which side the
    stratum's unseen units may hold: ``anomaly`` caught, ``audit`` missed, ``both``."""

    units: int
    reviewed: int
    caught: int
    missed: int
    kind: str = "both"
    per_unit: tuple[int, ...] = ()  # slips in each reviewed unit that holds any

    @property
    def weight(self) -> float:
        return self.units / self.reviewed if self.reviewed else 0.0

    @property
    def dispersion(self) -> float:
        """How much more a unit's slip count varies than a Poisson count: slips cluster (a
        patch of ice fills one item with five). ``sum y^2 / sum y`` over the reviewed units,
        which is variance over mean plus the mean: it reads the clusters off the units that
        hold slips, where the variance of a few units with mostly none reads near 0."""
        y = np.asarray(self.per_unit, float)
        return max(1.0, float((y * y).sum() / y.sum())) if y.sum() > 0 else 1.0


@dataclasses.dataclass(frozen=True)
class RecallEstimate:
    estimate: float | None
    lower: float
    upper: float
    caught: float  # slips in items, scaled to the whole runs
    missed: float  # slips outside, scaled the same way


def _draw(count: int, unseen: int, reviewed: int, prior: float, phi: float, rng) -> np.ndarray:
    """Draws of a side's total over the stratum: the confirmed count plus the unseen units'.
    Their rate per unit is drawn from its Gamma posterior, then their sum given the rate
    (a count over ``unseen`` units, overdispersed by ``phi``): together the variance of a
    sample of ``reviewed`` of ``unseen + reviewed`` units, finite population included."""
    shape = count + prior
    if unseen <= 0 or shape <= 0:
        return np.full(DRAWS, float(count))
    rate = rng.gamma(shape / phi, phi / reviewed, DRAWS)
    return count + rng.gamma(np.maximum(unseen * rate / phi, 1e-12), phi)


def stratified_recall(strata: list[StratumCounts], seed: int = 0) -> RecallEstimate:
    """Recall over ``strata`` (only those with a reviewed unit count), with its 95%
    interval; ``estimate`` None when no slip was confirmed anywhere."""
    seen = [s for s in strata if s.reviewed > 0]
    caught = sum(s.caught * s.weight for s in seen)
    missed = sum(s.missed * s.weight for s in seen)
    if not seen:
        return RecallEstimate(None, 0.0, 1.0, 0.0, 0.0)
    rng = np.random.default_rng(seed)
    c = np.zeros(DRAWS)
    m = np.zeros(DRAWS)
    for s in seen:
        unseen, phi = s.units - s.reviewed, s.dispersion
        c += _draw(s.caught, unseen, s.reviewed, 0.5 if s.kind != "audit" else 0.0, phi, rng)
        m += _draw(s.missed, unseen, s.reviewed, 0.5 if s.kind != "anomaly" else 0.0, phi, rng)
    total = c + m
    ratio = np.where(total > 0, c / np.where(total > 0, total, 1.0), 1.0)
    lo, hi = (float(v) for v in np.quantile(ratio, [0.025, 0.975]))
    estimate = caught / (caught + missed) if caught + missed > 0 else None
    if estimate is not None:  # a quantile of draws may sit a hair off a point it contains
        lo, hi = min(lo, estimate), max(hi, estimate)
    return RecallEstimate(estimate, lo, hi, caught, missed)


def effective_size(strata: list[StratumCounts]) -> float:
    """Kish's effective number of slips, ``(sum w)^2 / sum w^2`` over the confirmed slips:
    a few heavy audit slips carry less than as many slips of weight 1."""
    w = [(s.weight, s.caught + s.missed) for s in strata if s.reviewed > 0]
    total, square = sum(x * n for x, n in w), sum(x * x * n for x, n in w)
    return total * total / square if square > 0 else 0.0


def sampled_strata(
    per_item: np.ndarray, reviewed: np.ndarray, per_window: np.ndarray, audited: np.ndarray
) -> list[StratumCounts]:
    """The two strata of one run from per-unit slip counts: ``per_item`` (items,) of its
    anomaly items with ``reviewed`` the indices reviewed, ``per_window`` (windows,) of its
    normal windows with ``audited`` the indices audited (for benches and tests that know
    every unit's truth and draw the review)."""
    a, b = np.asarray(per_item)[reviewed], np.asarray(per_window)[audited]
    return [
        StratumCounts(
            len(per_item), len(a), int(a.sum()), 0, "anomaly", tuple(int(x) for x in a if x)
        ),
        StratumCounts(
            len(per_window), len(b), 0, int(b.sum()), "audit", tuple(int(x) for x in b if x)
        ),
    ]
