"""The review page with its embedded viser replay, in Debian Chromium."""

import io
import time

import numpy as np
import pytest
from browser_helpers import ARTIFACTS, demo_client, robot_drawn, until
from PIL import Image


@pytest.fixture
def run(live_server, tmp_path):
    from prepare.simulate import simulate

    log = simulate(minutes=0.3, seed=8, out_dir=tmp_path, jobs=1)
    with open(log.mcap, "rb") as f, demo_client(live_server) as api:
        r = api.post("/api/runs", params={"wait": 60}, files={"file": (log.mcap.name, f)})
    assert r.status_code == 201, r.text
    return r.json()["run"]


def _open(page, server, run, start_s: float, end_s: float):
    start = run["start_ns"] + int(start_s * 1e9)
    page.set_viewport_size({"width": 1400, "height": 800})
    end = start + int((end_s - start_s) * 1e9)
    page.goto(f"{server}/review.html?run={run['id']}&start={start}&end={end}")
    page.wait_for_selector("body[data-ready=true]", timeout=30_000)
    frame = page.frame_locator("#viewer")
    frame.locator("text=Connected").wait_for(timeout=30_000)
    robot_drawn(page)
    return frame


def _shot(page) -> np.ndarray:
    png = page.locator("#viewer").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)


def _settle(page, seconds=1.5):
    time.sleep(seconds)  # swiftshader renders a few frames after each pose update


def _click_plot(page, fraction: float) -> None:
    box = page.locator("#plot .u-over").first.bounding_box()  # the position plot's area
    page.mouse.click(box["x"] + box["width"] * fraction, box["y"] + box["height"] / 2)


def test_replay_shows_the_robot_and_moves_with_the_plot_cursor(live_server, run, page):
    _open(page, live_server, run, 4.0, 5.0)
    _click_plot(page, 0.2)
    _settle(page)
    first = _shot(page)
    _click_plot(page, 0.8)
    _settle(page)
    second = _shot(page)
    ARTIFACTS.mkdir(exist_ok=True)
    Image.fromarray(first.astype(np.uint8)).save(ARTIFACTS / "replay_t20.png")
    Image.fromarray(second.astype(np.uint8)).save(ARTIFACTS / "replay_t80.png")
    assert first.std() > 10, "the 3D view is blank"
    changed = np.abs(first - second) > 25
    assert changed.mean() > 0.002, f"two times look the same ({changed.mean():.4%} pixels differ)"
    cursor = int(page.locator("#plot").get_attribute("data-cursor-ns"))
    with demo_client(live_server) as api:
        state = api.get(
            f"/api/replay/sessions/{page.evaluate('window.replayState.session.id')}"
        ).json()
    assert state["cursor_ns"] == cursor and state["clients"] == 1
    assert page.console_errors == []


def test_scrubbing_in_viser_moves_the_page_cursor(live_server, run, page):
    frame = _open(page, live_server, run, 4.0, 5.0)
    before = int(page.locator("#plot").get_attribute("data-cursor-ns"))
    # viser's panel starts minimised (the page has the controls); a user may open it
    frame.locator("text=Connected").click()
    frame.locator("button:has-text('Frame forward')").click()
    frame.locator("button:has-text('Frame forward')").click()
    until(page, f"window.replayState.cursor > {before}", timeout=5)


def test_two_contexts_replay_two_items_at_once(live_server, run, browser):
    pages = []
    for start in (3.0, 9.0):
        ctx = browser.new_context()
        pg = ctx.new_page()
        _open(pg, live_server, run, start, start + 1.0)
        pages.append((ctx, pg))
    ids = [pg.evaluate("window.replayState.session.id") for _, pg in pages]
    assert ids[0] != ids[1]
    _click_plot(pages[0][1], 0.9)
    _settle(pages[0][1], 0.5)
    with demo_client(live_server) as api:
        cursors = [api.get(f"/api/replay/sessions/{i}").json()["cursor_ns"] for i in ids]
    assert cursors[0] == int(pages[0][1].locator("#plot").get_attribute("data-cursor-ns"))
    assert cursors[1] == int(pages[1][1].locator("#plot").get_attribute("data-cursor-ns"))
    shots = [_shot(pg) for _, pg in pages]
    assert all(s.std() > 10 for s in shots)
    for ctx, pg in pages:
        pg.screenshot(path=str(ARTIFACTS / f"two_contexts_{ctx is pages[0][0]}.png"))
        ctx.close()


