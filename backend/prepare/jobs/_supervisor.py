"""`prepare serve`'s worker, supervised: restarted with backoff when it dies, and said so.

A worker can die of what it runs (a poisoned file that takes all memory, a native crash):
then the jobs stay queued until something starts a worker again. The supervisor restarts
it, waiting 1 s, then twice as long after each death in a row (at most ``MAX_BACKOFF_S``;
a worker that lived ``HEALTHY_S`` starts the count again), and logs why it died. The new
worker's start-up recovers the job it was running (requeued once, failed the second time:
:func:`prepare.jobs.recover`). Its state goes to ``$PREPARE_DATA_DIR/worker.json`` for the
API and the page: ``running``, ``restarting`` (with the last exit) or ``stopped``.

It also holds the jobs to their wall-time limits (:mod:`prepare.jobs._limits`): every
``POLICE_EVERY_S`` it looks for a job of its worker past its deadline, kills that worker,
requeues the job once (fails it the second time) and starts a new worker, saying why in
``last_exit``, which ``/api/health`` shows.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import sqlite_utils

from prepare.db import connect, utcnow
from prepare.jobs._limits import expire, overdue
from prepare.settings import Settings

log = logging.getLogger("prepare.worker")
FIRST_BACKOFF_S = 1.0
MAX_BACKOFF_S = 60.0
HEALTHY_S = 300.0
POLICE_EVERY_S = 1.0


def state_path(settings: Settings) -> Path:
    return settings.data_dir / "worker.json"


def worker_state(settings: Settings) -> dict[str, Any] | None:
    """The supervised worker's state, or None when no supervisor ran (a worker apart)."""
    try:
        state = json.loads(state_path(settings).read_text())
    except (OSError, ValueError):
        return None
    if state.get("state") == "running" and not _alive(state.get("pid")):
        state = {**state, "state": "dead"}  # the supervisor itself is gone
    return state


def _alive(pid: Any) -> bool:
    try:
        os.kill(int(pid), 0)
    except (OSError, TypeError, ValueError):
        return False
    return True


def _why(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


class Supervisor:
    """Runs ``command`` (default: ``prepare worker`` watching this process) and restarts it
    until :meth:`stop`."""

    def __init__(self, settings: Settings, command: list[str] | None = None) -> None:
        self.settings = settings
        self.command = command or [
            sys.executable,
            "-m",
            "prepare",
            "worker",
            "--parent-pid",
            str(os.getpid()),
        ]
        self.restarts = 0
        self.last_exit: str | None = None  # why the worker died last
        self.proc: subprocess.Popen | None = None
        self._stop = threading.Event()
        self._db: sqlite_utils.Database | None = None  # opened in the supervisor's thread
        self._thread = threading.Thread(target=self._run, name="worker-supervisor", daemon=True)

    def start(self) -> Supervisor:
        self._thread.start()
        return self

    def stop(self, timeout: float = 10.0) -> None:
        self._stop.set()
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self._thread.join(timeout=timeout)
        self._write("stopped")

    def _run(self) -> None:
        try:
            self._supervise()
        finally:
            if self._db is not None:
                self._db.close()

    def _supervise(self) -> None:
        backoff = FIRST_BACKOFF_S
        while not self._stop.is_set():
            began = time.monotonic()
            self.proc = subprocess.Popen(self.command, env=os.environ.copy())
            self._write("running", self.proc.pid)
            code, stopped = self._wait(self.proc)
            if self._stop.is_set():
                return
            why = stopped or _why(code)
            if stopped or time.monotonic() - began >= HEALTHY_S:
                backoff = FIRST_BACKOFF_S  # a job past its limit is not the worker's fault
            self.restarts += 1
            log.error("the worker %s; restarting it in %g s", why, backoff)
            print(f"worker: {why}; restarting it in {backoff:g} s", file=sys.stderr, flush=True)
            self.last_exit = why
            self._write("restarting", retry_in_s=backoff)
            self._stop.wait(backoff)
            backoff = min(backoff * 2, MAX_BACKOFF_S)

    def _wait(self, proc: subprocess.Popen) -> tuple[int, str | None]:
        """Wait for the worker to exit, or kill it when its job runs past its limit: its
        exit code, and what was done to the job when it was killed."""
        while True:
            try:
                return proc.wait(timeout=POLICE_EVERY_S), None
            except subprocess.TimeoutExpired:
                pass
            late = [j for j in self._overdue() if j["worker_pid"] == proc.pid]
            if late:
                proc.kill()
                proc.wait()
                said = "; ".join(expire(self._connection(), job) for job in late)
                log.error("the worker was stopped: %s", said)
                return -signal.SIGKILL, f"stopped: {said}"

    def _overdue(self) -> list[dict[str, Any]]:
        try:
            return overdue(self._connection())
        except Exception:  # a locked or damaged database must not end the supervision
            log.exception("could not read the running jobs' deadlines")
            return []

    def _connection(self) -> sqlite_utils.Database:
        if self._db is None:
            self._db = connect(self.settings)
        return self._db

    def _write(self, state: str, pid: int | None = None, **extra: Any) -> None:
        body = {
            "state": state,
            "pid": pid or os.getpid(),  # the worker's while it runs, else the supervisor's
            "restarts": self.restarts,
            "last_exit": self.last_exit,
            "since": utcnow(),
            **extra,
        }
        path = state_path(self.settings)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(body))
        tmp.replace(path)
