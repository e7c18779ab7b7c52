"""The operating point chosen by recall: which detector threshold keeps a site's slips in
the review items, estimated from the slips annotators confirmed.

Every confirmed slip gets the detector's score: the highest tick score over its span
widened by half a review window each side, since a flag that close puts the slip inside an
item: at threshold ``t`` a slip is in the review items exactly when its score is ``>= t``.
Each slip belongs to a stratum of review (a run's anomaly items, or its normal windows
sampled by blind audits) and stands for ``units / reviewed`` slips of it. The recall at a
threshold ``t`` is the estimator of :mod:`prepare.review._estimate`, the dashboard's too:
the scaled slips scoring at least ``t`` over all scaled slips, with an interval that
carries every stratum's uncertainty. The rule (:func:`choose`): once ``min_audited``
slips were confirmed in audits, the highest threshold whose lower bound still reaches the
target; before that, none (the detector's default operating point applies).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Mapping
from typing import Any

import numpy as np
import sqlite_utils

from prepare.db import utcnow
from prepare.detect import WINDOW_NS, load_scores
from prepare.review._estimate import (
    Stratum,
    StratumCounts,
    effective_size,
    stratified_recall,
)
from prepare.review._records import Span
from prepare.review._sampling import normal_windows
from prepare.review._spans import spans_of
from prepare.review._states import item_states
from prepare.settings import Settings


@dataclasses.dataclass(frozen=True)
class ScoredSlip:
    run_id: int
    start_ns: int
    end_ns: int
    score: float
    weight: float  # units / reviewed of its stratum: how many slips it stands for
    audited: bool
    stratum: str = ""  # its key in the strata (run and kind)
    unit: int = -1  # the item it was confirmed in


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
) -> tuple[list[ScoredSlip], dict[str, Stratum]]:
    """The confirmed slips of these runs with their detector scores, and the strata of
    review they were drawn from (a run's anomaly items; its normal windows)."""
    out: list[ScoredSlip] = []
    strata: dict[str, Stratum] = {}
    for run_id in run_ids:
        loaded = load_scores(db, settings, run_id)
        if loaded is None:
            continue
        _, t, score = loaded
        items = item_states(db, run_id=run_id)
        run = db.execute("SELECT start_ns, end_ns FROM runs WHERE id = ?", [run_id]).fetchone()
        found, audits = run_strata(run[0], run[1], items)
        strata |= {f"{run_id}:anomaly": found, f"{run_id}:audit": audits}
        deciding = {i["id"]: deciding_label(i) for i in items if i["verdict"] == "slip"}
        spans = spans_of(db, [c["id"] for c in deciding.values() if c is not None])
        for item in items:
            if item["verdict"] != "slip":
                continue
            key = f"{run_id}:{item['kind']}"
            for a, b in _slip_spans(item, deciding[item["id"]], spans):
                reach = WINDOW_NS // 2
                out.append(
                    ScoredSlip(
                        run_id,
                        a,
                        b,
                        _span_score(t, score, a - reach, b + reach),
                        strata[key].units / max(strata[key].reviewed, 1),
                        item["kind"] == "audit",
                        key,
                        item["id"],
                    )
                )
    return out, strata


def deciding_label(item: Mapping[str, Any]) -> Mapping[str, Any] | None:
    """The label whose spans are an item's confirmed slips: the newest final one (a lead's
    or an import), else the newest slip label of an annotator (None: agreed without one)."""
    labels = [c for c in item["labels"] if c["verdict"] == "slip"]
    final = [c for c in labels if c["role"] in ("lead", "import")]
    return max(final or labels, key=lambda c: c["id"], default=None)


def _slip_spans(item, label, spans: Mapping[int, list[Span]]) -> list[tuple[int, int]]:
    """The confirmed slips of an item with a slip verdict: its deciding label's spans, else
    that label's extent, else the whole item."""
    if label is not None and spans.get(label["id"]):
        return [(x["onset_ns"], x["offset_ns"]) for x in spans[label["id"]]]
    if label is not None and label["onset_ns"] is not None:
        return [(label["onset_ns"], label["offset_ns"])]
    return [(item["start_ns"], item["end_ns"])]


def run_strata(start_ns: int, end_ns: int, items: list) -> tuple[Stratum, Stratum]:
    """A run's two strata of review, from its active items: its anomaly items, and its normal
    windows that blind audits sample (at least as many as the audits: a re-detection may
    have grown the items over some)."""
    anomaly = [i for i in items if i["kind"] == "anomaly"]
    normal = normal_windows(start_ns, end_ns, [(i["start_ns"], i["end_ns"]) for i in anomaly])
    audits = [i for i in items if i["kind"] == "audit"]
    return (
        Stratum(len(anomaly), sum(bool(i["reviewed"]) for i in anomaly)),
        Stratum(max(len(normal), len(audits)), sum(bool(i["reviewed"]) for i in audits)),
    )


def _span_score(t: np.ndarray, score: np.ndarray, a: int, b: int) -> float:
    lo, hi = np.searchsorted(t, [a, b])
    if hi > lo:
        return float(np.nanmax(score[lo:hi]))
    k = int(np.clip(lo, 0, len(t) - 1))  # a span between two ticks: the nearer
    return float(score[k]) if len(t) else -math.inf


def _counts(
    slips: list[ScoredSlip], threshold: float, strata: dict[str, Stratum]
) -> list[StratumCounts]:
    out = []
    for key, st in strata.items():
        mine = [x for x in slips if x.stratum == key]
        caught = sum(x.score >= threshold for x in mine)
        per_unit = tuple(Counter(x.unit for x in mine).values())
        out.append(
            StratumCounts(st.units, st.reviewed, caught, len(mine) - caught, "both", per_unit)
        )
    return out


def recall_at(
    slips: list[ScoredSlip], threshold: float, strata: dict[str, Stratum]
) -> tuple[float, float, float, float]:
    """Recall at ``threshold``, its 95% interval and the effective number of slips."""
    counts = _counts(slips, threshold, strata)
    est = stratified_recall(counts)
    if est.estimate is None:
        return (math.nan, 0.0, 1.0, 0.0)
    return est.estimate, est.lower, est.upper, effective_size(counts)


def choose(
    slips: list[ScoredSlip], strata: dict[str, Stratum], *, target: float, min_audited: int
) -> OperatingPoint:
    """The highest threshold whose recall's lower bound reaches ``target`` (or none, and why)."""
    audited = sum(s.audited for s in slips)
    n_eff = recall_at(slips, -math.inf, strata)[3] if slips else 0.0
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
        recall, lo, _, _ = recall_at(slips, t, strata)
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
    best = recall_at(slips, min(s.score for s in slips), strata)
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
