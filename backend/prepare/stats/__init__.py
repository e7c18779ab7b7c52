"""Stats for leads: effort reduction, review progress, audited detector recall, agreement,
throughput.

Reads across the stages (runs, detections, items, labels); writes nothing.

*Effort reduction* = ticks outside anomaly items / all ticks (``frames`` in the answer).
*Detector recall* is the estimator of :func:`prepare.review.stratified_recall`, the recall
rule's too: per run, the slips confirmed in the reviewed anomaly items stand for
``items / reviewed`` as many, those confirmed in the reviewed blind audits of "normal" time
for ``normal windows / audits reviewed`` as many; recall = found / (found + missed), in
slips, with a 95% interval that carries the uncertainty of both sides. Below ``min_audits``
reviewed audit windows (``PREPARE_RECALL_MIN_AUDITS``) no figure is given, only how many
there are. The settings (``PREPARE_*``) say that floor and the default operating point.
"""

from __future__ import annotations

import datetime as _dt
import itertools
import json
import threading
from collections import defaultdict
from typing import Any, NotRequired

import numpy as np
import sqlite_utils
from typing_extensions import TypedDict

from prepare.detect import SPEED, describe_operating_point
from prepare.records import record
from prepare.review import (
    Span,
    StratumCounts,
    current_operating_point,
    item_states,
    items_left,
    run_strata,
    spans_of,
    stratified_recall,
    wilson,
)
from prepare.settings import Settings
from prepare.stats._spans import conflicts, overlap, slips_of
from prepare.stats._worklist import RunWork, worklist

__all__ = ["RunWork", "Stats", "cohen_kappa", "compute_stats", "wilson", "worklist"]


@record()
class Stats(TypedDict):
    """A lead's view (overall, per run, per site, per annotator, kappa with the span overlap
    of two slip verdicts, the conflicts of slip spans with no-slip items) or an annotator's
    own (annotator, own, items_left). Slips are counted as spans."""

    overall: NotRequired[dict[str, Any]]
    per_run: NotRequired[dict[str, dict[str, Any]]]
    per_site: NotRequired[dict[str, dict[str, Any]]]
    per_annotator: NotRequired[dict[str, dict[str, Any]]]
    kappa: NotRequired[list[dict[str, Any]]]
    conflicts: NotRequired[list[dict[str, Any]]]  # the first 100 by run and onset
    conflicts_total: NotRequired[int]
    annotator: NotRequired[str]
    own: NotRequired[dict[str, Any]]
    items_left: NotRequired[int]


def cohen_kappa(a: list[str], b: list[str]) -> float | None:
    """Cohen's kappa of two raters' labels of the same items (None when undefined)."""
    if not a:
        return None
    cats = sorted(set(a) | set(b))
    observed = sum(x == y for x, y in zip(a, b)) / len(a)
    expected = sum((a.count(c) / len(a)) * (b.count(c) / len(b)) for c in cats)
    return 1.0 if expected == 1 else (observed - expected) / (1 - expected)


def _group(
    items: list[dict], runs: dict[int, dict], strata: list[StratumCounts], min_audits: int
) -> dict[str, Any]:
    anomaly = [i for i in items if i["kind"] == "anomaly"]
    audits = [i for i in items if i["kind"] == "audit" and i["reviewed"]]
    ticks = sum(r["frames"] for r in runs.values())
    inside = sum(r["frames_in_items"] for r in runs.values())
    reviewed = [i for i in anomaly if i["reviewed"]]
    found = sum(i["verdict"] == "slip" for i in reviewed)
    audit_slips = sum(i["verdict"] == "slip" for i in audits)
    spans = sum(i["slips"] for i in (*reviewed, *audits))
    out = {
        "runs": len(runs),
        "frames": ticks,
        "frames_in_items": inside,
        "effort_reduction": 1 - inside / ticks if ticks else None,
        "items": len(anomaly),
        "items_reviewed": len(reviewed),
        "items_left": len(anomaly) - len(reviewed),
        "confirmed_slips": spans,
        "slip_items": found + audit_slips,
        "slip_share_of_anomalies": found / len(reviewed) if reviewed else None,
        "disputed": sum(i["verdict"] == "disputed" for i in items),
        "audits": {
            "drawn": sum(i["kind"] == "audit" for i in items),
            "reviewed": len(audits),
            "with_slip": audit_slips,
            "miss_rate_per_window": audit_slips / len(audits) if audits else None,
        },
    }
    out["detector_recall"] = _recall(strata, len(audits), min_audits, out["audits"]["drawn"])
    return out


