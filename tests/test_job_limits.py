"""Wall-time limits (issue 43 item 1): a worker alive but stuck is stopped by the supervisor,
its job requeued once and then failed with the reason, and health says so."""

from __future__ import annotations

import dataclasses
import sys
import time

import pytest
from helpers import wait_for

from prepare.jobs import (
    DemoParams,
    IngestParams,
    OperatingPointParams,
    Supervisor,
    TrainParams,
    enqueue,
    get_job,
)
from prepare.jobs import _supervisor as sup
from prepare.jobs._limits import overdue, start_clock
from prepare.jobs._queue import claim_next

# The real worker loop, its operating-point handler swapped for one that hangs: alive,
# silent, never reporting progress, as the quadratic CSV header parse did.
STUCK = """
import dataclasses, sys, time
from prepare.jobs import run_worker
from prepare.jobs._queue import HANDLERS
from prepare.settings import Settings
settings = Settings(data_dir=sys.argv[1], job_time_scale=float(sys.argv[2]), backup_every_h=0,
                    job_poll_ms=20)
hang = lambda ctx: time.sleep(3600)
HANDLERS["operating_point"] = dataclasses.replace(HANDLERS["operating_point"], run=hang)
run_worker(settings)
"""


def test_a_stuck_worker_is_stopped_its_job_requeued_once_then_failed(
    settings, db, client, monkeypatch
):
    monkeypatch.setattr(sup, "FIRST_BACKOFF_S", 0.1)
    monkeypatch.setattr(sup, "POLICE_EVERY_S", 0.1)
    scale = 0.5 / OperatingPointParams.LIMIT_S  # a limit of half a second
    job = enqueue(db, OperatingPointParams(site="cave"))
    stuck = [sys.executable, "-c", STUCK, str(settings.data_dir), repr(scale)]
    s = Supervisor(settings, command=stuck).start()
    try:
        assert wait_for(lambda: get_job(db, job)["status"] == "failed"), get_job(db, job)
        failed = get_job(db, job)
        assert failed["attempts"] == 2 and failed["error"]["code"] == "timed_out"
        assert "time limit of 0.5 s on each of its 2 attempts" in failed["error"]["message"]
        worker = client.get("/api/health").json()["worker"]
        assert worker["last_exit"] == (
            f"stopped: job {job} (operating_point) ran past its time limit of 0.5 s twice: failed"
        )
        assert worker["restarts"] == 2
    finally:
        s.stop()


def test_a_job_within_its_limit_is_not_overdue(db):
    job = enqueue(db, OperatingPointParams(site="cave"))
    assert claim_next(db)["id"] == job
    start_clock(db, job, OperatingPointParams(site="cave").time_limit_s())
    assert overdue(db) == [] and [j["id"] for j in overdue(db, now=time.time() + 601)] == [job]


def test_limits_scale_with_the_input():
    small = IngestParams(path="x", bytes=1_000_000).time_limit_s()
    large = IngestParams(path="x", bytes=2 * 1024**3).time_limit_s()
    assert small == pytest.approx(902.0) and large > 5000 > small
    assert TrainParams(preset="paper").time_limit_s() >= 3600  # the paper preset's hour
    assert (
        DemoParams(minutes=30, seed=1).time_limit_s() > DemoParams(minutes=1, seed=1).time_limit_s()
    )


def test_a_training_sets_its_limit_again_from_its_rows(settings, db):
    from prepare.jobs import JobContext
    from prepare.jobs._params import train_time_limit_s

    job = enqueue(db, TrainParams(preset="fast"))
    row = claim_next(db)
    start_clock(db, job, 2.0 * TrainParams(preset="fast").time_limit_s())
    ctx = JobContext(db, dataclasses.replace(settings, job_time_scale=2.0), row, None)
    ctx.set_time_limit(train_time_limit_s("fast", 800_000))
    limit, deadline = db.execute(
        "SELECT time_limit_s, deadline_at FROM jobs WHERE id = ?", [job]
    ).fetchone()
    assert limit == 2.0 * 4 * 3600 and abs(deadline - time.time() - limit) < 5
