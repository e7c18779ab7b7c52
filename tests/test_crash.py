"""No acknowledged label is lost: 10 clients submit 1,000 labels while the server is killed
with SIGKILL and restarted; every 2xx label is stored once and the database is intact."""

import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time

import httpx
import pytest
from helpers import token

from prepare.db import connect, integrity, utcnow
from prepare.settings import Settings

CLIENTS, PER_CLIENT, KILLS = 10, 100, 3


def _start(env):
    return subprocess.Popen(
        [sys.executable, "-m", "prepare", "serve", "--no-worker"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _up(url, proc, timeout=60):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            httpx.get(url + "/api/health", timeout=1)
            return
        except httpx.HTTPError:
            assert proc.poll() is None, "the server died on start"
            time.sleep(0.05)
    raise AssertionError("the server did not come up")


@pytest.mark.slow
def test_acknowledged_labels_survive_sigkill(tmp_path):
    s = Settings(data_dir=tmp_path / "data")
    db = connect(s, migrate=True)
    db.execute(
        "INSERT INTO runs (sha256, file_name, format, samples, start_ns, end_ns, "
        "duration_ns, model_clock_ns, model_samples, signals_present, signals_derived, "
        "created_at) VALUES ('x', 'a.mcap', 'mcap', 2, 0, 10000000000000, 10000000000000,"
        " 60000000, 2, '[]', '[]', ?)",
        [utcnow()],
    )
    bearer = {"Authorization": f"Bearer {token(s)}"}
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    url = f"http://127.0.0.1:{port}"
    env = {
        **os.environ,
        "PREPARE_DATA_DIR": str(s.data_dir),
        "PREPARE_PORT": str(port),
        "PREPARE_DEMO": "false",
        "PREPARE_RETRAIN_AFTER_LABELS": "0",
    }
    server = {"proc": _start(env)}
    _up(url, server["proc"])
    acked: dict[str, int] = {}
    lock = threading.Lock()
    done = threading.Event()

    def client(c: int) -> None:
        with httpx.Client(base_url=url, headers=bearer, timeout=5) as h:
            for k in range(PER_CLIENT):
                key = f"c{c}-{k}"
                body = {
                    "free_range": True,
                    "run_id": 1,
                    "start_ns": (c * PER_CLIENT + k) * 10**9,
                    "end_ns": (c * PER_CLIENT + k + 1) * 10**9,
                    "verdict": "no_slip",
                    "annotator": f"a{c}",
                    "idempotency_key": key,
                }
                while True:  # retry the same key until acknowledged
                    try:
                        r = h.post("/api/labels", json=body)
                    except httpx.HTTPError:
                        time.sleep(0.05)
                        continue
                    if r.status_code == 201:
                        with lock:
                            acked[key] = r.json()["id"]
                        break
                    assert r.status_code >= 500, r.text  # a dying server, never a 4xx
                    time.sleep(0.05)

    def killer() -> None:
        rng = random.Random(7)
        for _ in range(KILLS):
            time.sleep(rng.uniform(0.5, 1.5))
            if done.is_set():
                return
            server["proc"].send_signal(signal.SIGKILL)
            server["proc"].wait()
            server["proc"] = _start(env)
            _up(url, server["proc"])

    threads = [threading.Thread(target=client, args=(c,)) for c in range(CLIENTS)]
    kill = threading.Thread(target=killer)
    for t in threads + [kill]:
        t.start()
    for t in threads:
        t.join(timeout=300)
    done.set()
    kill.join(timeout=120)
    server["proc"].terminate()
    server["proc"].wait(timeout=20)
    assert len(acked) == CLIENTS * PER_CLIENT
    db = connect(s)
    # keys are stored per user: "<user>\x1f<key>"
    rows = {
        r["idempotency_key"].removeprefix("test-lead\x1f"): r["id"]
        for r in db.query("SELECT id, idempotency_key FROM label_events")
    }
    assert len(rows) == CLIENTS * PER_CLIENT  # none lost, none doubled
    assert all(rows[k] == i for k, i in acked.items())  # the acknowledged event itself
    assert integrity(db) == "ok"
