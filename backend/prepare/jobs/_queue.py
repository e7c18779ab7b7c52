"""The queue: job rows, claiming, progress, cancel, and recovery after a worker died.

A job is a row of ``jobs``; a worker claims queued rows one at a time and records progress
(0..1 and a stage name) that the UI polls. A job whose worker died is found by
:func:`recover` (its process is gone or its heartbeat is stale) and requeued, or marked
failed after :data:`MAX_ATTEMPTS`; it is never left "running". The handlers (one per job
kind) register themselves in :data:`HANDLERS` with :func:`handler`.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Iterator
from typing import Any, ClassVar, Generic, Literal, NotRequired, TypeVar, cast

import sqlite_utils
from pydantic import BaseModel, ConfigDict, ValidationError
from typing_extensions import TypedDict

from prepare.db import inserted_id, json_default, utcnow
from prepare.errors import BadRequest, NotFound, bounded
from prepare.records import Stamp, record
from prepare.settings import Settings

MAX_ATTEMPTS = 2
STALE_AFTER_S = 3600.0  # a worker alive but silent this long is taken as hung
TERMINAL = ("done", "failed", "cancelled")

Status = Literal["queued", "running", "done", "failed", "cancelled"]


@record(
    {
        "id": 7,
        "kind": "train",
        "status": "running",
        "progress": 0.4,
        "stage": "grid search, fold 2 of 5",
        "attempts": 1,
        "created_at": "2026-12-16T10:00:00Z",
        "started_at": "2026-12-16T10:00:01Z",
        "finished_at": None,
        "created_by": "lead",
        "params": {"preset": "fast", "history_ms": 3600, "lookahead_ms": 0},
        "result": None,
        "error": None,
    }
)
class Job(TypedDict):
    """A job as the API shows it. An annotator sees another's system job (the demo, an
    automatic retraining) without params, result, error and attempts."""

    id: int
    kind: str
    status: Status
    progress: float
    stage: str
    created_at: Stamp
    started_at: Stamp | None
    finished_at: Stamp | None
    created_by: str | None
    attempts: NotRequired[int]
    params: NotRequired[dict[str, Any]]
    result: NotRequired[dict[str, Any] | None]
    error: NotRequired[dict[str, Any] | None]


class Cancelled(Exception):
    """Raised inside a handler when its job was cancelled."""


class JobParams(BaseModel):
    """A job kind's parameters. Each kind declares its own subclass, with the kind's name in
    ``KIND``, and registers it with its handler (:func:`handler`); :func:`enqueue` takes one,
    stores it as the job's JSON, and the handler reads it back checked and typed."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    KIND: ClassVar[str]
    LIMIT_S: ClassVar[float] = 3600.0

    def time_limit_s(self) -> float:
        """This job's wall time, in seconds, before the supervisor stops its worker (times
        PREPARE_JOB_TIME_SCALE): the kind's ``LIMIT_S``; a kind scales it by its input."""
        return self.LIMIT_S


P = TypeVar("P", bound=JobParams)


class JobContext(Generic[P]):
    """What a handler gets: its params and a way to report progress (and notice cancel)."""

    def __init__(
        self, db: sqlite_utils.Database, settings: Settings, job: dict[str, Any], params: P
    ):
        self.db, self.settings, self.job, self.params = db, settings, job, params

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

    def set_time_limit(self, seconds: float) -> None:
        """Set this job's wall-time limit again, from its start, once its input's size is
        known (a training's rows): ``seconds`` times PREPARE_JOB_TIME_SCALE."""
        limit = seconds * self.settings.job_time_scale
        self.db.execute(
            "UPDATE jobs SET deadline_at = deadline_at - time_limit_s + ?, time_limit_s = ? "
            "WHERE id = ? AND deadline_at IS NOT NULL",
            [limit, limit, self.job["id"]],
        )


Handler = Callable[[JobContext[Any]], dict[str, Any]]


@dataclasses.dataclass(frozen=True)
class Registered:
    """A job kind's parameters model and handler."""

    params: type[JobParams]
    run: Handler

    def context(self, db: sqlite_utils.Database, settings: Settings, job: dict[str, Any]):
        """The handler's context, with the job's stored params read back and checked."""
        try:
            params = self.params.model_validate_json(job["params"])
        except ValidationError as exc:
            raise BadRequest(
                f"job {job['id']}: its params do not fit {self.params.__name__}: {exc}",
                job_id=job["id"],
            ) from None
        return JobContext(db, settings, job, params)


HANDLERS: dict[str, Registered] = {}
"""Each job kind's parameters and handler, filled by :func:`handler` as prepare.jobs is
imported."""


