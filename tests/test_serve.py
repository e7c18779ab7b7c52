"""`prepare serve`: prints its URL, serves the app, and its worker does not outlive it."""

import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children(pid: int) -> list[int]:
    """The process's children, whichever of its threads started them (the worker is started
    by the supervisor's thread: /proc lists children per thread)."""
    out = []
    for path in Path(f"/proc/{pid}/task").glob("*/children"):
        try:
            out += [int(x) for x in path.read_text().split()]
        except OSError:  # a thread that ended meanwhile
            pass
    return out


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_serve_prints_the_url_and_its_worker_stops_with_it(tmp_path):
    port = _free_port()
    env = {
        **os.environ,
        "PREPARE_DATA_DIR": str(tmp_path),
        "PREPARE_PORT": str(port),
        "PREPARE_DEMO": "false",
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "prepare", "serve"], env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        lines = [proc.stdout.readline() for _ in range(4)]
        assert lines[0].startswith("Spot model: menagerie")
        # first start: an admin with a one-time password, printed once; demo log-in on loopback
        assert lines[1].startswith("first start: created user 'admin' with the one-time password ")
        assert lines[2].startswith("demo log-in is on")
        assert lines[3].startswith(f"PrePARE Annotator: http://127.0.0.1:{port}/")
        for _ in range(100):
            try:
                body = urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health").read()
                break
            except OSError:
                time.sleep(0.1)
        assert b'"ok"' in body
        for _ in range(100):  # the supervisor's thread starts the worker beside the server
            workers = _children(proc.pid)
            if workers:
                break
            time.sleep(0.1)
        assert len(workers) == 1
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    for _ in range(50):
        if not Path(f"/proc/{workers[0]}").exists():
            break
        time.sleep(0.1)
    assert not Path(f"/proc/{workers[0]}").exists(), "the worker outlived prepare serve"
    assert (tmp_path / "annotations.db").exists()
