"""Jobs: long work (ingest, detection, training, sweeps) done by a worker process.

A request only enqueues a row in ``jobs``; :func:`run_worker` claims queued rows
one at a time, runs the handler for the job's kind, and records progress
(0..1 and a stage name) that the UI polls. A job whose worker died is found by
:func:`recover` (its process is gone or its heartbeat is stale) and requeued,
or marked failed after :data:`MAX_ATTEMPTS`; it is never left "running".
"""

from __future__ import annotations

import json
import logging
import os
import signal
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import sqlite_utils

from prepare.db import connect, inserted_id, json_default, utcnow
from prepare.errors import BadRequest, NotFound, PrepareError
from prepare.settings import Settings

MAX_ATTEMPTS = 2
STALE_AFTER_S = 3600.0  # a worker alive but silent this long is taken as hung
TERMINAL = ("done", "failed", "cancelled")
MAX_TRACE_CHARS = 8000  # the end of a failed job's traceback is kept (the frames nearest the fault)

log = logging.getLogger(__name__)


class Cancelled(Exception):
    """Raised inside a handler when its job was cancelled."""


class JobContext:
    """What a handler gets: its params and a way to report progress (and notice cancel)."""

    def __init__(self, db: sqlite_utils.Database, settings: Settings, job: dict[str, Any]):
        self.db, self.settings, self.job = db, settings, job
        self.params: dict[str, Any] = json.loads(job["params"])

    def progress(self, fraction: float, stage: str) -> None:
        self.db.execute(
            "UPDATE jobs SET progress = ?, stage = ?, heartbeat_at = ? WHERE id = ?",
            [max(0.0, min(1.0, fraction)), stage, time.time(), self.job["id"]],
        )
        row = self.db.execute(
            "SELECT cancel_requested FROM jobs WHERE id = ?", [self.job["id"]]
        ).fetchone()
        if row and row[0]:
            raise Cancelled()


Handler = Callable[[JobContext], dict[str, Any]]


def _ingest(ctx: JobContext) -> dict[str, Any]:
    from prepare.ingest import ingest_file

    p = ctx.params
    upload = Path(p["path"])
    try:
        result = ingest_file(
            ctx.db,
            ctx.settings,
            upload,
            file_name=p.get("file_name"),
            site=p.get("site"),
            joint_map=p.get("joint_map"),
            progress=ctx.progress,
        )
    finally:
        if p.get("delete_after"):
            upload.unlink(missing_ok=True)
    out = {"run_id": result.run.id, "existing": result.existing}
    if not result.existing:
        out["detect_job"] = enqueue(ctx.db, "detect", {"run_id": result.run.id})
    return out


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
    from prepare.detect import detect_run
    from prepare.review import add_audits_and_doubles

    if contamination is None and threshold is None and detector in (None, settings.detector):
        from prepare._operating import threshold_for
        from prepare.ingest import get_run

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
        "items": len(det.windows),
        "effort_reduction": det.effort_reduction,
        **extra,
    }


def _detect(ctx: JobContext) -> dict[str, Any]:
    p = ctx.params
    return detect_and_queue(
        ctx.db,
        ctx.settings,
        p["run_id"],
        detector=p.get("detector"),
        contamination=p.get("contamination"),
        threshold=p.get("threshold"),
        progress=ctx.progress,
    )


def _demo(ctx: JobContext) -> dict[str, Any]:
    """Simulate the built-in demo log (once; reused when already there) and ingest it."""
    from prepare.ingest import ingest_file
    from prepare.simulate import simulate

    folder = ctx.settings.data_dir / "demo"
    p = ctx.params
    stem = f"demo_seed{p['seed']}_{p['minutes']:g}min"
    path = folder / f"{stem}.mcap"
    if not path.exists():
        simulate(
            minutes=p["minutes"],
            seed=p["seed"],
            out_dir=folder,
            stem=stem,
            progress=lambda f, s: ctx.progress(0.8 * f, f"demo: {s}"),
        )
    result = ingest_file(
        ctx.db,
        ctx.settings,
        path,
        site="demo (simulated)",
        progress=lambda f, s: ctx.progress(0.8 + 0.15 * f, f"demo: {s}"),
    )
    out = {"run_id": result.run.id, "existing": result.existing, "log": str(path)}
    if not result.existing:
        out["detection"] = detect_and_queue(
            ctx.db,
            ctx.settings,
            result.run.id,
            progress=lambda f, s: ctx.progress(0.95 + 0.05 * f, f"demo: {s}"),
        )
    return out


