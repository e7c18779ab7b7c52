"""Training and sweep jobs, and the trigger that retrains when enough labels arrive."""

from __future__ import annotations

import json
from typing import Any

import sqlite_utils

from prepare.db import inserted_id, transaction, utcnow
from prepare.settings import Settings

SWEEPS = {
    "history": [0, 600, 1200, 2400, 3600, 4800, 6000],
    "lookahead": [0, 120, 240, 480, 720, 960],
}


def train_params(
    *,
    preset: str,
    history_ms: int = 3600,
    lookahead_ms: int = 0,
    reason: str = "on demand",
    grid: dict | None = None,
) -> dict[str, Any]:
    """Checked parameters of a train job (bad ones fail the request, not the job)."""
    from prepare.errors import BadRequest
    from prepare.train import get_preset

    get_preset(preset)
    for name, v in (("history_ms", history_ms), ("lookahead_ms", lookahead_ms)):
        if not isinstance(v, int) or not 0 <= v <= 60_000:
            raise BadRequest(f"{name}={v!r} must be an integer in [0, 60000]", **{name: v})
    out = {
        "preset": preset,
        "history_ms": history_ms,
        "lookahead_ms": lookahead_ms,
        "reason": reason,
    }
    return out | ({"grid": grid} if grid else {})


def _label_mark(db: sqlite_utils.Database) -> int:
    return db.execute("SELECT COALESCE(MAX(id), 0) FROM label_events").fetchone()[0]


def run_train(ctx) -> dict[str, Any]:
    from prepare.models import rank_items, register
    from prepare.train import train_model

    p = ctx.params
    mark = _label_mark(ctx.db)
    result = train_model(
        ctx.db,
        ctx.settings,
        preset=p["preset"],
        history_ms=p["history_ms"],
        lookahead_ms=p["lookahead_ms"],
        grid=p.get("grid"),
        progress=lambda f, s: ctx.progress(0.97 * f, s),
    )
    ctx.progress(0.97, "writing the model files")
    model = register(
        ctx.db,
        ctx.settings,
        result,
        job_id=ctx.job["id"],
        history_ms=p["history_ms"],
        lookahead_ms=p["lookahead_ms"],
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


def run_sweep(ctx) -> dict[str, Any]:
    """Train one model per history length or look-ahead; F of the full and ablated models."""
    from prepare.train import train_model

    p = ctx.params
    values = p.get("values") or SWEEPS[p["kind"]]
    points = []
    for k, v in enumerate(values):
        args = {"history_ms": v} if p["kind"] == "history" else {"lookahead_ms": v}
        r = train_model(
            ctx.db,
            ctx.settings,
            preset=p["preset"],
            grid=p.get("grid"),
            progress=lambda f, s, k=k, v=v: ctx.progress(
                (k + f) / len(values), f"{p['kind']} {v} ms: {s}"
            ),
            **args,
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
    cur = ctx.db.execute(
        "INSERT INTO experiments (kind, job_id, preset, points, created_at) VALUES (?, ?, ?, ?, ?)",
        [p["kind"], ctx.job["id"], p["preset"], json.dumps(points), utcnow()],
    )
    return {"experiment_id": inserted_id(cur), "points": points}


def _f(m: dict) -> dict[str, float]:
    return {k: m[k]["mean"] for k in ("precision", "recall", "f")}


def _fs(metrics: dict) -> dict[str, dict[str, float]]:
    return {s: _f(metrics[s]) for s in ("stratified", "grouped")}


def maybe_retrain(db: sqlite_utils.Database, settings: Settings) -> int | None:
    """Queue a retraining job when ``retrain_after_labels`` labels arrived since the last
    one; while one is queued, more labels join it (a burst makes one job). Its id or None."""
    from prepare.jobs import enqueue

    if settings.retrain_after_labels <= 0:
        return None
    with transaction(db):
        if db.execute("SELECT 1 FROM jobs WHERE kind = 'train' AND status = 'queued'").fetchone():
            return None
        last = db.execute(
            "SELECT params FROM jobs WHERE kind = 'train' AND "
            "json_extract(params, '$.reason') = 'labels' ORDER BY id DESC "
            "LIMIT 1"
        ).fetchone()
        since = json.loads(last[0]).get("label_mark", 0) if last else 0
        mark = _label_mark(db)
        if (
            db.execute("SELECT COUNT(*) FROM label_events WHERE id > ?", [since]).fetchone()[0]
            < settings.retrain_after_labels
        ):
            return None
        params = train_params(preset=settings.train_preset, reason="labels") | {"label_mark": mark}
        return enqueue(db, "train", params)


def run_deploy(ctx) -> dict[str, Any]:
    """Deployment replay of a run through the predictor with a registered model."""
    from prepare.models import get_model
    from prepare.predict._deploy import deployment

    p = ctx.params
    model = get_model(ctx.db, p.get("model") or "active")
    ctx.progress(0.05, f"replaying run {p['run_id']} through {model['version']}")
    return deployment(ctx.db, ctx.settings, p["run_id"], model, progress=ctx.progress)
