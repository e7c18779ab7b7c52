"""Browser tests: a real `prepare serve` process and Debian's Chromium driven by Playwright."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from browser_helpers import ARTIFACTS, CHROMIUM, CHROMIUM_ARGS

if not Path(CHROMIUM).exists():
    pytest.skip(
        f"Chromium is not installed at {CHROMIUM} (apt-get install chromium; .ci/run does)",
        allow_module_level=True,
    )


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serve(tmp_path, demo: bool, procs: list | None = None, **extra: str):
    """`prepare serve` (with its worker) on a free loopback port; yields the base URL (and
    puts the process into ``procs``, to read its output)."""
    port = _free_port()
    env = {
        **os.environ,
        "PREPARE_DATA_DIR": str(tmp_path / "data"),
        "PREPARE_DEMO": "true" if demo else "false",
        "PREPARE_PORT": str(port),
        "PREPARE_JOB_POLL_MS": "50",
        **extra,
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "prepare", "serve"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    if procs is not None:
        procs.append(proc)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            urllib.request.urlopen(url + "/api/health", timeout=1)
            break
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                out = proc.stdout.read().decode() if proc.stdout else ""
                proc.kill()
                raise RuntimeError(f"prepare serve did not start:\n{out}") from None
            time.sleep(0.1)
    yield url
    proc.terminate()
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.fixture
def live_server(tmp_path):
    yield from _serve(tmp_path, demo=False)


@pytest.fixture
def quiet_server(tmp_path):
    """A server whose replays end after 12 s without a user action (PREPARE_REPLAY_IDLE_S)."""
    yield from _serve(tmp_path, demo=False, PREPARE_REPLAY_IDLE_S="12")


@pytest.fixture
def locked_server(tmp_path):
    """A server without demo log-in; yields (url, the admin's one-time password)."""
    yield from _locked(tmp_path)


def _locked(tmp_path):
    procs: list = []
    gen = _serve(tmp_path, demo=False, procs=procs, PREPARE_DEMO_LOGIN="false")
    url = next(gen)
    password = None
    while password is None:
        line = procs[0].stdout.readline().decode()
        if "one-time password" in line:
            password = line.split("one-time password ")[1].split()[0]
    yield url, password
    next(gen, None)


@pytest.fixture
def damaged_server(tmp_path):
    """A locked server started over a database whose WAL lost committed transactions in a
    crash; yields (url, the admin's one-time password)."""
    from helpers import crashed_wal, damage_wal

    from prepare.settings import Settings

    crashed_wal(Settings(data_dir=tmp_path / "before"), tmp_path / "data", 60)
    damage_wal(tmp_path / "data", "middle")
    yield from _locked(tmp_path)


@pytest.fixture
def model_server(tmp_path, model_template):
    """A server over a labelled run with a trained, active model (m0001)."""
    import shutil

    shutil.copytree(model_template, tmp_path / "data")
    yield from _serve(tmp_path, demo=False)


@pytest.fixture
def demo_server(tmp_path):
    yield from _serve(tmp_path, demo=True)


@pytest.fixture
def demo_loop_server(tmp_path):
    """A first start with the demo that never retrains by itself (the test trains)."""
    yield from _serve(tmp_path, demo=True, PREPARE_RETRAIN_AFTER_LABELS="0")


@pytest.fixture(scope="session")
def playwright():
    """The one Playwright of the session (its sync API allows one at a time)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        yield p


@pytest.fixture(scope="session")
def browser(playwright):
    b = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
    yield b
    b.close()


@pytest.fixture
def page(browser, request):
    context = browser.new_context()
    pg = context.new_page()
    errors: list[str] = []
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.console_errors = errors
    yield pg
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / f"{request.node.name}.png"))
    context.close()