def _strata(run: dict, items: list[dict]) -> list[StratumCounts]:
    """One run's two strata (:func:`prepare.review.run_strata`) with the slips (spans)
    confirmed in their reviewed units: its anomaly items, its normal windows."""
    found, audits = run_strata(run["start_ns"], run["end_ns"], items)
    out = []
    for st, kind in ((found, "anomaly"), (audits, "audit")):
        slips = [i["slips"] for i in items if i["kind"] == kind and i["reviewed"]]
        caught, missed = (sum(slips), 0) if kind == "anomaly" else (0, sum(slips))
        per_unit = tuple(n for n in slips if n)
        out.append(StratumCounts(st.units, st.reviewed, caught, missed, kind, per_unit))
    return out


def _recall(
    strata: list[StratumCounts], audited: int, min_audits: int, drawn: int
) -> dict[str, Any]:
    if audited < min_audits:
        return {
            "estimate": None,
            "ci95": None,
            "audits_reviewed": audited,
            "audits_needed": min_audits,
            # the audits that exist first ("0 of 20 reviewed" read as 20 drawn when 4 were)
            "why": f"not enough audits yet: {audited} of the {drawn} drawn reviewed; "
            f"the estimate needs {min_audits} reviewed",
        }
    est = stratified_recall(strata)
    if est.estimate is None:
        return {
            "estimate": None,
            "ci95": None,
            "audits_reviewed": audited,
            "audits_needed": min_audits,
            "why": "no slip confirmed yet, in items or in audits",
        }
    return {
        "estimate": est.estimate,
        "ci95": [est.lower, est.upper],
        "found_estimate": est.caught,
        "missed_estimate": est.missed,
        "audits_reviewed": audited,
        "audits_needed": min_audits,
    }


def _operating_point(db: sqlite_utils.Database, site: str, default: str) -> dict[str, Any]:
    """How the site's detection threshold is set: by recall (once audits allow) or by the
    detector's default (``default`` says which), and why."""
    row = current_operating_point(db, site)
    if row is None or row["threshold"] is None:
        why = row["why"] if row else "no slip confirmed in a blind audit yet"
        return {
            "rule": "default",
            "default": default,
            "why": why,
            **({"audited_slips": row["audited_slips"]} if row else {}),
        }
    r = row
    return {
        "rule": "recall",
        "threshold": r["threshold"],
        "unit": "m/s" if r["detector"] in SPEED else None,
        "target_recall": r["target_recall"],
        "recall": r["recall"],
        "recall_lower": r["recall_lower"],
        "audited_slips": r["audited_slips"],
        "slips": r["slips"],
        "effective_n": r["effective_n"],
        "runs_redetected": r["runs_redetected"],
        "why": r["why"],
        "since": r["created_at"],
    }