def test_a_fourth_tab_takes_over_the_users_oldest_replay(live_server, run, browser):
    ctx = browser.new_context()  # one browser, one user: four tabs
    try:
        tabs = []
        for k in range(4):
            pg = ctx.new_page()
            start = run["start_ns"] + int((1 + k) * 1e9)
            pg.goto(f"{live_server}/review.html?run={run['id']}&start={start}&end={start + 10**9}")
            pg.wait_for_selector("body[data-ready=true]", timeout=60_000)
            tabs.append(pg)
        # the newest tab has its replay and no refusal; the oldest one is told why it lost it
        assert "replay sessions open" not in tabs[3].locator("#status").inner_text()
        assert tabs[3].evaluate("window.replayState.session.id")
        until(tabs[0], "document.body.dataset.replay === 'closed'", 10)
        text = tabs[0].locator("#status").inner_text()
        assert "taken over by a newer page of yours" in text and "Reload" in text
        assert "DELETE" not in text
    finally:
        ctx.close()


def test_the_view_says_it_is_loading_and_viser_s_notice_shows_once(live_server, run, page):
    start = run["start_ns"] + 2 * 10**9
    url = f"{live_server}/review.html?run={run['id']}&start={start}&end={start + 10**9}"
    page.goto(url)
    page.wait_for_selector("body[data-ready=true]", timeout=60_000)
    if page.evaluate("document.body.dataset.robot") != "drawn":  # software WebGL: seconds
        assert page.locator("#viewer-loading").is_visible()
        assert "loading the robot" in page.locator("#viewer-loading").inner_text()
    until(page, "document.body.dataset.robot === 'drawn'", 90)
    assert page.locator("#viewer-loading").is_hidden()
    notice = page.frame_locator("#viewer").locator("text=Software WebGL rendering detected")
    notice.wait_for(timeout=30_000)  # the first load in this browser shows it
    page.reload()
    page.wait_for_selector("body[data-ready=true]", timeout=60_000)
    until(page, "document.body.dataset.robot === 'drawn'", 90)
    time.sleep(1.0)  # the notice comes with viser's first frames; it is closed as it comes
    assert notice.count() == 0 or not notice.first.is_visible()


def test_an_unused_replay_pauses_and_a_click_resumes_it(quiet_server, tmp_path, page):
    """Issue 30 item 11: a replay nobody acts on ends (PREPARE_REPLAY_IDLE_S); the page says
    "paused: click to resume", keeps its plots, and the click opens the same window again."""
    from prepare.simulate import simulate

    log = simulate(minutes=0.3, seed=8, out_dir=tmp_path, jobs=1)
    with open(log.mcap, "rb") as f, demo_client(quiet_server) as api:
        r = api.post("/api/runs", params={"wait": 60}, files={"file": (log.mcap.name, f)})
    assert r.status_code == 201, r.text
    run = r.json()["run"]
    page.set_viewport_size({"width": 1400, "height": 800})
    start = run["start_ns"] + 4 * 10**9
    page.goto(f"{quiet_server}/review.html?run={run['id']}&start={start}&end={start + 10**9}")
    page.wait_for_selector("body[data-ready=true]", timeout=30_000)
    before = page.locator("#viewer").get_attribute("src")
    page.wait_for_selector("body[data-replay=paused]", timeout=60_000)
    button = page.locator("#viewer-paused")
    assert button.is_visible() and button.inner_text() == "paused: click to resume"
    assert page.locator("#plot .u-over").count() > 0  # the plots stay
    button.click()
    page.wait_for_selector("body[data-ready=true]", timeout=30_000)
    until(page, "document.body.dataset.replay === ''", 10)
    after = page.locator("#viewer").get_attribute("src")
    assert after != before and button.is_hidden()
    page.frame_locator("#viewer").locator("text=Connected").wait_for(timeout=30_000)