def _train(ctx: JobContext) -> dict[str, Any]:
    from prepare._training_jobs import run_train

    return run_train(ctx)


def _sweep(ctx: JobContext) -> dict[str, Any]:
    from prepare._training_jobs import run_sweep

    return run_sweep(ctx)


def _deploy(ctx: JobContext) -> dict[str, Any]:
    from prepare._training_jobs import run_deploy

    return run_deploy(ctx)


def _operating_point(ctx: JobContext) -> dict[str, Any]:
    from prepare._operating import run_operating_point

    return run_operating_point(ctx)


HANDLERS: dict[str, Handler] = {
    "ingest": _ingest,
    "demo": _demo,
    "detect": _detect,
    "train": _train,
    "sweep": _sweep,
    "deploy": _deploy,
    "operating_point": _operating_point,
}


DEMO_MINUTES = 3.0


def queue_demo_if_empty(db: sqlite_utils.Database) -> int | None:
    """On first start (no run, no demo job yet) queue the demo job; its id, or None."""
    if (
        db.execute("SELECT count(*) FROM runs").fetchone()[0]
        or db.execute("SELECT 1 FROM jobs WHERE kind = 'demo'").fetchone()
    ):
        return None
    return enqueue(db, "demo", {"minutes": DEMO_MINUTES, "seed": 0})


def enqueue(
    db: sqlite_utils.Database, kind: str, params: dict[str, Any], *, created_by: str | None = None
) -> int:
    """Queue a job; ``created_by`` is the user who asked (None: the system)."""
    if kind not in HANDLERS:
        raise BadRequest(
            f"unknown job kind {kind!r}; expected one of {sorted(HANDLERS)}", kind=kind
        )
    cur = db.execute(
        "INSERT INTO jobs (kind, params, created_at, created_by) VALUES (?, ?, ?, ?)",
        [kind, json.dumps(params), utcnow(), created_by],
    )
    return inserted_id(cur)


def get_job(db: sqlite_utils.Database, job_id: int) -> dict[str, Any]:
    rows = list(db.query("SELECT * FROM jobs WHERE id = ?", [job_id]))
    if not rows:
        raise NotFound(f"job {job_id} does not exist", job_id=job_id)
    return job_to_dict(rows[0])


def job_to_dict(row: dict[str, Any]) -> dict[str, Any]:
    out = {
        k: row[k]
        for k in (
            "id",
            "kind",
            "status",
            "progress",
            "stage",
            "attempts",
            "created_at",
            "started_at",
            "finished_at",
            "created_by",
        )
    }
    out["params"] = {k: v for k, v in json.loads(row["params"]).items() if k != "path"}
    out["result"] = json.loads(row["result"]) if row["result"] else None
    out["error"] = json.loads(row["error"]) if row["error"] else None
    return out


def cancel(db: sqlite_utils.Database, job_id: int) -> dict[str, Any]:
    get_job(db, job_id)
    db.execute(
        "UPDATE jobs SET status = 'cancelled', finished_at = ? WHERE id = ? AND status = 'queued'",
        [utcnow(), job_id],
    )
    db.execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ? AND status = 'running'", [job_id])
    return get_job(db, job_id)


def claim_next(db: sqlite_utils.Database) -> dict[str, Any] | None:
    row = db.execute(
        "UPDATE jobs SET status = 'running', worker_pid = ?, started_at = ?, heartbeat_at = ?, "
        "attempts = attempts + 1 WHERE id = (SELECT id FROM jobs WHERE status = 'queued' "
        "ORDER BY id LIMIT 1) AND status = 'queued' RETURNING *",
        [os.getpid(), utcnow(), time.time()],
    ).fetchone()
    if row is None:
        return None
    cols = [d[0] for d in db.conn.execute("SELECT * FROM jobs LIMIT 0").description]
    return dict(zip(cols, row))


