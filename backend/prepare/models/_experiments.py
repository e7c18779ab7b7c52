"""Experiments: the stored result of a sweep (one model per history length or look-ahead)."""

from __future__ import annotations

import json
from typing import cast

import sqlite_utils

from prepare.db import inserted_id, utcnow
from prepare.errors import NotFound
from prepare.models._records import Experiment


def store_experiment(
    db: sqlite_utils.Database, *, kind: str, job_id: int, preset: str, points: list[dict]
) -> int:
    """Keep a sweep's points (x_ms and the F of each model); the experiment's id."""
    cur = db.execute(
        "INSERT INTO experiments (kind, job_id, preset, points, created_at) VALUES (?, ?, ?, ?, ?)",
        [kind, job_id, preset, json.dumps(points), utcnow()],
    )
    return inserted_id(cur)


def list_experiments(db: sqlite_utils.Database) -> list[Experiment]:
    """Every experiment, newest first, with its points."""
    rows = db.query("SELECT * FROM experiments ORDER BY id DESC")
    return [cast(Experiment, {**r, "points": json.loads(r["points"])}) for r in rows]


def get_experiment(db: sqlite_utils.Database, experiment_id: int) -> Experiment:
    """One experiment with its points; NotFound when there is none."""
    rows = list(db.query("SELECT * FROM experiments WHERE id = ?", [experiment_id]))
    if not rows:
        raise NotFound(f"experiment {experiment_id} does not exist", experiment_id=experiment_id)
    return cast(Experiment, {**rows[0], "points": json.loads(rows[0]["points"])})
