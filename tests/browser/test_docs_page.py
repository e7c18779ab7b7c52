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
    # "Try it out" writes carry the CSRF token from its cookie (the API client's reader)
    page.context.add_cookies([{"name": "prepare_csrf", "value": "tok%2Fen", "url": live_server}])
    sent = page.evaluate("window.ui.getConfigs().requestInterceptor({headers: {}}).headers")
    assert sent == {"X-CSRF-Token": "tok/en"}, sent
