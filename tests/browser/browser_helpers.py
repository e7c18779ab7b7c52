"""Constants of the browser tests (importable, unlike conftest)."""

import contextlib
import shutil
import time

from prepare.settings import REPO_ROOT

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = REPO_ROOT / "test-artifacts"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


@contextlib.contextmanager
def demo_client(base_url: str):
    """An httpx client logged in as the local demo lead (a loopback server allows it), with
    the CSRF header its writes need."""
    import httpx

    with httpx.Client(base_url=base_url, timeout=90) as c:
        r = c.post("/api/auth/demo")
        r.raise_for_status()
        c.headers["X-CSRF-Token"] = r.json()["csrf"]
        yield c


def first_login(page, password: str, new: str = "correct horse battery") -> None:
    """On the log-in page: log in as admin with the one-time password, then change it."""
    page.fill("#username", "admin")
    page.fill("#password", password)
    page.click("#login button")
    page.wait_for_selector("#change-section:not([hidden])")
    page.fill("#new-password", new)
    page.click("#change button")
    page.wait_for_selector("body[data-ready=true]")


def until(page, js: str, timeout: float = 30.0) -> None:
    """Poll a JavaScript expression until it is true. Playwright's wait_for_function evaluates
    its predicate with eval, which the app's Content-Security-Policy forbids (it only works
    when the predicate is already true at the first look)."""
    deadline = time.monotonic() + timeout
    while not page.evaluate(js):
        assert time.monotonic() < deadline, f"timed out waiting for {js}"
        time.sleep(0.03)


def robot_drawn(page, timeout: float = 60.0) -> None:
    """Until the replay has drawn the robot for this page's 3D view: viser shows "Connected"
    before its connect handler runs (it waits for the client's first camera report, which a
    busy software renderer sends late), and the session lists a client's framing once the
    robot was sent to it."""
    until(
        page,
        "fetch(`/api/replay/sessions/${replayState.session.id}`)"
        ".then((r) => r.json()).then((s) => s.framing.length > 0)",
        timeout,
    )
