"""The deployment replays kept: one row per replay of a model version over a run."""

from __future__ import annotations

import json
from typing import Any, cast

import sqlite_utils

from prepare.db import inserted_id, json_default, utcnow
from prepare.errors import NotFound
from prepare.predict._records import Deployment, DeploymentRef


def store_deployment(
    db: sqlite_utils.Database, record: dict[str, Any], *, job_id: int | None = None
) -> int:
    """Keep a replay (:func:`prepare.predict.deployment`'s record); its id."""
    cur = db.execute(
        "INSERT INTO deployments (run_id, model, job_id, result, created_at) "
        "VALUES (?, ?, ?, ?, ?)",
        [
            record["run_id"],
            record["model"],
            job_id,
            json.dumps(record, default=json_default),
            utcnow(),
        ],
    )
    return inserted_id(cur)


def latest_deployment(
    db: sqlite_utils.Database, run_id: int, model: str | None = None, *, blind: bool = False
) -> Deployment:
    """The newest replay of a run (of one model version, when given); NotFound otherwise.
    ``blind`` (an annotator's view: review is blind) leaves out the confirmed slips, their
    counts and lead times and the slips per map cell; the predictor's side stays."""
    rows = db.query(
        "SELECT result FROM deployments WHERE run_id = ? AND (? IS NULL OR model = ?) "
        "ORDER BY id DESC LIMIT 1",
        [run_id, model, model],
    )
    for r in rows:
        dep = json.loads(r["result"])
        if blind:
            dep.update(
                slips=0,
                slips_preceded_by_safe_mode=0,
                slips_in_safe_mode_by_their_end=0,
                lead_ms=[],
                slips_ns=[],
            )
            if dep["risk"] is not None:
                dep["risk"]["slips"] = [[0] * len(row) for row in dep["risk"]["slips"]]
        return cast(Deployment, dep)
    raise NotFound(
        f"run {run_id} has no deployment replay{f' with {model}' if model else ''} "
        f"yet: POST /api/runs/{run_id}/deployment",
        run_id=run_id,
    )


def list_deployments(db: sqlite_utils.Database, run_id: int) -> list[DeploymentRef]:
    """A run's replays, newest first: id, model version, job and when."""
    rows = db.query(
        "SELECT id, job_id, model, created_at AS finished_at FROM deployments "
        "WHERE run_id = ? ORDER BY id DESC",
        [run_id],
    )
    return [cast(DeploymentRef, r) for r in rows]