def _annotators(
    db: sqlite_utils.Database, items: list[dict], spans: dict[int, list[Span]]
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    today = _dt.datetime.now(_dt.UTC).date().isoformat()  # UTC, as created_at
    rows = list(
        db.query(
            "SELECT annotator, COUNT(*) n, MIN(created_at) first, MAX(created_at) "
            "last, group_concat(COALESCE(server_ms, client_ms)) times, "
            "SUM(created_at >= ?) today FROM current_labels WHERE role = "
            "'annotator' GROUP BY annotator",
            [today],
        )
    )
    for r in rows:
        times = [int(t) for t in (r["times"] or "").split(",") if t]
        busy_h = sum(times) / 3.6e6 if times else 0
        out[r["annotator"]] = {
            "labels": r["n"],
            "reviewed_today": r["today"] or 0,
            "items_per_hour": r["n"] / busy_h if busy_h > 0 else None,
            "median_decision_s": float(np.median(times)) / 1000 if times else None,
        }
    pairs: dict[tuple[str, str], tuple[list, list]] = defaultdict(lambda: ([], []))
    overlaps: dict[tuple[str, str], list[float]] = defaultdict(list)
    for item in items:
        by = {c["annotator"]: c for c in item["labels"] if c["role"] == "annotator"}
        for x, y in itertools.combinations(sorted(by), 2):
            pairs[(x, y)][0].append(by[x]["verdict"])
            pairs[(x, y)][1].append(by[y]["verdict"])
            if by[x]["verdict"] == by[y]["verdict"] == "slip":
                a, b = spans.get(by[x]["id"], []), spans.get(by[y]["id"], [])
                overlaps[(x, y)].append(overlap(a, b))
    kappa = [
        {
            "annotators": list(k),
            "items": len(a),
            "kappa": cohen_kappa(a, b),
            "both_slip": len(overlaps[k]),
            "span_overlap": float(np.mean(overlaps[k])) if overlaps[k] else None,
        }
        for k, (a, b) in sorted(pairs.items())
    ]
    return {"per_annotator": out, "kappa": kappa}


_CACHE: dict[str, tuple[tuple, str]] = {}  # per database file: (key, its full stats as JSON)
_CACHE_LOCK = threading.Lock()


def compute_stats(
    db: sqlite_utils.Database,
    *,
    annotator: str | None = None,
    settings: Settings | None = None,
) -> Stats:
    """Stats per run, per site and overall (and one annotator's own, when given); the
    audited recall is a figure from ``PREPARE_RECALL_MIN_AUDITS`` reviewed audit windows on
    (``settings``, default: the defaults).

    Kept per database until what they read changes: the ``stats_version`` counter, which
    every write to runs, detections, items, labels and operating points moves (schema
    0013), and the day (the "today" counts). Computing them reads every label."""
    settings = settings or Settings()
    default_point = describe_operating_point(settings)
    path = db.execute("PRAGMA database_list").fetchone()[2]
    version = db.execute("SELECT n FROM stats_version").fetchone()[0]
    day = _dt.datetime.now(_dt.UTC).date().isoformat()
    key = (path, version, day, settings.recall_min_audits, json.dumps(default_point, default=str))
    with _CACHE_LOCK:
        kept = _CACHE.get(path)
    if kept is None or kept[0] != key:
        kept = (key, json.dumps(_full_stats(db, settings.recall_min_audits, default_point)))
        with _CACHE_LOCK:
            _CACHE[path] = kept
    out = json.loads(kept[1])
    if annotator is None:
        return out
    return Stats(
        annotator=annotator,
        own=out["per_annotator"].get(annotator, {}),
        # what the queue will serve this annotator, audits included (not the anomaly items
        # nobody has reviewed): the count the review page shows. Leases move it: not kept
        items_left=sum(items_left(db, annotator=annotator).values()),
    )


def _conflicts(db: sqlite_utils.Database, items: list[dict]) -> dict[str, Any]:
    found = conflicts(db, items)
    return {"conflicts": found["listed"], "conflicts_total": found["total"]}


def _full_stats(db: sqlite_utils.Database, min_audits: int, default_point) -> dict[str, Any]:
    runs = {
        r["run_id"]: r
        for r in db.query(
            "SELECT d.run_id, d.frames, d.frames_in_items, r.site, r.start_ns, r.end_ns, "
            "r.file_name FROM detections d JOIN runs r ON r.id = d.run_id WHERE d.active = 1"
        )
    }
    items = item_states(db)
    slip_ids = [c["id"] for i in items for c in i["labels"] if c["verdict"] == "slip"]
    spans = spans_of(db, slip_ids)
    for item in items:
        item["slips"] = slips_of(item, spans)
    of_run = {rid: [i for i in items if i["run_id"] == rid] for rid in runs}
    strata = {rid: _strata(r, of_run[rid]) for rid, r in runs.items()}
    per_run = {
        rid: {
            "file_name": r["file_name"],
            "site": r["site"],
            **_group(of_run[rid], {rid: r}, strata[rid], min_audits),
        }
        for rid, r in runs.items()
    }
    sites = sorted({r["site"] or "" for r in runs.values()})
    per_site = {}
    for site in sites:
        ids = {rid for rid, r in runs.items() if (r["site"] or "") == site}
        per_site[site or "(none)"] = _group(
            [i for i in items if i["run_id"] in ids],
            {k: runs[k] for k in ids},
            [st for k in ids for st in strata[k]],
            min_audits,
        )
        per_site[site or "(none)"]["operating_point"] = _operating_point(db, site, default_point)
    people = _annotators(db, items, spans)
    out = {
        "overall": _group(items, runs, [st for v in strata.values() for st in v], min_audits),
        "per_run": per_run,
        "per_site": per_site,
        **people,
        **_conflicts(db, items),
    }
    return json.loads(json.dumps(out, default=float))
