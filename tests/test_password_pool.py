"""Password checks on their own bounded pool (issue 43 item 5): a spray of log-ins with
made-up names costs no CPU and stalls no other route; a full pool is a 429 that gives back
the failure the throttle reserved; argon2 failing in itself is a 503 never counted."""

from __future__ import annotations

import contextlib
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
from helpers import local_client, serve

from prepare import _checks, auth
from prepare.api import create_app

WRONG = "not the password at all"


def _login(c, name, password):
    return c.post("/api/auth/login", json={"username": name, "password": password})


def test_a_made_up_name_waits_as_a_check_takes_without_one(settings, db, monkeypatch):
    calls = []
    real = auth._hasher

    class Counting:
        def verify(self, *a):
            calls.append("verify")
            return real().verify(*a)

        def hash(self, *a):
            calls.append("hash")
            return real().hash(*a)

    monkeypatch.setattr(auth, "_hasher", Counting)
    auth.create_user(db, "ida", "annotator", password="first long secret")
    c = local_client(create_app(settings))
    calls.clear()
    assert _login(c, "ida", WRONG).status_code == 401
    t0 = time.perf_counter()
    for k in range(5):
        assert _login(c, f"made-up-{k}", WRONG).status_code == 401
    made_up = (time.perf_counter() - t0) / 5
    assert calls == ["verify"]  # the five made-up names hashed nothing
    assert made_up >= 0.8 * _checks.typical_s(lambda: None)  # and still took a check's time


def test_a_full_pool_is_a_429_that_counts_no_failure(settings, db, monkeypatch):
    auth.create_user(db, "ida", "annotator", password="first long secret")
    app = create_app(settings)
    monkeypatch.setattr(_checks, "_slots", threading.BoundedSemaphore(1))
    _checks._slots.acquire()  # the pool and its queue are full
    r = _login(local_client(app), "ida", WRONG)
    assert r.status_code == 429 and r.headers["Retry-After"] == str(_checks.RETRY_AFTER_S)
    assert "too many password checks at once" in r.json()["error"]["message"]
    assert app.state.login_throttle._fails == {}  # the reserved failure was given back


def test_argon2_failing_in_itself_is_a_503_and_no_failure(settings, db, monkeypatch):
    """Seen under a memory cap: the admin's right password got 401 and counted a failure."""
    from argon2.exceptions import VerificationError

    auth.create_user(db, "adm", "admin", password="first long secret")
    app = create_app(settings)

    class OutOfMemory:
        def verify(self, *a):
            raise VerificationError("Memory allocation error")

    monkeypatch.setattr(auth, "_hasher", OutOfMemory)
    r = _login(local_client(app), "adm", "first long secret")
    assert r.status_code == 503 and "could not be checked" in r.json()["error"]["message"]
    assert app.state.login_throttle._fails == {}


def _spray(url: str, n: int) -> tuple[list[int], list[float]]:
    """``n`` concurrent wrong log-ins with made-up names from ``n`` addresses; their codes
    and health's latencies [s] meanwhile, looked at every 5 ms."""
    took, stop = [], threading.Event()
    # the clients made before the spray: each makes an SSL context, tens of ms of this
    # process's GIL, which the health poller here would measure as the server's time
    h = httpx.Client(base_url=url)
    sprayer = httpx.Client(base_url=url, timeout=120, limits=httpx.Limits(max_connections=n))

    def poll_health():
        while not stop.is_set():
            t0 = time.perf_counter()
            assert h.get("/api/health").status_code == 200
            took.append(time.perf_counter() - t0)
            time.sleep(0.005)  # enough looks that the 99th percentile is not the maximum

    def one(k: int) -> int:
        head = {"X-Forwarded-For": f"10.1.{k // 250}.{k % 250 + 1}"}
        body = {"username": f"made-up-{k}", "password": WRONG}
        return sprayer.post("/api/auth/login", json=body, headers=head).status_code

    poller = threading.Thread(target=poll_health)
    poller.start()
    with ThreadPoolExecutor(n) as pool:
        codes = list(pool.map(one, range(n)))
    stop.set()
    poller.join()
    h.close()
    sprayer.close()
    return codes, sorted(took)


@pytest.mark.slow
def test_health_answers_within_200_ms_during_100_log_ins_from_100_addresses(tmp_path):
    """The issue's spray: 100 concurrent wrong log-ins, made-up names, 100 addresses (a
    trusted proxy's X-Forwarded-For), the default work factor. Health's p99 was 28.5 s."""
    env = {"PREPARE_DEMO": "false", "PREPARE_TRUSTED_PROXIES": "127.0.0.1"}
    server = serve(tmp_path / "data", tmp_path / "server.log", "--no-worker", **env)
    with contextlib.closing(server):  # stopped even when the spray fails
        codes, took = _spray(next(server), 100)
    assert set(codes) <= {401, 429} and codes.count(401) >= 80, codes
    p99 = took[int(0.99 * (len(took) - 1))]
    assert len(took) >= 10 and p99 < 0.2, (p99, len(took))
