"""Logging in without the demo: the one-time admin password must be changed first."""

from browser_helpers import first_login


def test_first_login_changes_the_one_time_password(locked_server, page):
    url, once = locked_server
    page.goto(url)
    page.wait_for_url("**/login.html?next=*")
    page.fill("#username", "admin")
    page.fill("#password", "not the password")
    page.click("#login button")
    page.wait_for_selector("#status.error")
    assert "wrong username or password" in page.locator("#status").inner_text()
    first_login(page, once)
    assert "admin (admin)" in page.locator("#whoami").inner_text()
    errors = [e for e in page.console_errors if "401" not in e and "403" not in e]
    assert errors == []


def test_after_login_only_a_path_of_this_origin(locked_server, page):
    url, _ = locked_server
    page.goto(url + "/login.html?next=/%5Cevil.test:8199/")
    tried = [
        "/\\evil.test:8199/",
        "//evil.test/",
        "http://evil.test/",
        "javascript:alert(1)",
        "/\t/evil.test/",
        "/.//example.invalid/pwned",  # the outside probe's three: each resolves to "//..."
        "/..//example.invalid/pwned",
        "/%2e//example.invalid/pwned",
        "/./\\example.invalid/",
        "/runs/1?t=5#x",
        "",
        None,
    ]
    got = page.evaluate(
        "async (tried) => { const m = await import('/shell.js');"
        " return tried.map(m.sameOriginPath); }",
        tried,
    )
    assert got == ["/"] * 9 + ["/runs/1?t=5#x", "/", "/"], got


def _answer_demo(page, status: int, code: str, message: str) -> None:
    """POST /api/auth/demo answers ``status`` with the API's error shape."""
    import json

    body = json.dumps({"error": {"code": code, "message": message}})
    page.unroute("**/api/auth/demo")
    page.route(
        "**/api/auth/demo",
        lambda route: route.fulfill(status=status, body=body, content_type="application/json"),
    )


def test_a_demo_log_in_that_fails_is_said_not_hidden_behind_the_log_in_form(live_server, page):
    """A refused demo log-in (403) leads to the log-in page; one that failed otherwise is
    said on the page (a demo user has no password to type in)."""
    _answer_demo(page, 500, "internal", "the database is busy")
    page.goto(live_server)
    page.wait_for_selector("#status.error")
    assert "the demo log-in failed: the database is busy" in page.locator("#status").inner_text()
    assert "login.html" not in page.url
    _answer_demo(page, 403, "forbidden", "demo log-in refused")
    page.goto(live_server)
    page.wait_for_url("**/login.html?next=*")