def _alive(pid: int | None) -> bool:
    if not pid:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover(db: sqlite_utils.Database, *, stale_after_s: float = STALE_AFTER_S) -> list[int]:
    """Requeue (or fail) running jobs whose worker is gone; return their ids."""
    now = time.time()
    found = []
    for job in db.query(
        "SELECT id, worker_pid, heartbeat_at, attempts FROM jobs WHERE status = 'running'"
    ):
        # A long step (a grid search, SMOTE) may report nothing for minutes: only a gone
        # process, or one silent for an hour, loses its job.
        dead = not _alive(job["worker_pid"]) or job["worker_pid"] == os.getpid()
        if not dead and now - (job["heartbeat_at"] or 0) < stale_after_s:
            continue
        if job["attempts"] < MAX_ATTEMPTS:
            db.execute(
                "UPDATE jobs SET status = 'queued', worker_pid = NULL, stage = "
                "'requeued after its worker died', progress = 0 WHERE id = ?",
                [job["id"]],
            )
        else:
            _finish(
                db,
                job["id"],
                "failed",
                error={
                    "code": "worker_died",
                    "message": f"the worker died {job['attempts']} times while running this job",
                    "detail": {},
                },
            )
        found.append(job["id"])
    return found


def _finish(
    db: sqlite_utils.Database,
    job_id: int,
    status: str,
    *,
    result: dict[str, Any] | None = None,
    error: dict[str, Any] | None = None,
) -> None:
    db.execute(
        "UPDATE jobs SET status = ?, result = ?, error = ?, finished_at = ?, "
        "progress = CASE WHEN ? = 'done' THEN 1 ELSE progress END WHERE id = ?",
        [
            status,
            json.dumps(result, default=json_default) if result is not None else None,
            json.dumps(error) if error is not None else None,
            utcnow(),
            status,
            job_id,
        ],
    )


def run_one(db: sqlite_utils.Database, settings: Settings) -> int | None:
    """Claim and run one queued job; return its id, or None when the queue is empty."""
    job = claim_next(db)
    if job is None:
        return None
    ctx = JobContext(db, settings, job)
    try:
        result = HANDLERS[job["kind"]](ctx)
    except Cancelled:
        _finish(db, job["id"], "cancelled")
    except PrepareError as exc:
        _finish(db, job["id"], "failed", error=exc.to_dict())
    except Exception as exc:  # a bug: keep the worker alive, log it, keep the traceback
        trace = traceback.format_exc()
        log.error("job %s (%s) failed with a bug:\n%s", job["id"], job["kind"], trace)
        _finish(
            db,
            job["id"],
            "failed",
            error={
                "code": "internal_error",
                "message": f"{type(exc).__name__}: {exc}",
                "detail": {"traceback": trace[-MAX_TRACE_CHARS:]},
            },
        )
    else:
        _finish(db, job["id"], "done", result=result)
    return int(job["id"])


def run_worker(
    settings: Settings,
    *,
    stop: threading.Event | None = None,
    once: bool = False,
    parent_pid: int | None = None,
) -> None:
    """The worker loop: recover dead jobs, then run queued ones until ``stop`` is set.

    With ``parent_pid`` the worker also stops when that process is gone (it was
    started by ``prepare serve`` and must not outlive it).
    """
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    db = connect(settings, migrate=True)
    recover(db)
    while not stop.is_set():
        if parent_pid is not None and os.getppid() != parent_pid:
            break
        ran = run_one(db, settings)
        if ran is not None:
            job = get_job(db, ran)
            said = job["result"] if job["status"] == "done" else (job["error"] or {}).get("message")
            print(f"worker: job {ran} ({job['kind']}) {job['status']}: {said}", flush=True)
        if once and ran is None:
            break
        if ran is None:
            stop.wait(settings.job_poll_ms / 1000)
    db.close()
