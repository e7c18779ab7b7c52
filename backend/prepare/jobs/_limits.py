"""Wall-time limits: each job kind's, scaled by its input, and what becomes of a job past it.

A worker can be alive and stuck (a loop that never reports, a parse that never ends): its
own recovery never runs then, and the queue behind it waits. So each running job carries a
deadline (``jobs.deadline_at``), set when it is claimed from the kind's
:meth:`~prepare.jobs.JobParams.time_limit_s` times ``PREPARE_JOB_TIME_SCALE``, and a
handler that learns its input's size on the way may set it again
(:meth:`~prepare.jobs.JobContext.set_time_limit`). The supervisor, a process apart from the
worker, kills a worker whose job is past its deadline (:func:`overdue`), then
:func:`expire` requeues the job once and fails it the second time, with the reason.
"""

from __future__ import annotations

import time
from typing import Any

import sqlite_utils

from prepare.jobs._queue import MAX_ATTEMPTS, finish


def start_clock(db: sqlite_utils.Database, job_id: int, limit_s: float) -> None:
    """Give a just-claimed job its deadline, ``limit_s`` from now (its params'
    :meth:`~prepare.jobs.JobParams.time_limit_s` times ``PREPARE_JOB_TIME_SCALE``)."""
    db.execute(
        "UPDATE jobs SET time_limit_s = ?, deadline_at = ? WHERE id = ?",
        [limit_s, time.time() + limit_s, job_id],
    )


def overdue(db: sqlite_utils.Database, *, now: float | None = None) -> list[dict[str, Any]]:
    """Running jobs past their deadline: id, kind, worker_pid, attempts and time_limit_s."""
    return list(
        db.query(
            "SELECT id, kind, worker_pid, attempts, time_limit_s FROM jobs "
            "WHERE status = 'running' AND deadline_at IS NOT NULL AND deadline_at < ?",
            [time.time() if now is None else now],
        )
    )


def expire(db: sqlite_utils.Database, job: dict[str, Any]) -> str:
    """After its worker was killed: requeue a job past its limit once, else fail it; returns
    what was done, in words."""
    limit = f"{job['time_limit_s']:.3g} s"
    if job["attempts"] < MAX_ATTEMPTS:
        db.execute(
            "UPDATE jobs SET status = 'queued', worker_pid = NULL, progress = 0, "
            "deadline_at = NULL, stage = ? WHERE id = ? AND status = 'running'",
            [f"requeued: it ran past its time limit of {limit}", job["id"]],
        )
        return f"job {job['id']} ({job['kind']}) ran past its time limit of {limit}: requeued"
    finish(
        db,
        job["id"],
        "failed",
        error={
            "code": "timed_out",
            "message": (
                f"the job ran past its time limit of {limit} on each of its {job['attempts']} "
                "attempts, and its worker was stopped each time (PREPARE_JOB_TIME_SCALE "
                "lengthens every limit)"
            ),
            "detail": {"time_limit_s": job["time_limit_s"], "attempts": job["attempts"]},
        },
    )
    return f"job {job['id']} ({job['kind']}) ran past its time limit of {limit} twice: failed"