def handler(
    params: type[P],
) -> Callable[
    [Callable[[JobContext[P]], dict[str, Any]]], Callable[[JobContext[P]], dict[str, Any]]
]:
    """Register the decorated function as the handler of the job kind ``params`` declares
    (``params.KIND``); the function gets a ``JobContext[params]``."""

    def register(fn: Callable[[JobContext[P]], dict[str, Any]]):
        kind = params.KIND
        if kind in HANDLERS:
            raise ValueError(f"job kind {kind!r} has a handler already: {HANDLERS[kind]}")
        HANDLERS[kind] = Registered(params, fn)
        return fn

    return register


def enqueue(db: sqlite_utils.Database, params: JobParams, *, created_by: str | None = None) -> int:
    """Queue a job of the kind ``params`` declares; ``created_by`` is the user who asked
    (None: the system)."""
    kind = getattr(type(params), "KIND", None)
    found = HANDLERS.get(kind or "")
    if found is None or type(params) is not found.params:
        raise BadRequest(
            f"unknown job kind {kind!r} ({type(params).__name__}); expected one of "
            f"{sorted(HANDLERS)}",
            kind=kind,
        )
    cur = db.execute(
        "INSERT INTO jobs (kind, params, created_at, created_by) VALUES (?, ?, ?, ?)",
        [kind, params.model_dump_json(exclude_none=True), utcnow(), created_by],
    )
    return inserted_id(cur)


def get_job(db: sqlite_utils.Database, job_id: int) -> Job:
    """One job as :func:`job_to_dict` shows it; NotFound when there is none."""
    rows = list(db.query("SELECT * FROM jobs WHERE id = ?", [job_id]))
    if not rows:
        raise NotFound(f"job {job_id} does not exist", job_id=job_id)
    return job_to_dict(rows[0])


def watch(
    db: sqlite_utils.Database, job_id: int, *, timeout_s: float | None = None
) -> Iterator[Job]:
    """The one way to wait for a job: its state at each look, the last one when it has ended
    or ``timeout_s`` passed (None: no limit). The caller sleeps between looks as it can
    (``time.sleep`` in the CLI, ``await asyncio.sleep`` in a route) and shows the progress."""
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while True:
        job = get_job(db, job_id)
        yield job
        if job["status"] in TERMINAL or (deadline is not None and time.monotonic() > deadline):
            return


def list_jobs(
    db: sqlite_utils.Database,
    *,
    limit: int = 50,
    own_or_system: str | None = None,
    before: int | None = None,
) -> list[Job]:
    """Recent jobs, newest first, at most ``limit`` (1 to 500) with ids under ``before``;
    with ``own_or_system`` only that user's and the system's (created by no one)."""
    mine = "" if own_or_system is None else "AND (created_by IS NULL OR created_by = ?)"
    rows = db.query(
        f"SELECT * FROM jobs WHERE id < ? {mine} ORDER BY id DESC LIMIT ?",
        [2**63 - 1 if before is None else before]
        + ([own_or_system] if mine else [])
        + [max(1, min(limit, 500))],
    )
    return [job_to_dict(r) for r in rows]


def job_to_dict(row: dict[str, Any]) -> Job:
    """A job row as the API shows it (the upload's path left out)."""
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
    return cast(Job, out)


def cancel(db: sqlite_utils.Database, job_id: int) -> Job:
    """Cancel a job: a queued one at once, a running one at its next progress report."""
    get_job(db, job_id)
    db.execute(
        "UPDATE jobs SET status = 'cancelled', finished_at = ? WHERE id = ? AND status = 'queued'",
        [utcnow(), job_id],
    )
    db.execute("UPDATE jobs SET cancel_requested = 1 WHERE id = ? AND status = 'running'", [job_id])
    return get_job(db, job_id)


def claim_next(db: sqlite_utils.Database) -> dict[str, Any] | None:
    """Take the oldest queued job for this process (atomically); its row, or None."""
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
            finish(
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


MAX_DETAIL_CHARS = 16_000  # a stored error's detail as JSON; every jobs poll carries it


def _bounded_detail(detail: dict[str, Any]) -> dict[str, Any]:
    """The detail with each list and text bounded (a traceback keeps its last, nearest
    frames), and left out whole past ``MAX_DETAIL_CHARS``."""
    if isinstance(detail.get("traceback"), str):
        detail = {**detail, "traceback": detail["traceback"][-8000:]}
    out = bounded(detail, chars=8000)
    size = len(json.dumps(out, default=str))
    if size > MAX_DETAIL_CHARS:
        return {"left_out": f"a detail of {size} characters, over {MAX_DETAIL_CHARS}"}
    return out


def finish(
    db: sqlite_utils.Database,
    job_id: int,
    status: str,
    *,
    result: dict[str, Any] | None = None,
    error: dict[str, Any] | None = None,
) -> None:
    """Record a job's end: its status and its result or error (its message cut to
    ``prepare.errors.MAX_CHARS`` and its detail bounded: either can quote what was refused,
    and that can be huge)."""
    if error is not None:  # a handler's own error dict too, not only a PrepareError's
        error = {
            **error,
            "message": bounded(str(error.get("message", ""))),
            "detail": _bounded_detail(error.get("detail") or {}),
        }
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
