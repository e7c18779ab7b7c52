"""Routes for training jobs, model versions and their downloads, and experiments (sweeps)."""

from __future__ import annotations

from typing import Annotated, Literal

from annotated_types import Interval
from fastapi import APIRouter
from fastapi.responses import FileResponse, Response
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

from prepare import jobs
from prepare import models as registry
from prepare.api.deps import ANNOTATOR, LEAD, DbDep, Lead, SettingsDep
from prepare.api.schemas import Experiments, Models, Queued, media
from prepare.auth import audit
from prepare.errors import NotFound
from prepare.jobs import train_params
from prepare.models import ModelVersion, sweep_svg
from prepare.records import JsonInt, json_integer
from prepare.settings import HISTORY_MS, PresetName, RobotName, SweepKind

router = APIRouter(prefix="/api", tags=["models"])


class TrainIn(BaseModel):
    # strict: JSON true is not 1 ms
    preset: PresetName = "fast"
    history_ms: JsonInt = Field(HISTORY_MS, ge=0, le=60_000)
    lookahead_ms: JsonInt = Field(0, ge=0, le=60_000)
    robot: RobotName | None = None  # None: the robot with the most labels


Millis = Annotated[int, Interval(ge=0, le=60_000), BeforeValidator(json_integer)]


class SweepIn(BaseModel):
    kind: SweepKind
    preset: PresetName = "fast"
    values: list[Millis] | None = Field(None, min_length=1, max_length=20)


@router.post("/train", status_code=202, summary="Start a training job")
def start_training(body: TrainIn, user: Lead, db: DbDep) -> Queued:
    params = train_params(
        preset=body.preset,
        history_ms=body.history_ms,
        lookahead_ms=body.lookahead_ms,
        robot=body.robot,
    )
    job, note = jobs.queue_training(db, params, created_by=user["username"])
    audit(db, user["username"], "training", f"job {job}", **params.model_dump(exclude_none=True))
    out = Queued(job=jobs.get_job(db, job))
    if note:
        out["note"] = note
    return out


@router.post("/experiments", status_code=202, summary="Start a history or look-ahead sweep")
def start_sweep(body: SweepIn, user: Lead, db: DbDep) -> Queued:
    job = jobs.enqueue(db, jobs.SweepParams(**body.model_dump()), created_by=user["username"])
    return Queued(job=jobs.get_job(db, job))


@router.get("/experiments", dependencies=[LEAD], summary="Sweeps, newest first")
def list_experiments(db: DbDep) -> Experiments:
    return Experiments(experiments=registry.list_experiments(db))


@router.get(
    "/experiments/{experiment_id}/plot.svg",
    dependencies=[LEAD],
    summary="F against the swept value",
    response_class=Response,
    responses=media("image/svg+xml"),
)
def experiment_plot(experiment_id: int, db: DbDep) -> Response:
    found = registry.get_experiment(db, experiment_id)
    return Response(sweep_svg(found["kind"], found["points"]), media_type="image/svg+xml")


@router.get("/models", dependencies=[ANNOTATOR], summary="Model versions, newest first")
def list_models(db: DbDep) -> Models:
    return Models(models=registry.list_models(db))


@router.get(
    "/models/{version}",
    dependencies=[LEAD],
    summary="One version with its full record (or 'active')",
)
def get_model(version: str, db: DbDep) -> ModelVersion:
    return registry.get_model(db, version)


class ActivateIn(BaseModel):
    """Why a version that is not usable should drive the robots anyway (needed then)."""

    model_config = ConfigDict(extra="forbid")
    reason: Annotated[str, Field(max_length=500)] = ""


@router.post("/models/{version}/promote", summary="Make a version the active one")
def promote(version: str, user: Lead, db: DbDep, body: ActivateIn | None = None) -> ModelVersion:
    reason = (body or ActivateIn()).reason
    model = registry.promote(db, version, reason=reason)
    audit(db, user["username"], "promotion", model["version"], reason=reason or None)
    return model


@router.post("/models/rollback", summary="Re-activate the previously active version")
def rollback(user: Lead, db: DbDep, body: ActivateIn | None = None) -> ModelVersion:
    reason = (body or ActivateIn()).reason
    model = registry.rollback(db, reason=reason)
    audit(db, user["username"], "rollback", model["version"], reason=reason or None)
    return model


@router.get(
    "/models/{version}/download/{fmt}",
    summary="Download onnx, skops or the card",
    response_class=FileResponse,
    responses=media("application/octet-stream", "application/json"),
)
def download(
    version: str,
    fmt: Literal["onnx", "skops", "card"],
    user: Lead,
    db: DbDep,
    settings: SettingsDep,
) -> FileResponse:
    model = registry.get_model(db, version)
    audit(db, user["username"], "download", model["version"], format=fmt)
    name = registry.FILES[fmt]
    path = registry.model_dir(settings, model["version"]) / name
    if not path.is_file():
        raise NotFound(f"{name} of {model['version']} is missing on the server")
    return FileResponse(
        path,
        filename=f"{model['version']}-{name}",
        headers={"X-Checksum-SHA256": model["files"][fmt]["sha256"]},
    )
