"""Browser tests: a real `prepare serve` process and Debian's Chromium driven by Playwright."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from browser_helpers import ARTIFACTS, CHROMIUM, CHROMIUM_ARGS
from helpers import serve

if not Path(CHROMIUM).exists():
    pytest.skip(
        f"Chromium is not installed at {CHROMIUM} (apt-get install chromium; .ci/run does)",
        allow_module_level=True,
    )


def _serve(tmp_path, demo: bool, **extra: str):
    """`prepare serve` (with its worker) on a free loopback port; yields the base URL. Its
    output goes to ``tmp_path/server.log``, which a failing test's report shows."""
    log = tmp_path / "server.log"
    _SERVER_LOGS.append(log)
    demo_env = {"PREPARE_DEMO": "true" if demo else "false", "PREPARE_JOB_POLL_MS": "50"}
    yield from serve(tmp_path / "data", log, **(demo_env | extra))


_SERVER_LOGS: list[Path] = []  # the servers of the test running now


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A failing browser test's report ends with what its server printed, and where its
    page was with the errors it logged."""
    outcome = yield
    report = outcome.get_result()
    pg = item.funcargs.get("page") if report.when == "call" else None
    if report.failed and pg is not None:
        said = "\n".join(pg.console_errors) or "(none)"
        report.sections.append(("browser", f"at {pg.url}\nconsole errors:\n{said}"))
    if report.failed:
        for log in _SERVER_LOGS:
            text = log.read_text(errors="replace") if log.exists() else "(no output file)"
            report.sections.append((f"server output ({log.parent.name})", text[-6000:]))
    if report.when == "teardown":
        _SERVER_LOGS.clear()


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
    gen = _serve(tmp_path, demo=False, PREPARE_DEMO_LOGIN="false")
    url = next(gen)
    deadline = time.monotonic() + 30
    while "one-time password " not in (said := (tmp_path / "server.log").read_text()):
        assert time.monotonic() < deadline, f"no one-time password was printed:\n{said}"
        time.sleep(0.05)
    password = said.split("one-time password ")[1].split()[0]
    yield url, password
    next(gen, None)


@pytest.fixture
def broken_page_server(tmp_path, make_mcap):
    """A server started over a database whose leases page was overwritten (issue 43 item 9),
    with one item to claim."""
    from helpers import damage_page_of

    from prepare.db import connect
    from prepare.detect import _store
    from prepare.ingest import ingest_file
    from prepare.settings import Settings

    settings = Settings(data_dir=tmp_path / "data", backup_every_h=0)
    db = connect(settings, migrate=True)
    run = ingest_file(db, settings, make_mcap(500)).run
    t0 = run.start_ns + 2 * 10**9
    _store(db, run.id, "manual", {}, 500, 150, [(t0, t0 + 3 * 10**9, 1.0)])
    db.close()
    damage_page_of(settings, "leases")
    yield from _serve(tmp_path, demo=False)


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
