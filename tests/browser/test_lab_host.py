"""The app reached by a LAN name, not localhost (issue 18, item 5): the server binds this
machine's non-loopback address, Chromium resolves ``lab-host`` to that address, and over
plain http (not a secure context) an annotator logs in, watches the 3D replay (viser,
relayed on the app's origin) and labels with Enter."""

import os
import socket
import subprocess
import sys
import time
import urllib.request

import pytest
from browser_helpers import ARTIFACTS, CHROMIUM, CHROMIUM_ARGS, until


def _lan_address() -> str | None:
    out = subprocess.run(["hostname", "-I"], capture_output=True, text=True).stdout.split()
    for a in out:
        if "." in a and not a.startswith("127."):
            return a
    return None


LAN = _lan_address()
pytestmark = pytest.mark.skipif(
    LAN is None,
    reason="this machine has no non-loopback IPv4 address to bind the app to (hostname -I)",
)


@pytest.fixture
def lab_server(tmp_path, labelled_template):
    import shutil

    from prepare import auth
    from prepare.db import connect
    from prepare.settings import Settings

    shutil.copytree(labelled_template, tmp_path / "data")
    db = connect(Settings(data_dir=tmp_path / "data"), migrate=True)
    auth.create_user(db, "labhand", "lead", password="a lab password 7")
    db.close()
    with socket.socket() as s:
        s.bind((LAN, 0))
        port = s.getsockname()[1]
    env = {
        **os.environ,
        "PREPARE_DATA_DIR": str(tmp_path / "data"),
        "PREPARE_DEMO": "false",
        "PREPARE_HOST": LAN,
        "PREPARE_PORT": str(port),
        "PREPARE_ALLOWED_HOSTS": f"lab-host:{port}",
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "prepare", "serve"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    req = urllib.request.Request(
        f"http://{LAN}:{port}/api/health", headers={"Host": f"lab-host:{port}"}
    )
    deadline = time.monotonic() + 60
    while True:
        try:
            urllib.request.urlopen(req, timeout=1)
            break
        except OSError:
            assert proc.poll() is None and time.monotonic() < deadline, (
                proc.stdout.read().decode() if proc.poll() is not None else "no start"
            )
            time.sleep(0.1)
    yield port
    proc.terminate()
    proc.wait(timeout=15)


def test_a_lab_host_name_over_plain_http_reviews_with_the_replay(lab_server, playwright):
    base = f"http://lab-host:{lab_server}"
    # a browser of its own: the name-to-address rule is a launch flag
    browser = playwright.chromium.launch(
        executable_path=CHROMIUM,
        headless=True,
        args=[*CHROMIUM_ARGS, f"--host-resolver-rules=MAP lab-host {LAN}"],
    )
    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        _review_by_lab_host(page, base, errors)
    finally:
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "lab_host.png"))
        browser.close()


def _review_by_lab_host(page, base: str, errors: list[str]) -> None:
    page.goto(f"{base}/review.html?item=1")
    page.wait_for_url("**/login.html?next=*")  # not loopback: no demo log-in
    assert page.evaluate("window.isSecureContext") is False
    page.fill("#username", "labhand")
    page.fill("#password", "a lab password 7")
    page.click("#login button")
    page.wait_for_selector("body[data-ready=true]", timeout=90_000)
    assert page.locator("#viewer").get_attribute("src").startswith("/api/replay/")
    page.frame_locator("#viewer").locator("text=Connected").wait_for(timeout=90_000)
    page.keyboard.press("n")
    page.keyboard.press("Enter")
    until(page, "document.querySelector('#reviewed-today').textContent === '1'")
    labels = page.evaluate(
        "async () => (await (await fetch('/api/labels?annotator=labhand')).json()).labels"
    )
    assert [(lab["item_id"], lab["verdict"]) for lab in labels] == [(1, "no_slip")]
    assert errors == []
