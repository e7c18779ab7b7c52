"""Routes for deployment: replay of a run through the predictor, slip-risk maps, and the live
prediction stream for a robot-side bridge."""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, WebSocket, WebSocketDisconnect
from fastapi.responses import Response
from pydantic import BaseModel

from prepare import jobs
from prepare.api.deps import ANNOTATOR, LEAD, Annotator, DbDep, Lead
from prepare.api.schemas import Deployments, Queued, media
from prepare.auth import User
from prepare.db import connect
from prepare.errors import NotFound
from prepare.ingest import get_run, list_runs
from prepare.models import deployment_svg, get_model, model_dir
from prepare.predict import (
    Deployment,
    PredictorError,
    RiskGrid,
    SlipPredictor,
    latest_deployment,
    merge_grids,
    risk_png,
    risk_svg,
)
from prepare.predict import list_deployments as kept

router = APIRouter(prefix="/api", tags=["deployment"])


class DeployIn(BaseModel):
    model: str = "active"


@router.post(
    "/runs/{run_id}/deployment",
    status_code=202,
    summary="Replay a run through the predictor (a job)",
)
def start_deployment(run_id: int, user: Lead, db: DbDep, body: DeployIn | None = None) -> Queued:
    get_run(db, run_id)
    model = get_model(db, (body or DeployIn()).model)
    job = jobs.enqueue(
        db, jobs.DeployParams(run_id=run_id, model=model["version"]), created_by=user["username"]
    )
    return Queued(job=jobs.get_job(db, job))


def _latest(db, run_id: int, model: str | None, user: User) -> Deployment:
    """A run's latest deployment; an annotator's without its labelled slips (review is blind)."""
    return latest_deployment(db, run_id, model, blind=user["role"] == "annotator")


@router.get(
    "/runs/{run_id}/deployments",
    dependencies=[ANNOTATOR],
    summary="A run's finished deployment replays",
)
def list_deployments(run_id: int, db: DbDep) -> Deployments:
    return Deployments(deployments=kept(db, run_id))


@router.get("/runs/{run_id}/deployment", summary="The latest deployment replay of a run")
def get_deployment(run_id: int, user: Annotator, db: DbDep, model: str | None = None) -> Deployment:
    return _latest(db, run_id, model, user)


@router.get(
    "/runs/{run_id}/deployment.svg",
    summary="The latest deployment replay as a plot",
    response_class=Response,
    responses=media("image/svg+xml"),
)
def deployment_plot(run_id: int, user: Annotator, db: DbDep, model: str | None = None) -> Response:
    dep = _latest(db, run_id, model, user)
    return Response(deployment_svg(dep), media_type="image/svg+xml")


def _map_response(
    grid: RiskGrid | None, fmt: str, what: str, replay: Deployment | None = None
) -> Response:
    if grid is None:
        raise NotFound(f"{what} has no slip-risk map: it needs odometry and a deployment replay")
    if fmt == "json":
        return Response(json.dumps(grid), media_type="application/json")
    if fmt == "svg":
        extra = {}
        if replay is not None:
            extra = {
                "path": replay.get("path"),
                "slips_ns": replay["slips_ns"],
                "safe": replay["safe_intervals"],
            }
        return Response(risk_svg(grid, **extra), media_type="image/svg+xml")
    return Response(risk_png(grid), media_type="image/png")


MapFormat = Literal["png", "json", "svg"]


@router.get(
    "/runs/{run_id}/risk-map",
    summary="Slip-risk map of a run (png, json, or svg with axes, colour bar, path, slips "
    "and the safe-gait spells of its latest deployment replay)",
    response_class=Response,
    responses=media("image/png", "image/svg+xml", model=RiskGrid),
)
def run_risk_map(
    run_id: int, user: Lead, db: DbDep, format: Annotated[MapFormat, Query()] = "png"
) -> Response:
    replay = _latest(db, run_id, None, user)
    return _map_response(replay["risk"], format, f"run {run_id}", replay)


@router.get(
    "/sites/{site}/risk-map",
    summary="Slip-risk map of a site's runs (png, json or svg)",
    response_class=Response,
    responses=media("image/png", "image/svg+xml", model=RiskGrid),
)
def site_risk_map(
    site: str, user: Lead, db: DbDep, format: Annotated[MapFormat, Query()] = "png"
) -> Response:
    grids = []
    for run_id in [r.id for r in list_runs(db) if r.site == site]:
        try:
            grids.append(_latest(db, run_id, None, user)["risk"])
        except NotFound:
            continue
    return _map_response(merge_grids(grids), format, f"site {site!r}")


@router.websocket("/predict/stream", dependencies=[LEAD])
async def predict_stream(websocket: WebSocket, model: str = "active") -> None:
    """Send ``{"t_ns": int, "values": [36 floats]}`` per joint sample (or a list of them);
    each answer is ``{"t_ns", "p_slip" (null: not ready), "mode", "events"}``. A first
    ``{"signals": [...]}`` message checks the stream's signal order against the model's."""
    settings = websocket.app.state.settings
    await websocket.accept()
    db = connect(settings)
    try:
        version = get_model(db, model)["version"]
    except NotFound as exc:
        await websocket.send_json({"error": exc.to_dict(), "fatal": True})
        await websocket.close(code=1008)
        return
    finally:
        db.close()
    pred = SlipPredictor.load(
        model_dir(settings, version), max_gap_ns=settings.max_gap_ms * 1_000_000
    )
    await websocket.send_json(
        {
            "model": version,
            "signals": pred.signals,
            "clock_ns": pred.spec.clock_ns,
            "history": pred.spec.history,
        }
    )
    try:
        while True:
            msg = json.loads(await websocket.receive_text())
            try:
                await websocket.send_json(_answer(pred, msg))
            except (PredictorError, KeyError, TypeError, ValueError) as exc:
                await websocket.send_json(
                    {"error": {"code": "bad_sample", "message": str(exc), "detail": {}}}
                )
    except WebSocketDisconnect:
        return


def _answer(pred, msg) -> Any:
    if isinstance(msg, list):
        return [_answer(pred, m) for m in msg]
    if "signals" in msg:
        pred.check_names(msg["signals"])
        return {"signals": "ok"}
    out = pred.push(int(msg["t_ns"]), msg["values"])
    return {
        "t_ns": out.t_ns,
        "p_slip": out.p_slip,
        "mode": out.mode,
        "events": [{"t_ns": e.t_ns, "mode": e.mode, "cause": e.cause} for e in out.events],
    }
