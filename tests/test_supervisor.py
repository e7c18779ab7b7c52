"""A worker that dies comes back: `prepare serve` restarts it with backoff and says why, the
page learns it from /api/health, and a running worker recovers the jobs of dead workers."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from helpers import wait_for

from prepare.jobs import (
    OperatingPointParams,
    Supervisor,
    enqueue,
    get_job,
    run_worker,
    worker_state,
)
from prepare.jobs import _supervisor as sup


def test_a_worker_that_dies_is_restarted_with_backoff_and_its_death_said(
    settings, monkeypatch, client
):
    monkeypatch.setattr(sup, "FIRST_BACKOFF_S", 0.1)
    dying = [sys.executable, "-c", "import sys; sys.exit(3)"]
    s = Supervisor(settings, command=dying).start()
    try:
        assert wait_for(lambda: s.restarts >= 3), s.restarts  # 0.1, 0.2, 0.4 s apart
        state = worker_state(settings)
        assert state["state"] in ("restarting", "running") and state["restarts"] >= 2
        assert wait_for(lambda: client.get("/api/health").json()["worker"]["state"] == "restarting")
        shown = client.get("/api/health").json()["worker"]
        assert shown["last_exit"] == "exited with code 3" and shown["restarts"] >= 3
    finally:
        s.stop()
    assert worker_state(settings)["state"] == "stopped"


def test_a_killed_worker_is_named_by_its_signal(settings, monkeypatch):
    monkeypatch.setattr(sup, "FIRST_BACKOFF_S", 30.0)
    sleeper = [sys.executable, "-c", "import time; time.sleep(60)"]
    s = Supervisor(settings, command=sleeper).start()
    try:
        assert wait_for(lambda: s.proc is not None and s.proc.poll() is None)
        os.kill(s.proc.pid, signal.SIGKILL)  # as the kernel's OOM killer does
        assert wait_for(lambda: (worker_state(settings) or {}).get("state") == "restarting")
        assert worker_state(settings)["last_exit"] == "killed by SIGKILL"
    finally:
        s.stop()


def test_no_supervisor_no_worker_state(settings, client):
    assert worker_state(settings) is None and "worker" not in client.get("/api/health").json()


def test_a_running_worker_recovers_the_job_of_a_dead_one(settings, db):
    """Compose runs the worker apart: when another worker dies with a job, a worker that is
    already running requeues it within its recovery period, not only at its own start."""
    stop = threading.Event()
    thread = threading.Thread(
        target=run_worker, args=(settings,), kwargs={"stop": stop, "recover_every_s": 0.2}
    )
    thread.start()
    try:
        time.sleep(0.3)  # past its start-up recovery
        dead = subprocess.Popen([sys.executable, "-c", "pass"])
        dead.wait()
        job = enqueue(db, OperatingPointParams(site="nowhere"))
        db.execute(
            "UPDATE jobs SET status = 'running', worker_pid = ?, attempts = 1 WHERE id = ?",
            [dead.pid, job],
        )
        assert wait_for(lambda: get_job(db, job)["status"] not in ("running",), timeout=10)
    finally:
        stop.set()
        thread.join(timeout=10)
    # requeued, then run by the living worker (the site has no runs: done with nothing)
    assert get_job(db, job)["status"] in ("queued", "done"), get_job(db, job)


@pytest.mark.slow
def test_serve_supervises_its_worker(tmp_path):
    """The real thing: `prepare serve` with its worker; SIGKILL the worker; a new one runs."""
    import socket

    from prepare.settings import Settings

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    env = {
        **os.environ,
        "PREPARE_DATA_DIR": str(tmp_path / "data"),
        "PREPARE_DEMO": "false",
        "PREPARE_PORT": str(port),
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "prepare", "serve"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    s = Settings(data_dir=tmp_path / "data")
    try:
        assert wait_for(lambda: (worker_state(s) or {}).get("state") == "running", timeout=60)
        first = json.loads(sup.state_path(s).read_text())["pid"]
        os.kill(first, signal.SIGKILL)
        assert wait_for(
            lambda: (
                (worker_state(s) or {}).get("state") == "running"
                and worker_state(s)["pid"] != first
            ),
            timeout=30,
        )
        assert worker_state(s)["restarts"] == 1
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert b"worker: killed by SIGKILL; restarting it in 1 s" in proc.stderr.read()
