"""First start: the demo log is simulated and ingested while the page shows the job's progress."""


def test_first_start_populates_the_app_with_the_demo(demo_server, page):
    page.goto(demo_server)
    page.wait_for_selector("#jobs li", timeout=15_000)  # the demo job, in progress
    assert "demo" in page.locator("#jobs li").first.inner_text()
    row = page.locator("#runs tbody tr")
    row.first.wait_for(timeout=90_000)
    text = row.first.inner_text()
    assert (
        "demo_seed0_0.5min_imu.mcap" in text and "menagerie" in text and "demo (simulated)" in text
    )
    assert page.console_errors == []
