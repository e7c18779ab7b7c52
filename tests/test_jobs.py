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


def _kind(name: str) -> type[jobs.JobParams]:
    """A job kind of a test's own, with one parameter."""
    return type(name, (jobs.JobParams,), {"KIND": name, "__annotations__": {"x": int}})


def test_progress_result_and_failure_are_recorded(db, settings, handlers):
    from prepare.errors import BadSamples

    Ok, Bad, Bug = _kind("ok"), _kind("bad"), _kind("bug")

    @jobs.handler(Ok)
    def ok(ctx):
        ctx.progress(0.5, "halfway")
        return {"answer": ctx.params.x * 2}

    @jobs.handler(Bad)
    def bad(ctx):
        raise BadSamples("two few samples", samples=1)

    @jobs.handler(Bug)
    def bug(ctx):
        raise KeyError("oops")

    ids = [jobs.enqueue(db, kind(x=21)) for kind in (Ok, Bad, Bug)]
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
        jobs.enqueue(db, _kind("nope")(x=1))


def test_params_are_checked_when_queued_and_when_read_back(db, settings):
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="run_id"):
        jobs.DetectParams(run_id="one")
    with pytest.raises(ValidationError, match="extra"):
        jobs.DetectParams(run_id=1, detektor="stance")  # a typo is no silent default
    job_id = jobs.enqueue(db, jobs.DetectParams(run_id=1))
    db.execute("UPDATE jobs SET params = '{\"run\": 1}' WHERE id = ?", [job_id])
    jobs.run_one(db, settings)
    failed = jobs.get_job(db, job_id)
    assert failed["status"] == "failed" and "do not fit DetectParams" in failed["error"]["message"]


def test_every_kind_has_its_own_params_model():
    kinds = {kind: found.params for kind, found in jobs.HANDLERS.items()}
    assert set(kinds) == {
        "ingest",
        "detect",
        "demo",
        "import_labels",
        "deploy",
        "train",
        "sweep",
        "operating_point",
    }
    assert all(params.KIND == kind for kind, params in kinds.items())
    assert len(set(kinds.values())) == len(kinds)


def test_cancel_while_running(db, settings, handlers):
    Long = _kind("long")

    @jobs.handler(Long)
    def long(ctx):
        jobs.cancel(ctx.db, ctx.job["id"])  # as if a user pressed cancel meanwhile
        ctx.progress(0.1, "working")
        return {}

    job_id = jobs.enqueue(db, Long(x=0))
    jobs.run_one(db, settings)
    assert jobs.get_job(db, job_id)["status"] == "cancelled"


def test_a_dead_workers_job_is_requeued_then_failed(db, settings):
    job_id = jobs.enqueue(db, jobs.IngestParams(path="/nonexistent"))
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

    job_id = jobs.enqueue(db, jobs.IngestParams(path="/nonexistent"))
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
    job_id = jobs.enqueue(db, jobs.IngestParams(path=str(path), file_name="x.mcap"))
    script = (
        "import dataclasses, os, signal, sys\n"
        "from prepare import jobs\n"
        "from prepare.settings import Settings\n"
        "from prepare.db import connect\n"
        "def die(ctx): os.kill(os.getpid(), signal.SIGKILL)\n"
        "jobs.HANDLERS['ingest'] = dataclasses.replace(jobs.HANDLERS['ingest'], run=die)\n"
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


def test_watch_looks_until_the_job_ends_or_the_timeout(db, settings):
    import time

    job_id = jobs.enqueue(db, jobs.IngestParams(path="/nonexistent"))
    t0 = time.monotonic()
    seen = [job["status"] for job in jobs.watch(db, job_id, timeout_s=0.2)]
    assert seen[-1] == "queued" and 0.2 <= time.monotonic() - t0 < 2  # nobody ran it
    jobs.run_one(db, settings)
    assert [job["status"] for job in jobs.watch(db, job_id)] == ["failed"]  # one look
