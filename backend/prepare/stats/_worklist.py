"""The runs page as a work list: per run, what is left to review, what was found, and where
detection and training stand."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any, Literal

import sqlite_utils
from typing_extensions import TypedDict

from prepare.records import Stamp, record
from prepare.review import items_left


@record()
class Detecting(TypedDict):
    """The run's detection: ``none`` before any, else its newest detect job's state (the
    active detection stays in force while a new one runs)."""

    state: Literal["none", "queued", "running", "done", "failed", "cancelled"]
    job_id: int | None
    detector: str | None


@record()
class Training(TypedDict):
    """The newest model version trained on this run's labels (none yet: null), and the
    label events on the run since it was trained."""

    model: str | None
    trained_at: Stamp | None
    labels_since: int


@record()
class RunWork(TypedDict):
    """One run's row of the work list: its items, reviewed, left, confirmed slips (spans),
    effort reduction, and where its detection and training stand. ``items``, ``reviewed``,
    ``team_left`` and the audits are the team's (as ``/api/stats`` counts them); ``left`` is
    what the queue will serve this user (leases and double labelling make it differ)."""

    run_id: int
    items: int
    reviewed: int
    left: int
    team_left: int
    audits: int  # drawn for the run
    audits_reviewed: int
    confirmed_slips: int
    effort_reduction: float | None
    detection: Detecting
    training: Training


def _detecting(jobs: list[dict], run_id: int, detector: str | None) -> Detecting:
    mine = [j for j in jobs if j["run_id"] == run_id]
    state: Any = mine[0]["status"] if mine else ("done" if detector else "none")
    return Detecting(state=state, job_id=mine[0]["id"] if mine else None, detector=detector)


def _training(db: sqlite_utils.Database, models: list[dict], run_id: int) -> Training:
    model = next((m for m in models if run_id in m["runs"]), None)
    since = db.execute(
        "SELECT COUNT(*) FROM label_events WHERE run_id = ? AND created_at > ?",
        [run_id, model["created_at"] if model else ""],
    ).fetchone()[0]
    return Training(
        model=model["version"] if model else None,
        trained_at=model["created_at"] if model else None,
        labels_since=since,
    )


def worklist(db: sqlite_utils.Database, stats: Mapping[str, Any], *, user: str) -> list[RunWork]:
    """Every run's row of the work list, newest first; ``stats`` is
    :func:`prepare.stats.compute_stats`' lead view (its per-run counts). ``left`` is what
    the queue will serve ``user`` from the run, audits included."""
    left = items_left(db, annotator=user)
    # the jobs, detections and models are read once, not once per run
    jobs = [
        {"id": r["id"], "status": r["status"], "run_id": json.loads(r["params"]).get("run_id")}
        for r in db.query(
            "SELECT id, status, params FROM jobs WHERE kind = 'detect' ORDER BY id DESC"
        )
    ]
    detectors = dict(
        db.execute("SELECT run_id, detector FROM detections WHERE active = 1").fetchall()
    )
    models = [
        {**m, "runs": json.loads(m["runs"])}
        for m in db.query("SELECT version, runs, created_at FROM models ORDER BY id DESC")
    ]
    out = []
    for (run_id,) in db.execute("SELECT id FROM runs ORDER BY id DESC").fetchall():
        g = stats["per_run"].get(str(run_id))  # compute_stats' keys are JSON's: strings
        out.append(
            RunWork(
                run_id=run_id,
                items=g["items"] if g else 0,
                reviewed=g["items_reviewed"] if g else 0,
                left=left.get(run_id, 0),
                team_left=g["items_left"] if g else 0,
                audits=g["audits"]["drawn"] if g else 0,
                audits_reviewed=g["audits"]["reviewed"] if g else 0,
                confirmed_slips=g["confirmed_slips"] if g else 0,
                effort_reduction=g["effort_reduction"] if g else None,
                detection=_detecting(jobs, run_id, detectors.get(run_id)),
                training=_training(db, models, run_id),
            )
        )
    return out
