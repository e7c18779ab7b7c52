"""Routes for detection, the review queue, labels, adjudication, import/export and stats.

An annotator acts as themself; a lead or admin may name the annotator a request is for.
"""

from __future__ import annotations

import dataclasses
import tempfile
import uuid
from pathlib import Path
from typing import Annotated, Any, Literal

from annotated_types import Interval
from fastapi import APIRouter, Query, Request
from fastapi.responses import FileResponse
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, with_config
from starlette.background import BackgroundTask

from prepare import jobs
from prepare.api._upload import body_at_most
from prepare.api.access import acting_as
from prepare.api.deps import ANNOTATOR, LEAD, Annotator, DbDep, Lead, SettingsDep
from prepare.api.jobs import answer, settle
from prepare.api.schemas import (
    Detectors,
    Disputed,
    Imported,
    Labels,
    Next,
    Queued,
    Released,
    Submitted,
    Traces,
    Worklist,
    media,
)
from prepare.auth import audit
from prepare.db import transaction
from prepare.detect import (
    DEFAULT_DETECTOR,
    DETECTORS,
    MAX_CONTAMINATION,
    Detection,
    FootTracks,
    check_operating_point,
    foot_tracks,
    get_detection,
    release_held,
    score_trace,
)
from prepare.errors import BadRequest
from prepare.ingest import get_run
from prepare.models import p_slip_trace
from prepare.records import JsonFloat, JsonInt, json_number
from prepare.review import (
    Format,
    LabelEvent,
    LabelIn,
    Order,
    SpanLimits,
    adjudication_queue,
    current_labels,
    export,
    next_item,
    release,
    submit,
    undo,
)
from prepare.stats import Stats, compute_stats, worklist

MAX_IMPORT_BYTES = 50 * 1024 * 1024  # a label CSV

router = APIRouter(tags=["review"])
Name = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[\w.@ -]+$")]


class DetectIn(BaseModel):
    detector: Literal[tuple(sorted(DETECTORS))] | None = None  # type: ignore[valid-type]
    # JsonFloat: `false` is no share of ticks and `true` no speed (they were stored as 0 and 1)
    # the bound before the validator, or the schema shows it raw (records.JsonInt)
    contamination: (
        Annotated[float, Interval(ge=0, le=MAX_CONTAMINATION), BeforeValidator(json_number)] | None
    ) = None
    threshold: JsonFloat | None = None


class NextIn(BaseModel):
    annotator: Name | None = None
    order: Order = "score"
    run_id: JsonInt | None = None
    site: str | None = None


class Who(BaseModel):
    annotator: Name | None = None


@with_config(
    ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "verdict": "slip",
                    "item_id": 12,
                    "spans": [
                        {
                            "onset_ns": 1_700_000_041_700_000_000,
                            "offset_ns": 1_700_000_041_900_000_000,
                            "legs": ["fl"],
                        },
                        {
                            "onset_ns": 1_700_000_042_100_000_000,
                            "offset_ns": 1_700_000_042_400_000_000,
                            "legs": ["hl", "hr"],
                        },
                    ],
                    "client_ms": 5200,
                    "idempotency_key": "3f1c",
                },
                {"verdict": "no_slip", "item_id": 13},
            ]
        }
    )
)
@dataclasses.dataclass(frozen=True)
class LabelBody(LabelIn):
    """A label (:class:`prepare.review.LabelIn`), and whom it is for: a lead may label for an
    annotator; an annotator labels as themself."""

    annotator: Name | None = None


class UndoIn(BaseModel):
    annotator: Name | None = None
    idempotency_key: Annotated[str, Field(max_length=200)] | None = None


@router.get("/api/detectors", dependencies=[ANNOTATOR], summary="Detectors and the default")
def detectors() -> Detectors:
    return Detectors(detectors=sorted(DETECTORS), default=DEFAULT_DETECTOR)


@router.post("/api/runs/{run_id}/detect", status_code=202, summary="Re-run detection (a job)")
def detect(run_id: int, user: Lead, db: DbDep, body: DetectIn | None = None) -> Queued:
    get_run(db, run_id)
    body = body or DetectIn()
    check_operating_point(body.contamination, body.threshold)  # before a job is queued
    params = jobs.DetectParams(run_id=run_id, **body.model_dump(exclude_none=True))
    job_id = jobs.enqueue(db, params, created_by=user["username"])
    return Queued(job=jobs.get_job(db, job_id))


@router.get(
    "/api/runs/{run_id}/detection",
    dependencies=[ANNOTATOR],
    summary="The run's items, effort and trade-off",
)
def detection(run_id: int, db: DbDep) -> Detection:
    return get_detection(db, run_id)


