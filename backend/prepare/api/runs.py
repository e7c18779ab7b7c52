"""Routes for runs: upload a log (ingested by the worker), list and read runs."""

from __future__ import annotations

import io
import json
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Query, Request, Response

from prepare import jobs
from prepare.api._upload import receive_upload
from prepare.api.deps import ANNOTATOR, DbDep, Lead, SettingsDep
from prepare.api.jobs import answer, settle
from prepare.api.schemas import Runs, Signals, Uploaded, media
from prepare.detect import write_tracks_csv
from prepare.errors import BadRequest, BadUpload
from prepare.ingest import Run, get_run, list_runs, load_arrays, sniff_format
from prepare.robot import SIGNALS, parse_joint_map
from prepare.settings import ROBOT_NAMES

router = APIRouter(prefix="/api/runs", tags=["runs"])


MAX_JOINT_MAP_CHARS = 20_000  # a dozen joints, each name well under 100 characters


def _robot(text: str | None) -> str | None:
    name = (text or "").strip()
    if name and name not in ROBOT_NAMES:
        raise BadUpload(
            f"robot: {name[:80]!r} is not a robot this tool knows; expected one of "
            f"{', '.join(ROBOT_NAMES)}"
        )
    return name or None


def _joint_map(text: str | None) -> dict[str, str] | None:
    if not text:
        return None
    if len(text) > MAX_JOINT_MAP_CHARS:
        raise BadUpload(
            f"joint_map: {len(text)} characters, over the {MAX_JOINT_MAP_CHARS} a map of "
            "joint names takes"
        )
    try:
        return parse_joint_map(json.loads(text), source="the joint_map field")
    except (ValueError, json.JSONDecodeError) as exc:
        raise BadUpload(f"joint_map: {exc}") from None
    except RecursionError:  # "[[[[..." nested past the parser's depth
        raise BadUpload("joint_map: nested too deep; expected a flat JSON object") from None


UPLOAD_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file"],
                    "properties": {
                        "file": {
                            "type": "string",
                            "format": "binary",
                            "description": "The log: MCAP, ROS 1 .bag, ROS 2 .db3 or CSV.",
                        },
                        "site": {
                            "type": "string",
                            "maxLength": 65536,
                            "description": "Where it was recorded (groups the runs of one place).",
                        },
                        "joint_map": {
                            "type": "string",
                            "maxLength": 65536,
                            "description": "JSON object: the log's joint names to the "
                            "canonical ones (fl_hx ... hr_kn).",
                        },
                        "robot": {
                            "type": "string",
                            "enum": list(ROBOT_NAMES),
                            "description": "The robot that wrote the log (default: the "
                            "site's, else the one whose naming its joint names use).",
                        },
                    },
                }
            }
        },
    }
}


@router.post(
    "",
    status_code=202,
    summary="Upload a log; the worker ingests it",
    openapi_extra=UPLOAD_BODY,
    response_model=Uploaded,
    responses={200: {"model": Uploaded}, 201: {"model": Uploaded}},
)
async def upload_run(
    request: Request,
    user: Lead,
    settings: SettingsDep,
    db: DbDep,
    wait: Annotated[
        float,
        Query(
            ge=0,
            le=600,
            description="Seconds to wait for the ingest "
            "job to finish before answering 202 with the job",
        ),
    ] = 0,
) -> Any:
    receiver = await receive_upload(
        request, settings.data_dir / "uploads", settings.max_upload_bytes
    )
    try:
        with receiver.path.open("rb") as f:
            sniff_format(f.read(4096), receiver.file_name or "upload")
        joint_map = _joint_map(receiver.fields.get("joint_map"))
        site = (receiver.fields.get("site") or "").strip() or None
        robot = _robot(receiver.fields.get("robot"))
        upload = receiver.path.with_suffix(".upload")
        receiver.path.rename(upload)
    except BaseException:  # nothing half-written: the .part goes whatever refused it
        receiver.discard()
        raise
    params = jobs.IngestParams(
        path=str(upload),
        file_name=receiver.file_name,
        site=site,
        joint_map=joint_map,
        robot=robot,
        delete_after=True,
        bytes=receiver.file_bytes,
    )
    job_id = jobs.enqueue(db, params, created_by=user["username"])
    job = await settle(settings, db, job_id, wait)
    result = job.get("result")
    if job["status"] == "done" and result:
        out = Uploaded(job=job, run=get_run(db, result["run_id"]))
        out["existing"] = result["existing"]
        return answer(Uploaded, out, 200 if result["existing"] else 201)
    return answer(Uploaded, Uploaded(job=job), 202)


@router.get("", dependencies=[ANNOTATOR], summary="List runs")
def runs(
    db: DbDep,
    limit: Annotated[int, Query(ge=1, le=5000)] = 500,
    after: Annotated[int | None, Query(description="a page's next: later runs")] = None,
) -> Runs:
    page = list_runs(db, after=after, limit=limit)
    return Runs(runs=page, next=page[-1].id if len(page) == limit else None)


@router.get("/{run_id}", dependencies=[ANNOTATOR], summary="One run")
def run(run_id: int, db: DbDep) -> Run:
    return get_run(db, run_id)


@router.get(
    "/{run_id}/signals",
    dependencies=[ANNOTATOR],
    summary="Signals of a run on the tick clock, for plots",
)
def signals(
    run_id: int,
    db: DbDep,
    settings: SettingsDep,
    start_ns: int | None = None,
    end_ns: int | None = None,
    names: Annotated[str | None, Query(description="Comma-separated signal names")] = None,
    max_points: Annotated[int, Query(ge=2, le=100_000)] = 5000,
) -> Signals:
    r = get_run(db, run_id)
    wanted = names.split(",") if names else list(r.signals_present)
    bad = [n for n in wanted if n not in SIGNALS]
    if bad:
        raise BadRequest(
            f"unknown signal {bad[0]!r}; expected names like {SIGNALS[0]}", signal=bad[0]
        )
    arrays = load_arrays(settings.data_dir, r)
    t = arrays.tick_t_ns
    lo = np.searchsorted(t, start_ns if start_ns is not None else t[0])
    hi = np.searchsorted(t, end_ns if end_ns is not None else t[-1] + 1)
    step = max(1, -(-(hi - lo) // max_points))
    sel = slice(lo, hi, step)
    # one copy out of the memory map; indexing it value by value was most of the route's time
    values = np.asarray(arrays.tick_values[sel][:, [SIGNALS.index(n) for n in wanted]], float)
    return Signals(
        run_id=run_id,
        t_ns=t[sel].tolist(),
        valid=arrays.tick_valid[sel].tolist(),
        signals={n: _json_column(values[:, k]) for k, n in enumerate(wanted)},
    )


@router.get(
    "/{run_id}/tracks.csv",
    dependencies=[ANNOTATOR],
    summary="Detection's foot tracks of a run as CSV: per tick each foot's stance and speed",
    response_class=Response,
    responses=media("text/csv"),
)
def tracks_csv(run_id: int, db: DbDep, settings: SettingsDep) -> Response:
    out = io.StringIO()
    write_tracks_csv(db, settings, run_id, out)
    name = f"run-{run_id}-tracks.csv"
    return Response(
        out.getvalue(),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )


def _json_column(x: np.ndarray) -> list[float | None]:
    """A column as JSON numbers, NaN (not logged) as null."""
    out: list[float | None] = x.tolist()
    if np.isnan(x).any():
        out = [None if v != v else v for v in out]  # NaN is the one value unequal to itself
    return out
