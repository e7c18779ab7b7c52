"""/docs: Swagger UI from the app's own files, under the app's Content-Security-Policy."""


def test_the_api_docs_render_without_a_cdn(live_server, page):
    outside = []
    page.on(
        "request", lambda r: outside.append(r.url) if not r.url.startswith(live_server) else None
    )
    page.goto(live_server + "/docs")
    page.wait_for_selector(".opblock-summary-path", timeout=30_000)
    paths = page.locator(".opblock-summary-path").all_inner_texts()
    assert "/api/runs" in "".join(paths) and len(paths) > 40
    assert outside == [] and page.console_errors == [], (outside, page.console_errors)
