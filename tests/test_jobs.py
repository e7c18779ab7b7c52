"""The worker: progress, failure, cancel, and recovery after a worker died."""

import json
import os
import subprocess
import sys

import pytest

from prepare import jobs


@pytest.fixture
def handlers():
    """The registry itself, with the kinds a test adds taken out again afterwards."""
    saved = dict(jobs.HANDLERS)
    yield jobs.HANDLERS
    jobs.HANDLERS.clear()
    jobs.HANDLERS.update(saved)


def test_progress_result_and_failure_are_recorded(db, settings, handlers):
    from prepare.errors import BadSamples

    def ok(ctx):
        ctx.progress(0.5, "halfway")
        return {"answer": ctx.params["x"] * 2}

    def bad(ctx):
        raise BadSamples("two few samples", samples=1)

    def bug(ctx):
        raise KeyError("oops")

    handlers.update(ok=ok, bad=bad, bug=bug)
    ids = [jobs.enqueue(db, k, {"x": 21}) for k in ("ok", "bad", "bug")]
    while jobs.run_one(db, settings) is not None:
        pass
    done, failed, crashed = (jobs.get_job(db, i) for i in ids)
    assert done["status"] == "done" and done["result"] == {"answer": 42} and done["progress"] == 1
    assert failed["status"] == "failed" and failed["error"]["code"] == "bad_samples"
    assert failed["error"]["detail"] == {"samples": 1}
    assert crashed["status"] == "failed" and crashed["error"]["code"] == "internal_error"
    trace = crashed["error"]["detail"]["traceback"]  # kept with the job, the fault's frame last
    assert trace.startswith("Traceback") and "in bug" in trace and "KeyError: 'oops'" in trace


def test_unknown_kind_is_refused(db):
    with pytest.raises(ValueError, match="unknown job kind 'nope'"):
        jobs.enqueue(db, "nope", {})


def test_cancel_while_running(db, settings, handlers):
    def long(ctx):
        jobs.cancel(ctx.db, ctx.job["id"])  # as if a user pressed cancel meanwhile
        ctx.progress(0.1, "working")
        return {}

    handlers["long"] = long
    job_id = jobs.enqueue(db, "long", {})
    jobs.run_one(db, settings)
    assert jobs.get_job(db, job_id)["status"] == "cancelled"


def test_a_dead_workers_job_is_requeued_then_failed(db, settings):
    job_id = jobs.enqueue(db, "ingest", {"path": "/nonexistent"})
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()
    for attempt in range(1, jobs.MAX_ATTEMPTS + 1):
        db.execute(
            "UPDATE jobs SET status='running', worker_pid=?, attempts=? WHERE id=?",
            [int(dead), attempt, job_id],
        )
        assert jobs.recover(db) == [job_id]
    job = jobs.get_job(db, job_id)
    assert job["status"] == "failed" and job["error"]["code"] == "worker_died"
    assert jobs.recover(db) == []


@pytest.mark.parametrize("silent_s, taken", [(0, False), (600, False), (7200, True)])
def test_a_live_workers_job_is_taken_only_after_an_hour_of_silence(db, silent_s, taken):
    import time

    job_id = jobs.enqueue(db, "ingest", {})
    db.execute(
        "UPDATE jobs SET status='running', worker_pid=?, heartbeat_at=? WHERE id=?",
        [os.getppid(), time.time() - silent_s, job_id],
    )
    assert jobs.recover(db) == ([job_id] if taken else [])


def test_the_demo_is_queued_once_and_only_into_an_empty_database(db, make_mcap, settings):
    first = jobs.queue_demo_if_empty(db)
    assert first is not None and jobs.get_job(db, first)["kind"] == "demo"
    assert jobs.queue_demo_if_empty(db) is None  # already queued
    db.execute("DELETE FROM jobs")
    from prepare.ingest import ingest_file

    ingest_file(db, settings, make_mcap(20))
    assert jobs.queue_demo_if_empty(db) is None  # the user has data


def test_worker_killed_mid_ingest_leaves_the_job_requeued(settings, db, make_mcap, tmp_path):
    """A real worker process is SIGKILLed inside a job; the next worker finishes it."""
    path = make_mcap(200)
    job_id = jobs.enqueue(db, "ingest", {"path": str(path), "file_name": "x.mcap"})
    script = (
        "import os, signal, sys\n"
        "from prepare import jobs\n"
        "from prepare.settings import Settings\n"
        "from prepare.db import connect\n"
        "def die(ctx): os.kill(os.getpid(), signal.SIGKILL)\n"
        "jobs.HANDLERS['ingest'] = die\n"
        f"s = Settings(data_dir={str(settings.data_dir)!r})\n"
        "jobs.run_one(connect(s), s)\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], timeout=60)
    assert proc.returncode == -9
    assert jobs.get_job(db, job_id)["status"] == "running"
    jobs.recover(db)
    assert jobs.get_job(db, job_id)["status"] == "queued"
    jobs.run_one(db, settings)
    job = jobs.get_job(db, job_id)
    assert job["status"] == "done" and job["attempts"] == 2, json.dumps(job)