@router.post(
    "/api/runs/{run_id}/release",
    summary="Release the candidates that wait past the review budget into the queue",
)
def release_waiting(run_id: int, user: Lead, db: DbDep) -> Detection:
    waiting = len(get_detection(db, run_id).held)
    det = release_held(db, run_id)
    if waiting:
        audit(db, user["username"], "released held items", f"run {run_id}", items=waiting)
    return det


MAX_TRACE_NS = 10 * 60 * 1_000_000_000


def _check_range(start_ns: int, end_ns: int) -> None:
    if not start_ns < end_ns or end_ns - start_ns > MAX_TRACE_NS:
        raise BadRequest(
            f"the range [{start_ns}, {end_ns}) must be non-empty and at most 10 minutes long",
            start_ns=start_ns,
            end_ns=end_ns,
        )


@router.get("/api/runs/{run_id}/traces", summary="Anomaly score and model p_slip over a range")
def traces(
    run_id: int, user: Annotator, db: DbDep, settings: SettingsDep, start_ns: int, end_ns: int
) -> Traces:
    run = get_run(db, run_id)
    _check_range(start_ns, end_ns)
    start_ns, end_ns = max(start_ns, run.start_ns), min(end_ns, run.end_ns)
    anomaly = score_trace(db, settings, run_id, start_ns, end_ns)
    if anomaly is not None and user["role"] == "annotator":
        anomaly = {**anomaly, "cutoff": None}  # review is blind: what was flagged stays hidden
    return Traces(
        run_id=run_id, anomaly=anomaly, p_slip=p_slip_trace(db, settings, run, start_ns, end_ns)
    )


@router.get(
    "/api/runs/{run_id}/foot-cues",
    dependencies=[ANNOTATOR],
    summary="Each stance foot's ground speed and stance over a range (the slip cue)",
)
def foot_tracks_route(
    run_id: int,
    db: DbDep,
    settings: SettingsDep,
    start_ns: int,
    end_ns: int,
    max_points: Annotated[int, Query(ge=2, le=100_000)] = 1500,
) -> FootTracks:
    _check_range(start_ns, end_ns)
    return foot_tracks(db, settings, run_id, start_ns, end_ns, max_points)


@router.post("/api/queue/next", summary="Claim the next item to review (with a lease)")
def queue_next(body: NextIn, user: Annotator, db: DbDep, settings: SettingsDep) -> Next:
    item = next_item(
        db,
        annotator=acting_as(user, body.annotator),
        order=body.order,
        run_id=body.run_id,
        site=body.site,
        lease_s=settings.lease_minutes * 60,
    )
    return Next(item=item)


@router.post("/api/items/{item_id}/release", summary="Give a claimed item back")
def release_item(item_id: int, body: Who, user: Annotator, db: DbDep) -> Released:
    return Released(released=release(db, item_id, annotator=acting_as(user, body.annotator)))


@router.post("/api/labels", status_code=201, summary="Submit a label (an append-only event)")
def post_label(body: LabelBody, user: Annotator, db: DbDep, settings: SettingsDep) -> Submitted:
    who = acting_as(user, body.annotator)
    with transaction(db):  # the label and its audit row commit together
        event = submit(
            db,
            body,
            annotator=who,
            user=user["username"],
            privileged=user["role"] != "annotator",
            limits=SpanLimits.of(settings),
        )
        audit(
            db,
            user["username"],
            "label",
            f"run {event['run_id']}",
            event_id=event["id"],
            verdict=event["verdict"],
            annotator=who,
        )
        if event.get("lease_override"):
            audit(
                db,
                user["username"],
                "lease override",
                f"item {event['item_id']}",
                event_id=event["id"],
                holder=event["lease_override"],
            )
    return Submitted(**event, **jobs.after_labels(db, settings, event))


@router.post("/api/labels/{event_id}/undo", status_code=201, summary="Undo a label event")
def undo_label(event_id: int, body: UndoIn, user: Annotator, db: DbDep) -> LabelEvent:
    who = acting_as(user, body.annotator)
    with transaction(db):  # as for labels: the event and its audit row at once
        out = undo(
            db,
            event_id,
            annotator=who,
            idempotency_key=body.idempotency_key,
            user=user["username"],
        )
        audit(db, user["username"], "undo", f"event {event_id}", annotator=who)
    return out


