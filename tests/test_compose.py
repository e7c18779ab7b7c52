"""docker-compose.yml: an api and a worker sharing one data volume, accepted by docker compose."""

import shutil
import subprocess

import pytest
import yaml

from prepare.settings import REPO_ROOT

COMPOSE = REPO_ROOT / "docker-compose.yml"


def test_api_and_worker_share_the_data_volume():
    spec = yaml.safe_load(COMPOSE.read_text())
    api, worker = spec["services"]["api"], spec["services"]["worker"]
    assert api["volumes"] == worker["volumes"] == ["prepare-data:/data"]
    assert api["environment"]["PREPARE_DATA_DIR"] == worker["environment"]["PREPARE_DATA_DIR"]
    assert worker["command"] == ["prepare", "worker"]
    assert "--no-worker" in api["command"]


def _compose() -> list[str] | None:
    if shutil.which("docker"):
        probe = subprocess.run(["docker", "compose", "version"], capture_output=True)
        if probe.returncode == 0:
            return ["docker", "compose"]
    return ["docker-compose"] if shutil.which("docker-compose") else None


@pytest.mark.skipif(_compose() is None,
                    reason="neither `docker compose` nor `docker-compose` is installed "
                           "(.ci/run installs Debian's docker-compose)")
def test_docker_compose_accepts_the_file():
    proc = subprocess.run([*_compose(), "-f", str(COMPOSE), "config", "-q"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
