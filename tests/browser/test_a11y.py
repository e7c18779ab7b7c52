"""Accessibility: axe-core (vendored by the frontend build) on every page, in Chromium.
No serious or critical violation on any page, for the role that uses it."""

from __future__ import annotations

import pytest
from browser_helpers import ARTIFACTS, first_login, until

from prepare.settings import REPO_ROOT

AXE = REPO_ROOT / "frontend" / "vendor" / "axe.min.js"
SEVERE = ("serious", "critical")
# Swagger UI (/docs) puts a button inside its clickable operation summaries; that markup is
# the library's own (swagger-api/swagger-ui), not ours: the one rule left out, on that page
THIRD_PARTY = {"/docs": ["nested-interactive"]}


def axe(page, skip: tuple[str, ...] = ()) -> list[dict]:
    """The serious and critical violations of the page as it stands: rule, impact, where."""
    page.evaluate(AXE.read_text())  # evaluated by the debugger, as the CSP allows no inline
    rules = {r: {"enabled": False} for r in skip}
    found = page.evaluate(
        """async (rules) => (await axe.run(document, { resultTypes: ["violations"], rules }))
          .violations.map((v) => ({ id: v.id, impact: v.impact, help: v.help,
                         where: v.nodes.slice(0, 3).map((n) => n.target.join(" ")) }))""",
        rules,
    )
    return [v for v in found if v["impact"] in SEVERE]


def _report(name: str, bad: dict) -> dict:
    """The violations, kept under test-artifacts/ (pytest cuts long assertion messages)."""
    import json

    ARTIFACTS.mkdir(exist_ok=True)
    (ARTIFACTS / f"a11y-{name}.json").write_text(json.dumps(bad, indent=1))
    return {k: [(v["id"], v["where"]) for v in vs] for k, vs in bad.items() if vs}


def _ready(page, url: str) -> None:
    page.goto(url)
    if url.endswith("/docs"):  # Swagger UI's own page: ready when the API's title is drawn
        page.wait_for_selector(".swagger-ui .info", timeout=60_000)
        return
    until(page, "document.body.dataset.ready === 'true'", 90)


@pytest.mark.skipif(not AXE.exists(), reason="axe-core is vendored by the frontend build (npm)")
def test_every_lead_page_has_no_serious_accessibility_violation(model_server, page):
    page.set_viewport_size({"width": 1400, "height": 900})
    bad = {}
    for path in (
        "/",
        "/review.html",
        "/run.html?run=1",
        "/dashboard.html",
        "/models.html",
        "/docs",
    ):
        _ready(page, model_server + path)
        bad[path] = axe(page, tuple(THIRD_PARTY.get(path, ())))
        ARTIFACTS.mkdir(exist_ok=True)
        name = path.strip("/").split(".")[0].split("?")[0] or "runs"
        page.screenshot(path=ARTIFACTS / f"page-{name}-1400x900.png")
    assert all(not v for v in bad.values()), _report("lead", bad)


@pytest.mark.skipif(not AXE.exists(), reason="axe-core is vendored by the frontend build (npm)")
def test_the_login_and_admin_pages_have_no_serious_accessibility_violation(locked_server, page):
    url, once = locked_server
    page.set_viewport_size({"width": 1400, "height": 900})
    page.goto(f"{url}/login.html")
    page.wait_for_selector("#login")
    bad = {"login": axe(page)}
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=ARTIFACTS / "page-login-1400x900.png")
    first_login(page, once)
    _ready(page, f"{url}/admin.html")
    bad["admin"] = axe(page)
    page.screenshot(path=ARTIFACTS / "page-admin-1400x900.png")
    assert all(not v for v in bad.values()), _report("admin", bad)
