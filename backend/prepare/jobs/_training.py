"""The training jobs: a model, a sweep of models; and the checked parameters of a train job."""

from __future__ import annotations

from typing import Any

import sqlite_utils

from prepare.db import transaction
from prepare.errors import BadRequest
from prepare.jobs._params import SWEEPS, SweepParams, TrainParams, train_time_limit_s
from prepare.jobs._queue import JobContext, enqueue, handler
from prepare.models import rank_items, register, store_experiment
from prepare.robot import describe
from prepare.settings import HISTORY_MS


def train_params(
    *,
    preset: str,
    history_ms: int = HISTORY_MS,
    lookahead_ms: int = 0,
    reason: str = "on demand",
    grid: dict | None = None,
    label_mark: int | None = None,
    robot: str | None = None,
) -> TrainParams:
    """Checked parameters of a train job (bad ones fail the request, not the job)."""
    # here, not at the top: keeps scikit-learn out of start-up
    from prepare.train import get_preset

    get_preset(preset)
    if robot is not None:
        describe(robot)  # a robot this tool knows, or the 4xx that lists them
    for name, v in (("history_ms", history_ms), ("lookahead_ms", lookahead_ms)):
        if not isinstance(v, int) or not 0 <= v <= 60_000:
            raise BadRequest(f"{name}={v!r} must be an integer in [0, 60000]", **{name: v})
    return TrainParams(
        preset=preset,
        history_ms=history_ms,
        lookahead_ms=lookahead_ms,
        reason=reason,
        grid=grid or None,
        label_mark=label_mark,
        robot=robot,
    )


def queue_training(
    db: sqlite_utils.Database, params: TrainParams, *, created_by: str | None = None
) -> tuple[int, str]:
    """A train job for ``params`` (from :func:`train_params`) and what became of the ask:
    while a train job with the same preset, history and look-ahead is queued or running (an
    automatic retraining after a label import, say), the ask joins it instead of training
    twice; behind a train job with other parameters it queues, and the note says so."""
    with transaction(db):
        busy = list(
            db.query(
                "SELECT id, status, params FROM jobs WHERE kind = 'train' AND status IN "
                "('queued', 'running') ORDER BY id"
            )
        )
        for row in busy:
            other = TrainParams.model_validate_json(row["params"])
            if params.grid is None and _same(other, params):
                why = "an automatic retraining" if other.reason == "labels" else "a training"
                return row["id"], (
                    f"joined job {row['id']}: {why} with the same preset, history and "
                    f"look-ahead is already {row['status']}"
                )
        job = enqueue(db, params, created_by=created_by)
    if busy:
        return job, f"queued after job {busy[-1]['id']} (a training with other parameters)"
    return job, ""


def _same(a: TrainParams, b: TrainParams) -> bool:
    return (a.preset, a.history_ms, a.lookahead_ms) == (b.preset, b.history_ms, b.lookahead_ms)


def label_mark(db: sqlite_utils.Database) -> int:
    """The newest label event's id: what a model trained now has seen."""
    return db.execute("SELECT COALESCE(MAX(id), 0) FROM label_events").fetchone()[0]


@handler(TrainParams)
def run_train(ctx: JobContext[TrainParams]) -> dict[str, Any]:
    """Train a model on the labels in force and register it (active by the activation rule)."""
    # here, not at the top: keeps scikit-learn out of start-up
    from prepare.train import train_model

    p = ctx.params
    mark = label_mark(ctx.db)
    result = train_model(
        ctx.db,
        ctx.settings,
        preset=p.preset,
        history_ms=p.history_ms,
        lookahead_ms=p.lookahead_ms,
        grid=p.grid,
        robot=p.robot,
        progress=lambda f, s: ctx.progress(0.97 * f, s),
        on_rows=lambda rows: ctx.set_time_limit(train_time_limit_s(p.preset, rows)),
    )
    ctx.progress(0.97, "writing the model files")
    model = register(
        ctx.db,
        ctx.settings,
        result,
        job_id=ctx.job["id"],
        history_ms=p.history_ms,
        lookahead_ms=p.lookahead_ms,
    )
    ranked = rank_items(ctx.db, ctx.settings, model) if model["active"] else 0
    return {
        "model_id": model["version"],
        "active": model["active"],
        "label_mark": mark,
        "items_ranked": ranked,
        "seconds": model["train_seconds"],
        "metrics": {
            s: {k: result.metrics[s][k]["mean"] for k in ("precision", "recall", "f")}
            for s in ("stratified", "grouped")
        }
        | {"events": {k: v for k, v in result.metrics["events"].items() if k != "curve"}},
        "candidate_why": model["candidate_why"],
        "backend": result.metrics["backend"],
    }


@handler(SweepParams)
def run_sweep(ctx: JobContext[SweepParams]) -> dict[str, Any]:
    """Train one model per history length or look-ahead; F of the full and ablated models."""
    # here, not at the top: keeps scikit-learn out of start-up
    from prepare.train import train_model

    p = ctx.params
    values = p.values or SWEEPS[p.kind]
    points = []
    for k, v in enumerate(values):
        history, lookahead = (v, 0) if p.kind == "history" else (HISTORY_MS, v)
        r = train_model(
            ctx.db,
            ctx.settings,
            preset=p.preset,
            grid=p.grid,
            progress=lambda f, s, k=k, v=v: ctx.progress(
                (k + f) / len(values), f"{p.kind} {v} ms: {s}"
            ),
            history_ms=history,
            lookahead_ms=lookahead,
        )
        abl = r.metrics.get("ablation", {})
        sel = r.metrics["selected_on"]
        points.append(
            {
                "x_ms": v,
                "full": _fs(r.metrics),
                "features": r.data["features"],
                "ablated": {sel: _f(abl[sel])} if sel in abl else None,
            }
        )
    found = store_experiment(
        ctx.db, kind=p.kind, job_id=ctx.job["id"], preset=p.preset, points=points
    )
    return {"experiment_id": found, "points": points}


def _f(m: dict) -> dict[str, float]:
    return {k: m[k]["mean"] for k in ("precision", "recall", "f")}


def _fs(metrics: dict) -> dict[str, dict[str, float]]:
    return {s: _f(metrics[s]) for s in ("stratified", "grouped")}