@router.get("/api/labels", summary="Current labels: an annotator's own; a lead's, anyone's")
def labels(
    user: Annotator,
    db: DbDep,
    run_id: int | None = None,
    annotator: str | None = None,
    limit: Annotated[int, Query(ge=1, le=5000)] = 1000,
    after: Annotated[int | None, Query(description="a page's next: later labels")] = None,
) -> Labels:
    # blind double labelling: an annotator never sees another's verdicts or comments
    if user["role"] == "annotator":
        annotator = user["username"]
    page = current_labels(db, run_id=run_id, annotator=annotator, after=after, limit=limit)
    return Labels(labels=page, next=page[-1]["id"] if len(page) == limit else None)


@router.get("/api/adjudication", dependencies=[LEAD], summary="Items whose two annotators disagree")
def adjudication(db: DbDep) -> Disputed:
    return Disputed(items=adjudication_queue(db))


@router.post("/api/adjudication/{item_id}", status_code=201, summary="A lead's final verdict")
def adjudicate(
    item_id: int, body: LabelBody, user: Lead, db: DbDep, settings: SettingsDep
) -> Submitted:
    body = dataclasses.replace(body, item_id=item_id, free_range=False)  # the path names it
    who = acting_as(user, body.annotator)
    with transaction(db):
        event = submit(
            db,
            body,
            annotator=who,
            role="lead",
            user=user["username"],
            limits=SpanLimits.of(settings),
        )
        audit(db, user["username"], "adjudication", f"item {item_id}", verdict=event["verdict"])
    return Submitted(**event, **jobs.after_labels(db, settings, event))


@router.post(
    "/api/labels/import",
    status_code=202,
    summary="Import labels from CSV (the request body); the worker writes them",
    response_model=Imported,
    responses={200: {"model": Imported}},
)
async def import_labels(
    request: Request,
    user: Lead,
    db: DbDep,
    settings: SettingsDep,
    wait: Annotated[
        float,
        Query(ge=0, le=600, description="Seconds to wait for the import job before 202"),
    ] = 30,
) -> Any:
    """A job in the worker, so that a large file (hundreds of thousands of rows) never holds
    the API: 200 with the counts when it ends within ``wait``, else 202 with the job."""
    raw = await body_at_most(request, MAX_IMPORT_BYTES, "the CSV")
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError:
        raise BadRequest("the CSV is not UTF-8 text") from None
    folder = settings.data_dir / "uploads"
    folder.mkdir(parents=True, exist_ok=True)
    part = folder / f"labels-{uuid.uuid4().hex}.csv.part"
    part.write_bytes(raw)
    path = part.rename(part.with_suffix(""))  # a whole file, or none (the sweep takes .part)
    params = jobs.ImportLabelsParams(path=str(path), bytes=len(raw))
    job_id = jobs.enqueue(db, params, created_by=user["username"])
    job = await settle(settings, db, job_id, wait)
    done = job["status"] == "done"
    return answer(
        Imported, {"job": job, **(job.get("result") or {} if done else {})}, 200 if done else 202
    )


EXPORT_MEDIA = {  # the type each format is sent as (a guess from the name knows no .mcap)
    "csv": "text/csv",
    "json": "application/json",
    "parquet": "application/vnd.apache.parquet",
    "mcap": "application/x-mcap",
}


@router.get(
    "/api/labels/export",
    dependencies=[LEAD],
    summary="Download the labels (csv, json, parquet, mcap)",
    response_class=FileResponse,
    responses=media(*EXPORT_MEDIA.values()),
)
def export_labels(db: DbDep, format: Annotated[Format, Query()] = "csv") -> FileResponse:
    folder = Path(tempfile.mkdtemp(prefix="prepare-export-"))
    path = folder / f"labels.{format}"
    export(db, format, path)

    def remove() -> None:
        path.unlink()
        folder.rmdir()

    return FileResponse(
        path, filename=path.name, media_type=EXPORT_MEDIA[format], background=BackgroundTask(remove)
    )


@router.get("/api/stats", summary="Effort reduction, progress, recall, agreement, throughput")
def stats(user: Annotator, db: DbDep, settings: SettingsDep, annotator: str | None = None) -> Stats:
    # an annotator sees their own stats only
    if user["role"] == "annotator":
        annotator = user["username"]
    return compute_stats(db, annotator=annotator, settings=settings)


@router.get(
    "/api/worklist", summary="The runs as a work list: what is left, found, detected, trained"
)
def run_worklist(user: Lead, db: DbDep, settings: SettingsDep) -> Worklist:
    found = compute_stats(db, settings=settings)
    return Worklist(runs=worklist(db, found, user=user["username"]))
