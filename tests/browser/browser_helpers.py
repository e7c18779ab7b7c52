"""Constants of the browser tests (importable, unlike conftest)."""

import contextlib
import shutil

from prepare.settings import REPO_ROOT

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = REPO_ROOT / "test-artifacts"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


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
