"""docker-compose.yml: an api and a worker sharing one data volume, accepted by docker compose."""

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from prepare.settings import REPO_ROOT

COMPOSE = REPO_ROOT / "docker-compose.yml"


def test_api_and_worker_share_the_data_volume():
    spec = yaml.safe_load(COMPOSE.read_text())
    api, worker = spec["services"]["api"], spec["services"]["worker"]
    assert api["restart"] == worker["restart"] == "unless-stopped"  # a dead worker comes back
    assert api["volumes"] == worker["volumes"] == ["prepare-data:/data"]
    assert api["environment"]["PREPARE_DATA_DIR"] == worker["environment"]["PREPARE_DATA_DIR"]
    assert worker["command"] == ["prepare", "worker", "--supervised"]  # stuck jobs are stopped
    assert "--no-worker" in api["command"]
    # the api binds 0.0.0.0 in its container: without the list it refuses to start
    assert "127.0.0.1:8000" in api["environment"]["PREPARE_ALLOWED_HOSTS"].split(",")


def _compose() -> list[str] | None:
    if shutil.which("docker"):
        probe = subprocess.run(["docker", "compose", "version"], capture_output=True)
        if probe.returncode == 0:
            return ["docker", "compose"]
    return ["docker-compose"] if shutil.which("docker-compose") else None


@pytest.mark.skipif(
    _compose() is None,
    reason="neither `docker compose` nor `docker-compose` is installed "
    "(.ci/run installs Debian's docker-compose)",
)
@pytest.mark.slow
def test_docker_compose_accepts_the_file():
    proc = subprocess.run(
        [*_compose(), "-f", str(COMPOSE), "config", "-q"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr


def test_the_dask_profile_gives_the_worker_a_scheduler_it_can_fall_back_from():
    spec = yaml.safe_load(COMPOSE.read_text())["services"]
    sched, dworker, worker = spec["dask-scheduler"], spec["dask-worker"], spec["worker"]
    assert sched["profiles"] == dworker["profiles"] == ["dask"]
    assert "profiles" not in worker and "profiles" not in spec["api"]
    port = sched["command"][sched["command"].index("--port") + 1]
    address = f"tcp://dask-scheduler:{port}"
    assert worker["environment"]["PREPARE_DASK_ADDRESS"] == address
    assert address in dworker["command"]
    # without the profile the name does not resolve: the worker must then train locally
    assert worker["environment"]["PREPARE_DASK_FALLBACK"] == "true"
    assert "dask" in (REPO_ROOT / "Dockerfile").read_text().split("pip install")[1]


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.mark.slow
def test_the_dask_profiles_commands_run_the_workers_training_on_the_cluster(labelled):
    """The profile's scheduler, Dask worker and job worker commands, as compose runs them
    (here as local processes, the scheduler's service name replaced by 127.0.0.1): a train
    job's fits go to the two Dask worker processes."""
    distributed = pytest.importorskip("distributed")
    import os
    import sys
    import time

    from prepare import jobs
    from prepare.jobs import train_params

    s, db = labelled
    svc = yaml.safe_load(COMPOSE.read_text())["services"]
    port = _free_port()
    here = f"tcp://127.0.0.1:{port}"

    def command(name):
        cmd = [c.replace("tcp://dask-scheduler:8786", here) for c in svc[name]["command"]]
        cmd = ["127.0.0.1" if c == "0.0.0.0" else str(port) if c == "8786" else c for c in cmd]
        return [str(Path(sys.executable).parent / cmd[0]), *cmd[1:]]

    env = {
        **os.environ,
        **svc["worker"]["environment"],
        "PREPARE_DATA_DIR": str(s.data_dir),
        "PREPARE_DASK_ADDRESS": here,
    }
    procs = [subprocess.Popen(command("dask-scheduler"), stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen(command("dask-worker"), stderr=subprocess.DEVNULL))
        with distributed.Client(here, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        job = jobs.enqueue(
            db,
            train_params(
                preset="fast",
                grid={
                    "hgb__max_iter": [40],
                    "hgb__learning_rate": [0.1],
                    "hgb__max_leaf_nodes": [15],
                },
            ),
        )
        procs.append(subprocess.Popen(command("worker"), env=env, stderr=subprocess.DEVNULL))
        deadline = time.time() + 600
        while jobs.get_job(db, job)["status"] not in jobs.TERMINAL:
            assert time.time() < deadline and procs[-1].poll() is None
            time.sleep(0.5)
        done = jobs.get_job(db, job)
        assert done["status"] == "done", done
        assert done["result"]["backend"] == f"dask: {here}, 2 workers"
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(timeout=30)
