"""Orchestration of the operating point chosen by recall (see :mod:`prepare.review._recall`).

After a slip is confirmed in a blind audit, an ``operating_point`` job chooses the site's
threshold from its confirmed slips. When the threshold changes, the site's runs are
detected again with it (labels, audits and their sampling share are kept; leases on
items that go are released), and new runs of the site are detected with it too.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import sqlite_utils
from typing_extensions import TypedDict

from prepare.db import transaction
from prepare.detect import detect_run
from prepare.ingest import get_run
from prepare.jobs._params import OperatingPointParams
from prepare.jobs._queue import JobContext, enqueue, handler
from prepare.jobs._triggers import maybe_retrain
from prepare.review import (
    add_audits_and_doubles,
    choose,
    current_operating_point,
    scored_slips,
    store_operating_point,
)
from prepare.settings import Settings


def site_runs(db: sqlite_utils.Database, site: str) -> list[int]:
    return [
        r["id"]
        for r in db.query("SELECT id FROM runs WHERE COALESCE(site, '') = ? ORDER BY id", [site])
    ]


def threshold_for(db: sqlite_utils.Database, settings: Settings, site: str | None) -> float | None:
    """The threshold new detections of a site use, or None (then the contamination)."""
    row = current_operating_point(db, site or "")
    if row is None or row["threshold"] is None or row["detector"] != settings.detector:
        return None
    return float(row["threshold"])


def maybe_recalibrate(
    db: sqlite_utils.Database, settings: Settings, event: Mapping[str, Any]
) -> int | None:
    """Queue an operating-point job when ``event`` confirmed a slip in an audit item and the
    site has the audited slips the rule needs; one queued job per site. Its id or None."""
    if event.get("verdict") != "slip" or event.get("item_id") is None:
        return None
    row = db.execute(
        "SELECT i.kind, COALESCE(r.site, '') FROM items i JOIN runs r ON "
        "r.id = i.run_id WHERE i.id = ?",
        [event["item_id"]],
    ).fetchone()
    if row is None or row[0] != "audit":
        return None
    return recalibrate_site(db, settings, row[1])


class AfterLabels(TypedDict, total=False):
    """The jobs a new label queued by itself, if any."""

    retrain_job: int
    operating_point_job: int


def after_labels(
    db: sqlite_utils.Database, settings: Settings, event: Mapping[str, Any]
) -> AfterLabels:
    """What a new label ``event`` calls for, queued: a retraining (when enough labels came)
    and its site's operating point (a slip confirmed in an audit). Every route that stores a
    label ends with it."""
    out = AfterLabels()
    if retrain := maybe_retrain(db, settings):
        out["retrain_job"] = retrain
    if recalibrate := maybe_recalibrate(db, settings, event):
        out["operating_point_job"] = recalibrate
    return out


def after_import(db: sqlite_utils.Database, settings: Settings) -> dict[str, Any]:
    """What imported labels call for, queued: a retraining (when enough labels came) and the
    sites' operating points (when their audits changed). The import job and ``prepare labels
    import`` both end with it: ``{"retrain_job"?, "operating_point_jobs"?}``."""
    out: dict[str, Any] = {}
    if retrain := maybe_retrain(db, settings):
        out["retrain_job"] = retrain
    if recalibrate := recalibrate_sites(db, settings):
        out["operating_point_jobs"] = recalibrate
    return out


def recalibrate_sites(db: sqlite_utils.Database, settings: Settings) -> list[int]:
    """After labels arrive in bulk (a CSV import carries no item), check every site."""
    sites = [r[0] for r in db.execute("SELECT DISTINCT COALESCE(site, '') FROM runs")]
    return [job for site in sites if (job := recalibrate_site(db, settings, site))]


def recalibrate_site(db: sqlite_utils.Database, settings: Settings, site: str) -> int | None:
    """Queue the site's operating-point job when it has the audited slips the rule needs
    and none is queued. Its id or None."""

    audited = db.execute(
        "SELECT COUNT(DISTINCT i.id) FROM items i JOIN runs r ON r.id = i.run_id JOIN "
        "current_labels c ON c.run_id = i.run_id AND c.start_ns < i.end_ns AND c.end_ns > "
        "i.start_ns WHERE i.kind = 'audit' AND i.active = 1 AND c.verdict = 'slip' AND "
        "COALESCE(r.site, '') = ?",
        [site],
    ).fetchone()[0]
    if audited < settings.min_audited_slips:
        return None
    with transaction(db):
        if db.execute(
            "SELECT 1 FROM jobs WHERE kind = 'operating_point' AND status = 'queued' "
            "AND json_extract(params, '$.site') = ?",
            [site],
        ).fetchone():
            return None
        return enqueue(db, OperatingPointParams(site=site))


def detect_and_queue(
    db: sqlite_utils.Database,
    settings: Settings,
    run_id: int,
    *,
    detector: str | None = None,
    contamination: float | None = None,
    threshold: float | None = None,
    progress=None,
) -> dict[str, Any]:
    """Detection, then the blind audits and double-labelling marks: a run ready for review."""
    if contamination is None and threshold is None and detector in (None, settings.detector):
        threshold = threshold_for(db, settings, get_run(db, run_id).site)  # chosen by recall
    det = detect_run(
        db,
        settings,
        run_id,
        detector=detector,
        contamination=contamination,
        threshold=threshold,
        progress=progress,
    )
    extra = add_audits_and_doubles(
        db, det, audit_share=settings.audit_share, double_share=settings.double_share
    )
    return {
        "run_id": run_id,
        "detection_id": det.id,
        "detector": det.detector,
        "items": len(det.items),
        "effort_reduction": det.effort_reduction,
        "held": len(det.held),  # past the review budget, waiting for a lead's release
        "cue": det.params.get("cue"),  # the vertical, reference and stance rule used
        **extra,
    }


@handler(OperatingPointParams)
def run_operating_point(ctx: JobContext[OperatingPointParams]) -> dict[str, Any]:
    """Choose the site's threshold; re-detect its runs when it changed."""
    db, settings, site = ctx.db, ctx.settings, ctx.params.site
    runs = site_runs(db, site)
    ctx.progress(0.05, f"scoring the confirmed slips of {len(runs)} runs")
    slips, strata = scored_slips(db, settings, runs)
    op = choose(
        slips,
        strata,
        target=settings.target_recall,
        min_audited=settings.min_audited_slips,
    )
    before = current_operating_point(db, site)
    changed = op.threshold is not None and (before is None or before["threshold"] != op.threshold)
    redone = []
    if changed:
        for k, run_id in enumerate(runs):
            ctx.progress(0.1 + 0.85 * k / len(runs), f"detecting run {run_id} again")
            detect_and_queue(db, settings, run_id, threshold=op.threshold)
            redone.append(run_id)
    store_operating_point(
        db,
        site,
        settings.detector,
        op,
        target_recall=settings.target_recall,
        runs_redetected=len(redone),
    )
    return {
        "site": site,
        "threshold": op.threshold,
        "recall": op.recall,
        "recall_lower": op.recall_lower,
        "why": op.why,
        "runs_redetected": redone,
    }
