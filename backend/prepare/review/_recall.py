"""The operating point chosen by recall: which detector threshold keeps a site's slips in
the review items, estimated from the slips annotators confirmed.

Every confirmed slip gets the detector's score: the highest tick score over its span
widened by half a review window each side, since a flag that close puts the slip inside an
item: at threshold ``t`` a slip is in the review items exactly when its score is ``>= t``.
A slip found in a detector item was sampled with probability 1; one found in a blind
audit with the audit's share, so it stands for ``1 / share`` slips of normal time. The
recall at a threshold ``t`` is the weighted share of confirmed slips scoring at least
``t``; its interval is Wilson's with the effective sample size
``(sum w)^2 / sum w^2`` (Kish), since a few heavy audit slips carry less information
than as many slips of weight 1. The rule (:func:`choose`): once
``min_audited`` slips were confirmed in audits, the highest threshold whose lower
bound still reaches the target; before that, none (the default contamination applies).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import sqlite_utils

from prepare.db import utcnow
from prepare.detect import WINDOW_NS, load_scores
from prepare.review._queue import item_states
from prepare.settings import Settings


@dataclasses.dataclass(frozen=True)
class ScoredSlip:
    run_id: int
    start_ns: int
    end_ns: int
    score: float
    weight: float  # 1 / the share its item was sampled with
    audited: bool


@dataclasses.dataclass(frozen=True)
class OperatingPoint:
    threshold: float | None
    recall: float | None
    recall_lower: float | None
    slips: int
    audited_slips: int
    effective_n: float
    why: str


def wilson(successes: float, n: float, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a proportion; ``n`` may be an effective (fractional) size."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(max(p * (1 - p), 0.0) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def scored_slips(
    db: sqlite_utils.Database, settings: Settings, run_ids: list[int]
) -> list[ScoredSlip]:
    """The confirmed slips of these runs with their detector scores and weights."""
    out = []
    for run_id in run_ids:
        loaded = load_scores(db, settings, run_id)
        if loaded is None:
            continue
        _, t, score = loaded
        for item in item_states(db, run_id=run_id):
            if item["verdict"] != "slip":
                continue
            spans = [
                (c["onset_ns"], c["offset_ns"])
                for c in item["labels"]
                if c["verdict"] == "slip" and c["onset_ns"] is not None
            ]
            a = min((s for s, _ in spans), default=item["start_ns"])
            b = max((e for _, e in spans), default=item["end_ns"])
            reach = WINDOW_NS // 2
            out.append(
                ScoredSlip(
                    run_id,
                    a,
                    b,
                    _span_score(t, score, a - reach, b + reach),
                    1.0 / (item["sample_share"] or 1.0),
                    item["kind"] == "audit",
                )
            )
    return out


def _span_score(t: np.ndarray, score: np.ndarray, a: int, b: int) -> float:
    lo, hi = np.searchsorted(t, [a, b])
    if hi > lo:
        return float(np.nanmax(score[lo:hi]))
    k = int(np.clip(lo, 0, len(t) - 1))  # a span between two ticks: the nearer
    return float(score[k]) if len(t) else -math.inf


def recall_at(slips: list[ScoredSlip], threshold: float) -> tuple[float, float, float, float]:
    """Weighted recall at ``threshold``, its Wilson 95% interval and the effective size."""
    w = np.array([s.weight for s in slips])
    if w.size == 0:
        return (math.nan, 0.0, 1.0, 0.0)
    caught = np.array([s.score >= threshold for s in slips])
    n_eff = float(w.sum() ** 2 / (w**2).sum())
    recall = float(w[caught].sum() / w.sum())
    lo, hi = wilson(recall * n_eff, n_eff)
    return recall, lo, hi, n_eff


def choose(slips: list[ScoredSlip], *, target: float, min_audited: int) -> OperatingPoint:
    """The highest threshold whose recall's lower bound reaches ``target`` (or none, and why)."""
    audited = sum(s.audited for s in slips)
    n_eff = recall_at(slips, -math.inf)[3] if slips else 0.0
    if audited < min_audited:
        return OperatingPoint(
            None,
            None,
            None,
            len(slips),
            audited,
            n_eff,
            f"{audited} of the {min_audited} audited slips needed so far",
        )
    for t in sorted({s.score for s in slips}, reverse=True):
        recall, lo, _, _ = recall_at(slips, t)
        if lo >= target:
            return OperatingPoint(
                t,
                recall,
                lo,
                len(slips),
                audited,
                n_eff,
                f"the highest threshold whose 95% lower bound on recall "
                f"({lo:.3f}) reaches {target}",
            )
    best = recall_at(slips, min(s.score for s in slips))
    return OperatingPoint(
        None,
        best[0],
        best[1],
        len(slips),
        audited,
        n_eff,
        f"no threshold reaches recall {target} at 95% confidence: even "
        f"catching every confirmed slip gives a lower bound of {best[1]:.3f} "
        f"(effective sample size {n_eff:.0f}); more audits are needed",
    )


def current_operating_point(db: sqlite_utils.Database, site: str) -> dict[str, Any] | None:
    """The operating point in force for a site (the newest row of ``operating_points``), or
    None before the first."""
    rows = list(
        db.query("SELECT * FROM operating_points WHERE site = ? ORDER BY id DESC LIMIT 1", [site])
    )
    return rows[0] if rows else None


def store_operating_point(
    db: sqlite_utils.Database,
    site: str,
    detector: str,
    op: OperatingPoint,
    *,
    target_recall: float,
    runs_redetected: int,
) -> None:
    """Keep a site's new operating point; the newest one is in force."""
    db.table("operating_points").insert(
        {
            "site": site,
            "detector": detector,
            **dataclasses.asdict(op),
            "target_recall": target_recall,
            "runs_redetected": runs_redetected,
            "created_at": utcnow(),
        }
    )
