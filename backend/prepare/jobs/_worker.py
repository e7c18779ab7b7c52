"""The worker: claim queued jobs and run each kind's handler until told to stop."""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
import traceback

import sqlite_utils

from prepare._damage import CHECK_EVERY_S, WHAT_TO_DO, check_database
from prepare.db import connect, scheduled_backup
from prepare.errors import PrepareError
from prepare.jobs._limits import start_clock
from prepare.jobs._queue import (
    HANDLERS,
    Cancelled,
    claim_next,
    finish,
    get_job,
    recover,
)
from prepare.settings import Settings

RECOVER_EVERY_S = 30.0  # a running worker looks for jobs of dead workers this often
MAX_TRACE_CHARS = 8000  # the end of a failed job's traceback is kept (the frames nearest the fault)

log = logging.getLogger(__name__)


def run_one(db: sqlite_utils.Database, settings: Settings) -> int | None:
    """Claim and run one queued job; return its id, or None when the queue is empty."""
    job = claim_next(db)
    if job is None:
        return None
    try:
        found = HANDLERS[job["kind"]]
        ctx = found.context(db, settings, job)
        start_clock(db, job["id"], ctx.params.time_limit_s() * settings.job_time_scale)
        result = found.run(ctx)
    except Cancelled:
        finish(db, job["id"], "cancelled")
    except PrepareError as exc:
        finish(db, job["id"], "failed", error=exc.to_dict())
    except Exception as exc:  # a bug: keep the worker alive, log it, keep the traceback
        trace = traceback.format_exc()[-MAX_TRACE_CHARS:]
        log.error("job %s (%s) failed with a bug:\n%s", job["id"], job["kind"], trace)
        finish(
            db,
            job["id"],
            "failed",
            error={
                "code": "internal_error",
                "message": f"{type(exc).__name__}: {exc}",  # finish() bounds it
                "detail": {"traceback": trace},
            },
        )
    else:
        finish(db, job["id"], "done", result=result)
    return int(job["id"])


def _check_if_due(db: sqlite_utils.Database, settings: Settings, last: float) -> float:
    """The scheduled ``PRAGMA quick_check`` (every ``CHECK_EVERY_S``); when it was run."""
    if time.monotonic() - last < CHECK_EVERY_S:
        return last
    if check_database(db, settings, by="the worker's scheduled check") != "ok":
        print(f"worker: {settings.db_path} is damaged: {WHAT_TO_DO}", flush=True)
    return time.monotonic()


def _backup_if_due(settings: Settings) -> None:
    """The scheduled online backup (PREPARE_BACKUP_EVERY_H); a failure is logged, and the
    worker goes on running jobs."""
    try:
        made = scheduled_backup(settings)
    except Exception:  # a full disk must not stop the jobs; it is said loudly
        log.exception("the scheduled backup of %s failed", settings.db_path)
        return
    if made is not None:
        print(f"worker: backed up the labels to {made}", flush=True)


def run_worker(
    settings: Settings,
    *,
    stop: threading.Event | None = None,
    once: bool = False,
    parent_pid: int | None = None,
    recover_every_s: float = RECOVER_EVERY_S,
) -> None:
    """The worker loop: recover dead jobs, then run queued ones until ``stop`` is set.

    With ``parent_pid`` the worker also stops when that process is gone (it was
    started by ``prepare serve`` and must not outlive it).
    """
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    db = connect(settings, migrate=True)
    # not at start: the API's start-up has just checked (prepare serve, and compose's api)
    checked_at = time.monotonic()
    recover(db)
    _backup_if_due(settings)
    recovered_at = time.monotonic()
    while not stop.is_set():
        if time.monotonic() - recovered_at >= recover_every_s:
            # another worker (compose runs them apart) may have died with a job: not only at
            # start-up, or its job stays "running" and the queue behind it waits
            for job_id in recover(db):
                print(f"worker: recovered job {job_id} of a dead worker", flush=True)
            _backup_if_due(settings)
            checked_at = _check_if_due(db, settings, checked_at)
            recovered_at = time.monotonic()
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
