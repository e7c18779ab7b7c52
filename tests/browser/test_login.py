"""Logging in without the demo: the one-time admin password must be changed first."""


def test_first_login_changes_the_one_time_password(locked_server, page):
    url, once = locked_server
    page.goto(url)
    page.wait_for_url("**/login.html?next=*")
    page.fill("#username", "admin")
    page.fill("#password", "not the password")
    page.click("#login button")
    page.wait_for_selector("#status.error")
    assert "wrong username or password" in page.locator("#status").inner_text()
    page.fill("#password", once)
    page.click("#login button")
    page.wait_for_selector("#change-section:not([hidden])")
    page.fill("#new-password", "correct horse battery")
    page.click("#change button")
    page.wait_for_selector("body[data-ready=true]")
    assert "admin (admin)" in page.locator("#whoami").inner_text()
    errors = [e for e in page.console_errors if "401" not in e and "403" not in e]
    assert errors == []
