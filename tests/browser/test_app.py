"""The browser app end to end in Debian Chromium: keyboard review, deep links, lead pages,
model downloads, the admin's users and audit log."""

import csv
import io
import re
import time

import numpy as np
import pytest
from browser_helpers import ARTIFACTS, demo_client, first_login, until


@pytest.fixture
def queued(live_server, tmp_path):
    """A simulated 60 s walk on ice, ingested and detected: review items in the queue (the
    stance detector's flags cluster, so 40 s made only two)."""
    from prepare.simulate import simulate

    log = simulate(minutes=1, seed=5, out_dir=tmp_path, jobs=1, terrain="ice")
    with open(log.mcap, "rb") as f, demo_client(live_server) as api:
        r = api.post("/api/runs", params={"wait": 90}, files={"file": (log.mcap.name, f)})
        assert r.status_code == 201, r.text
        deadline = time.monotonic() + 90
        while api.get("/api/stats").json()["overall"]["items"] < 3:
            assert time.monotonic() < deadline, (
                "detection did not queue three items",
                api.get("/api/stats").json()["overall"],
            )
            time.sleep(0.3)
    return r.json()["run"]


def _wait_item(page, not_id=None):
    until(
        page,
        "document.body.dataset.ready === 'true' && document.body.dataset.itemId "
        f"&& document.body.dataset.itemId !== '{not_id or ''}'",
    )
    return int(page.evaluate("document.body.dataset.itemId"))


def _cursor(page) -> int:
    return int(page.locator("#plot").get_attribute("data-cursor-ns"))


def _step(page, key: str) -> None:
    before = _cursor(page)
    page.keyboard.press(key)
    until(
        page,
        f"Number(document.querySelector('#plot').dataset.cursorNs) "
        f"{'>' if key == 'ArrowRight' else '<'} {before}",
        5,
    )


def test_three_items_labelled_with_the_keyboard_alone(live_server, queued, page):
    page.set_viewport_size({"width": 1500, "height": 950})
    page.goto(f"{live_server}/review.html")
    first = _wait_item(page)
    assert page.locator("#reviewed-today").inner_text() == "0"
    assert page.locator(".plot").count() >= 3  # position, velocity, effort
    assert page.locator("#help").is_hidden()
    page.keyboard.press("?")
    assert page.locator("#help").is_visible()
    page.keyboard.press("Escape")
    assert page.locator("#help").is_hidden()
    # 1: a slip with its onset and offset, legs FL and HL
    page.keyboard.press("s")
    _step(page, "ArrowRight")
    page.keyboard.press("[")
    onset = _cursor(page)
    for _ in range(3):
        _step(page, "ArrowRight")
    page.keyboard.press("]")
    offset = _cursor(page)
    page.keyboard.press("1")
    page.keyboard.press("3")
    assert page.locator("#verdict").inner_text() == "slip"
    page.keyboard.press("Enter")
    second = _wait_item(page, first)
    until(page, "document.querySelector('#reviewed-today').textContent === '1'")
    # 2: no slip
    page.keyboard.press("n")
    page.keyboard.press("Enter")
    third = _wait_item(page, second)
    until(page, "document.querySelector('#reviewed-today').textContent === '2'")
    # 3: undo the no-slip: its item comes back, the stats go back
    page.keyboard.press("z")
    assert _wait_item(page, third) == second
    until(page, "document.querySelector('#reviewed-today').textContent === '1'")
    with demo_client(live_server) as api:
        labels = api.get("/api/labels").json()["labels"]
    assert [(lab["item_id"], lab["verdict"]) for lab in labels] == [(first, "slip")]
    # a plot toggled off stays off on the next item
    page.uncheck("input[data-kind=effort]")
    page.locator("#what").click()  # focus off the checkbox: keys again
    page.keyboard.press("n")
    page.keyboard.press("Enter")
    _wait_item(page, second)
    assert page.locator("[data-plot=effort]").is_hidden()
    assert page.locator("[data-plot=velocity]").is_visible()
    assert (labels[0]["onset_ns"], labels[0]["offset_ns"]) == (onset, offset) and onset < offset
    assert labels[0]["legs"] == ["fl", "hl"] and labels[0]["client_ms"] > 0
    assert page.console_errors == []


def test_an_unsure_verdict_with_a_comment_and_counters_that_agree(live_server, queued, page):
    page.goto(f"{live_server}/review.html")
    first = _wait_item(page)
    until(page, "document.querySelector('#items-left').textContent !== '–'")
    left = int(page.locator("#items-left").inner_text())
    with demo_client(live_server) as api:  # the page's count is what the queue will serve
        assert left == sum(r["left"] for r in api.get("/api/worklist").json()["runs"])
    page.keyboard.press("u")
    page.keyboard.press("c")  # the comment box, by a key
    page.keyboard.type("too dark: the FR foot is hidden [1]")  # keys in the box are text
    assert page.evaluate("window.replayState.label.spans.list.length") == 0
    page.keyboard.press("Enter")  # submits from the box
    _wait_item(page, first)
    until(page, f"document.querySelector('#items-left').textContent === '{left - 1}'")
    assert page.locator("#comment").input_value() == ""  # a new item, a new comment
    with demo_client(live_server) as api:
        (lab,) = api.get("/api/labels").json()["labels"]
    assert (lab["item_id"], lab["verdict"]) == (first, "unsure")
    assert lab["comment"] == "too dark: the FR foot is hidden [1]"
    assert page.console_errors == []


def _mark_span(page, gap: int) -> tuple[int, int]:
    for _ in range(gap):
        _step(page, "ArrowRight")
    page.keyboard.press("[")
    onset = _cursor(page)
    for _ in range(2):
        _step(page, "ArrowRight")
    page.keyboard.press("]")
    return onset, _cursor(page)


def test_three_slips_in_one_item_with_the_keyboard_alone(live_server, queued, page, tmp_path):
    from prepare.db import connect
    from prepare.ingest import get_run, load_arrays
    from prepare.review import confirmed_slips, item_states
    from prepare.settings import Settings
    from prepare.train import tick_labels

    page.set_viewport_size({"width": 1400, "height": 900})
    page.goto(f"{live_server}/review.html")
    item = _wait_item(page)
    # one frame (20 ms) is shorter than the slip definition's 30 ms: refused, said, not kept
    page.keyboard.press("[")
    _step(page, "ArrowRight")
    page.keyboard.press("]")
    assert "at least 30 ms" in page.locator("#saved").inner_text()
    _step(page, "ArrowRight")
    page.keyboard.press("]")  # the open span closed 40 ms on: kept, then removed again
    assert page.locator("#spans").get_attribute("data-count") == "1"
    page.keyboard.press("e")  # selected (Tab moves the focus, as everywhere)
    page.keyboard.press("Delete")
    assert page.locator("#spans").get_attribute("data-count") == "0"
    # gaps of 7 frames: more than two ticks of the 60 ms clock between slips
    marks = [_mark_span(page, 1 if k == 0 else 7) for k in range(3)]
    page.keyboard.press("2")  # FR: the last slip's leg
    assert page.locator("#spans").get_attribute("data-count") == "3"
    page.keyboard.press("e")  # the first slip selected: the leg keys apply to it
    page.keyboard.press("1")
    assert "selected" in page.locator("#spans li").first.get_attribute("class")
    page.keyboard.press("Escape")
    page.keyboard.press("n")  # no slip, then slip again: the spans are still there
    page.keyboard.press("s")
    assert page.locator("#spans").get_attribute("data-count") == "3"
    page.keyboard.press("Enter")  # slip 2 names no leg: asked once, nothing sent yet
    assert "Slip 2 names no leg" in page.locator("#saved").inner_text()
    assert page.evaluate("document.body.dataset.itemId") == str(item)
    page.keyboard.press("Enter")  # sent as it is
    _wait_item(page, item)
    with demo_client(live_server) as api:
        text = api.get("/api/labels/export", params={"format": "csv"}).text
    rows = list(csv.reader(io.StringIO(text)))[1:]  # text cells are quoted
    slips = [r for r in rows if r[4] == "slip"]
    assert len(slips) == 3 and len({r[0] for r in slips}) == 1  # three spans, one label_id
    assert [(int(r[5]), int(r[6])) for r in slips] == marks
    assert [r[7] for r in slips] == ["fl", "", "fr"]
    settings = Settings(data_dir=tmp_path / "data")
    db = connect(settings)
    # the item may have been drawn for double labelling: here one reviewer's label is final
    db.execute("UPDATE items SET needs_labels = 1 WHERE id = ?", [item])
    run = get_run(db, queued["id"])
    t = load_arrays(settings.data_dir, run.sha256).tick_t_ns
    spans = [(s["onset_ns"], s["offset_ns"]) for lab in confirmed_slips(db) for s in lab["spans"]]
    y = tick_labels(t, item_states(db, run_id=run.id), spans)
    rises = np.flatnonzero(np.diff(np.concatenate(([0], (y == 1).astype(int)))) == 1)
    assert len(rises) == 3  # three positive ranges of ticks to train on
    db.close()
    assert page.console_errors == []


def _framed(page, api, what: str) -> dict:
    """The robot's place in the 3D view once the client has reported its camera: its box
    at least 40% of the view's height, its centre in the middle third both ways."""
    sid = page.evaluate("replayState.session.id")
    deadline, seen = time.monotonic() + 10, None
    while time.monotonic() < deadline:
        framing = api.get(f"/api/replay/sessions/{sid}").json()["framing"]
        seen = framing[-1] if framing else None
        if (
            seen
            and seen["height_share"] >= 0.4
            and all(1 / 3 <= seen[k] <= 2 / 3 for k in ("centre_x", "centre_y"))
        ):
            return seen
        time.sleep(0.2)
    raise AssertionError(f"{what}: the robot is not framed: {seen}")


def test_the_replay_view_frames_the_robot(live_server, queued, page):
    page.set_viewport_size({"width": 1400, "height": 900})
    page.goto(f"{live_server}/review.html")
    first = _wait_item(page)
    view = page.locator("#viewer").bounding_box()
    assert view["width"] >= 700, view  # at least half the page's width
    with demo_client(live_server) as api:
        start = _framed(page, api, "at the item's start")
        page.locator("#viewer").screenshot(path=str(ARTIFACTS / "replay-start.png"))
        page.click("#player [data-control=play]")  # the page's controls, under the view
        time.sleep(1.5)
        playing = _framed(page, api, "in the middle of playback")
        page.locator("#viewer").screenshot(path=str(ARTIFACTS / "replay-playing.png"))
        page.click("#player [data-control=play]")
        page.keyboard.press("n")
        page.keyboard.press("Enter")
        _wait_item(page, first)
        after = _framed(page, api, "after the switch to the next item")
        page.locator("#viewer").screenshot(path=str(ARTIFACTS / "replay-next.png"))
    assert start["height_share"] >= 0.4 and playing["height_share"] >= 0.4
    assert after["height_share"] >= 0.4
    assert page.console_errors == []


PLOT_AXES = """() => Object.entries(window.reviewPlots.charts).map(([key, u]) => ({ key,
  x: u.axes[0].label, y: u.axes[1].label, ticks: u.axes[1]._values || [],
  series: u.series.slice(1).filter((s) => s.show).map((s) => s.label) }))"""


def test_the_plots_lead_with_the_foot_cues_and_can_be_read(live_server, queued, page):
    page.set_viewport_size({"width": 1400, "height": 900})
    page.goto(f"{live_server}/review.html")
    _wait_item(page)
    order = page.eval_on_selector_all("#plot .plot", "els => els.map(e => e.dataset.plot)")
    assert order[:5] == ["foot-fl", "foot-fr", "foot-hl", "foot-hr", "traces"], order
    label = page.locator("[data-plot=foot-hl]").get_attribute("aria-label")
    assert "HL stance foot ground speed [m/s]" == label
    assert page.locator("[data-plot=traces] canvas").bounding_box()["height"] >= 150
    # every plot: 3 labelled y ticks at least, a unit, seconds from the item's start on x,
    # and a legend naming its lines; the flagged ticks are not on the review page
    for ax in page.evaluate(PLOT_AXES):
        assert len(ax["ticks"]) >= 3 and all(t.strip() for t in ax["ticks"]), ax
        assert ax["x"] == "s from the item's start", ax
        assert ax["key"] == "traces" or "[" in ax["y"], ax
        legend = page.locator(f"[data-plot='{ax['key']}'] .u-legend").inner_text()
        assert all(name in legend for name in ax["series"]), (legend, ax)
    assert "flagged" not in page.locator("#plot").inner_text()
    joints = page.locator("[data-plot=position] .u-legend").inner_text()
    assert "FL knee" in joints and "HR knee" in joints and "hip x" not in joints  # shown only
    # compact: the knees only, until a hip joint is ticked
    knees = page.evaluate("document.querySelectorAll('input[data-joint]:checked').length")
    assert knees == 1
    box = page.locator("[data-plot=foot-fr] .u-over").bounding_box()
    page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] / 2)
    value = page.locator("[data-plot=foot-fr] .u-legend .u-series").nth(1).inner_text()
    assert any(c.isdigit() for c in value), value  # the value under the mouse
    before = _cursor(page)
    page.mouse.click(box["x"] + box["width"] * 0.8, box["y"] + box["height"] / 2)
    until(page, f"Number(document.querySelector('#plot').dataset.cursorNs) !== {before}", 5)
    ARTIFACTS.mkdir(exist_ok=True)
    page.evaluate("window.scrollTo(0, 0)")
    until(page, "document.body.dataset.robot === 'drawn'", 90)
    time.sleep(1.5)  # software WebGL draws a few frames after the robot arrives
    page.screenshot(path=ARTIFACTS / "review-1400x900.png")  # the README's first picture
    assert page.console_errors == []


def test_review_keys_work_whatever_has_focus_and_tab_moves_focus(live_server, queued, page):
    page.goto(f"{live_server}/review.html")
    _wait_item(page)
    page.click("input[data-kind=effort]")  # a plot checkbox takes the focus
    assert page.evaluate("document.activeElement.dataset.kind") == "effort"
    page.keyboard.press("s")
    assert page.locator("#verdict").inner_text() == "slip"
    page.keyboard.press(" ")  # on a checkbox, Space keeps its meaning
    assert page.locator("input[data-kind=effort]").is_checked()
    page.keyboard.press("u")
    assert page.locator("#verdict").inner_text() == "unsure"
    _step(page, "ArrowRight")  # arrows too
    before = page.evaluate("document.activeElement.outerHTML")
    page.keyboard.press("Tab")  # Tab moves the focus, and selects no span
    assert page.evaluate("document.activeElement.outerHTML") != before
    # spans marked, then N: kept greyed, and said so
    page.locator("#what").click()
    page.keyboard.press("[")
    _step(page, "ArrowRight")
    page.keyboard.press("]")
    page.keyboard.press("n")
    assert "kept greyed and will not be sent" in page.locator("#saved").inner_text()
    assert "unsent" in page.locator("#spans").get_attribute("class")
    page.keyboard.press("s")
    assert "unsent" not in page.locator("#spans").get_attribute("class")
    assert page.console_errors == []


def test_the_label_panel_is_in_view_at_1400x900(live_server, queued, page):
    page.set_viewport_size({"width": 1400, "height": 900})
    page.goto(f"{live_server}/review.html")
    _wait_item(page)
    for scroll in (0, 2000):  # at the top, and with the plots scrolled far down
        page.evaluate(f"window.scrollTo(0, {scroll})")
        for sel in ("#verdict", "#legs", "#submit"):
            box = page.locator(sel).bounding_box()
            assert box["y"] >= 0 and box["y"] + box["height"] <= 900, (scroll, sel, box)
    view = page.locator("#viewer").bounding_box()
    assert view["width"] >= 1400 * 0.45 and view["height"] >= 300, view


def _near(t_ns: int) -> str:
    """JS: the page's cursor within 30 ms of t_ns (the replay's nearest frame)."""
    return f"Math.abs(Number(document.querySelector('#plot').dataset.cursorNs) - {t_ns}) < 3e7"


def _elements(page) -> dict:
    return {
        "plots": page.eval_on_selector_all("#plot .plot", "els => els.map(e => e.dataset.plot)"),
        "series": [a["series"] for a in page.evaluate(PLOT_AXES)],
        "evidence": page.locator("#evidence button").count(),
        "words": page.locator("#evidence").inner_text().split(":")[0],
    }


def test_an_audit_item_looks_like_an_anomaly_item_and_shows_its_evidence(
    live_server, queued, page, tmp_path
):
    import sqlite3

    with sqlite3.connect(tmp_path / "data" / "annotations.db") as con:
        kinds = dict(con.execute("SELECT kind, MIN(id) FROM items WHERE active = 1 GROUP BY kind"))
    assert {"anomaly", "audit"} <= set(kinds), kinds
    seen = {}
    for kind, item in kinds.items():
        page.goto(f"{live_server}/review.html?item={item}")
        until(
            page,
            f"document.body.dataset.ready === 'true' && document.body.dataset.itemId === '{item}'",
        )
        seen[kind] = _elements(page)
        text = page.locator("#evidence").inner_text()
        assert text.startswith("Strongest evidence: "), text
        assert "operating point" not in text and "threshold" not in text
        if page.locator("#evidence-jump").count():  # the peak to 3 decimals, true to the line
            mps = float(re.search(r"at (\d+\.\d{3}) m/s over the ground", text).group(1))
            assert ("under the 0.15 m/s slip line" in text) == (mps < 0.15), text
            assert "resting noise" in text, text  # and why it is there, in words
    assert seen["audit"] == seen["anomaly"], seen
    # a click on the evidence moves the cursor to it
    jump = page.locator("#evidence-jump")
    if jump.count():
        want = int(jump.get_attribute("data-t-ns"))
        jump.click()
        until(page, _near(want))
    assert page.console_errors == []


def test_a_span_at_a_cue_peak_in_three_keys_and_shift_steps_100_ms(
    live_server, queued, page, tmp_path
):
    import sqlite3

    with sqlite3.connect(tmp_path / "data" / "annotations.db") as con:
        (top,) = con.execute(
            "SELECT id FROM items WHERE kind = 'anomaly' ORDER BY score DESC LIMIT 1"
        ).fetchone()  # the queue may serve an audit first: audits take random places
    page.goto(f"{live_server}/review.html?item={top}")
    _wait_item(page)
    page.locator("#plot").click(position={"x": 5, "y": 40})  # the item's start, near enough
    peaks = page.evaluate("window.replayState.peaks")
    assert peaks, "the ice walk's first item has no foot over the slip line"
    before = _cursor(page)
    page.keyboard.press("Shift+ArrowRight")
    until(page, f"Number(document.querySelector('#plot').dataset.cursorNs) > {before}", 5)
    assert 80e6 <= _cursor(page) - before <= 120e6, _cursor(page) - before
    page.keyboard.press("Shift+ArrowLeft")
    until(page, f"Number(document.querySelector('#plot').dataset.cursorNs) < {before + 50e6}", 5)
    start = _cursor(page)
    peak = next(p for p in peaks if p["t_ns"] > start)
    page.keyboard.press(".")  # 1: the next peak
    until(page, _near(peak["t_ns"]), 5)
    # one cursor, moved by a key with the mouse elsewhere, reads every time plot's legend
    page.mouse.move(1, 1)
    values = page.evaluate(
        "[...document.querySelectorAll('.plot:not([hidden])')].map(p => [p.dataset.plot, "
        "[...p.querySelectorAll('.u-legend .u-value')].map(v => v.textContent)])"
    )
    assert len(values) >= 5, values  # four foot tracks, the traces and the joints
    for plot, texts in values:
        assert texts and all(t not in ("--", "") for t in texts[:2]), (plot, texts)
    page.keyboard.press("[")  # 2: the span opens where the speed crossed the line
    page.keyboard.press("]")  # 3: and ends where it fell back under it
    spans = page.evaluate("window.replayState.label.spans.list.map(s => [s.onset, s.offset])")
    assert spans == [[peak["from_ns"], peak["to_ns"]]], (spans, peak)
    assert page.evaluate("window.replayState.label.verdict") == "slip"
    # M instead: one key marks the slide from its rise above the resting level, with its leg
    page.keyboard.press("e")
    page.keyboard.press("Delete")
    page.keyboard.press("m")
    (onset, offset, legs), *more = page.evaluate(
        "window.replayState.label.spans.list.map(s => [s.onset, s.offset, [...s.legs]])"
    )
    assert not more and legs == [peak["leg"]], (onset, offset, legs, peak)
    assert onset <= peak["from_ns"] < peak["to_ns"] <= offset
    width = page.evaluate(
        "Math.min(...[...document.querySelectorAll('.span-mark')].map(m => m.offsetWidth))"
    )
    assert width >= 4  # drawn at least 4 px wide, above the cursor line
    assert page.console_errors == []


def test_a_deep_link_opens_the_run_at_its_time(live_server, queued, page):
    t = queued["start_ns"] + 12_345_000_000
    page.goto(f"{live_server}/runs/{queued['id']}?t={t}")
    page.wait_for_selector("body[data-ready=true]", timeout=30_000)
    # the browser holds ns stamps as float64: exact to 256 ns at today's epoch times
    assert abs(_cursor(page) - t) <= 256
    link = page.locator("#deeplink").get_attribute("href")
    assert link.startswith(f"/runs/{queued['id']}?t=") and abs(int(link.split("=")[1]) - t) <= 256
    sid = page.evaluate("window.replayState.session.id")
    with demo_client(live_server) as api:
        deadline = time.monotonic() + 5
        while abs(api.get(f"/api/replay/sessions/{sid}").json()["cursor_ns"] - t) > 256:
            assert time.monotonic() < deadline, "the 3D replay did not move to the link's time"
            time.sleep(0.1)
    assert page.console_errors == []


def _login(page, url, username, password):
    page.goto(f"{url}/login.html")
    page.fill("#username", username)
    page.fill("#password", password)
    page.click("#login button")
    page.wait_for_selector("body[data-ready=true]")


def test_an_annotator_cannot_see_lead_pages(locked_server, page, tmp_path):
    from prepare import auth
    from prepare.db import connect
    from prepare.settings import Settings

    url, _ = locked_server
    db = connect(Settings(data_dir=tmp_path / "data"))
    auth.create_user(db, "ann", "annotator", password="a long enough secret")
    _login(page, url, "ann", "a long enough secret")
    assert "ann (annotator)" in page.locator("#whoami").inner_text()
    links = page.locator("header nav a").all_inner_texts()
    assert "Dashboard" not in links and "Models" not in links and "Review" in links
    for path in ("/dashboard.html", "/models.html", "/admin.html"):
        page.goto(url + path)
        page.wait_for_selector("#refused")
        assert "for leads" in page.locator("#refused").inner_text() or path == "/admin.html"
    assert page.request.get(f"{url}/api/models/active").status == 403
    errors = [e for e in page.console_errors if "401" not in e and "403" not in e]
    assert errors == []


def test_a_lead_sees_the_dashboard_and_downloads_a_model(model_server, page, tmp_path):
    import json
    import sqlite3

    # a finished look-ahead sweep's record (training three models would take minutes)
    points = [
        {
            "x_ms": x,
            "full": {
                s: {"precision": 0.9 - x / 4000, "recall": 0.8 - x / 3000, "f": 0.84 - x / 3500}
                for s in ("stratified", "grouped")
            },
            "features": 440,
            "ablated": None,
        }
        for x in (0, 360, 720)
    ]
    with sqlite3.connect(tmp_path / "data" / "annotations.db") as con:
        con.execute(
            "INSERT INTO experiments (kind, job_id, preset, points, created_at) VALUES "
            "('lookahead', NULL, 'fast', ?, '2026-12-14T00:00:00Z')",
            [json.dumps(points)],
        )
        con.execute(
            "INSERT INTO operating_points (site, detector, threshold, target_recall, "
            "recall, recall_lower, slips, audited_slips, effective_n, why, "
            "runs_redetected, created_at) VALUES ('ice hall', 'stance', 0.31, 0.98, "
            "1.0, 0.981, 120, 32, 200, 'test', 1, '2026-12-14T00:00:00Z')"
        )
    page.goto(f"{model_server}/dashboard.html")
    page.wait_for_selector("body[data-ready=true]")
    assert "%" in page.locator("[data-card='effort reduction'] b").inner_text()
    threshold = page.locator("#operating").inner_text()
    assert "ice hall" in threshold and "threshold 0.310 m/s chosen by recall" in threshold
    assert "32 audited of 120 confirmed slips" in threshold
    recall = page.locator("[data-card='detector recall (audited)']").inner_text()
    assert "not enough audits yet" in recall  # the template's few audits give no figure
    # the per-site line says the same of the same site, in the same words
    site_line = page.locator("#operating li[data-site='ice hall'] .site-recall").inner_text()
    assert "not enough audits yet" in site_line, site_line
    assert "0%" in page.locator("#effort .bar-scale").inner_text()  # the bars have a scale
    assert "100%" in page.locator("#progress-bars .bar-scale").inner_text()
    assert page.locator("#effort .bar-row").count() >= 2  # overall and the run
    page.goto(f"{model_server}/models.html")
    page.wait_for_selector("body[data-ready=true]")
    assert page.locator("#models tbody tr").count() == 1
    assert "active" in page.locator("#models tbody tr").inner_text()
    # a verdict in words, in the list and the detail, and what the figures mean
    verdict = page.locator("#verdict").inner_text()
    assert verdict.startswith(("Usable: it catches", "Not usable yet: ")), verdict
    assert verdict in page.locator("#models tbody tr").inner_text()
    assert "trust these" in page.locator("#metrics").inner_text()
    assert "flatters the model" in page.locator("#metrics").inner_text()
    # all events and those of 100 ms or more at the recommended threshold, all at the paper's
    assert page.locator("#events .lead-words").count() == 3
    assert "slip events of 100 ms or more" in page.locator("#events").inner_text()
    assert "shorter slip events" in page.locator("#events .long-words").inner_text()
    assert page.locator("#pr canvas").count() >= 1
    assert "per event" in page.locator("#pr .u-legend").inner_text()
    caught = page.locator("#events").inner_text()  # judged per slip event
    assert "slip events caught" in caught and "false alarms per minute" in caught
    assert "best event F on grouped out-of-fold p_slip" in page.locator("#pr-note").inner_text()
    # calibration: the reliability curve before and after, and both thresholds' figures
    assert page.locator("#reliability canvas").count() >= 1
    assert "calibrated p_slip" in page.locator("#reliability .u-legend").inner_text()
    assert "Brier score" in page.locator("#reliability-note").inner_text()
    rows = page.locator("#events .cards")
    assert rows.count() == 3 and rows.nth(2).get_attribute("data-threshold") == "0.5"
    assert "recommended threshold, all slip events" in rows.nth(0).inner_text()
    assert "of 100 ms or more" in rows.nth(1).inner_text()
    assert "the paper's threshold" in rows.nth(2).inner_text()
    assert int(page.locator("#importance").get_attribute("data-channels")) >= 36
    assert 3 <= int(page.locator("#importance").get_attribute("data-kinds")) <= 8  # by kind
    assert page.locator("#importance-top li").count() == 10
    assert "% of the importance" in page.locator("#importance-top li").first.inner_text()
    card = page.locator("#card").inner_text()  # the card as a page, the JSON a click away
    assert "recommended safe-mode threshold" in card and "sha256" in card
    assert "kept only near the detection's own slip flags" in card  # how spans became rows
    assert page.locator("#card a[data-fmt=card]").count() == 1
    ARTIFACTS.mkdir(exist_ok=True)
    page.set_viewport_size({"width": 1400, "height": 900})
    page.locator("#detail").scroll_into_view_if_needed()
    page.screenshot(path=ARTIFACTS / "models-1400x900.png")  # the README's second picture
    sweep = page.locator("figure[data-experiment=lookahead]")
    assert sweep.locator("canvas").count() >= 1 and "look-ahead" in sweep.inner_text()
    assert "recall" in sweep.locator(".u-legend").inner_text()
    with page.expect_download() as info:
        page.click("#downloads a[data-fmt=onnx]")
    path = tmp_path / info.value.suggested_filename
    info.value.save_as(path)
    assert path.name == "m0001-model.onnx" and path.stat().st_size > 10_000
    assert page.console_errors == []


def test_the_admin_page_says_at_its_top_that_a_crash_lost_committed_work(damaged_server, page):
    url, once = damaged_server
    page.goto(f"{url}/login.html")
    first_login(page, once)
    page.goto(f"{url}/admin.html")
    page.wait_for_selector("body[data-ready=true]")
    box = page.locator("#damage")
    assert box.is_visible() and box.get_attribute("role") == "alert"
    said = box.inner_text()
    assert "write-ahead log is damaged" in said and "prepare restore" in said
    assert "committed transactions were lost" in said and ".db-wal" in said


def test_the_admin_manages_users_and_reads_the_audit_log(locked_server, page):
    url, once = locked_server
    page.goto(f"{url}/login.html")
    first_login(page, once)
    page.goto(f"{url}/admin.html")
    page.wait_for_selector("body[data-ready=true]")
    page.fill("#new-username", "<b>bob</b>")
    page.click("#new-user button")
    page.wait_for_selector("#status.error")
    assert "'<b>bob</b>'" in page.locator("#status").inner_text()  # the backend's words,
    assert page.locator("main b").count() == 0  # as text, not markup
    page.fill("#new-username", "bob")
    page.select_option("#new-role", "lead")
    page.click("#new-user button")
    page.wait_for_selector("text=one-time password")  # admin.js shows it after the tables
    assert page.locator("tr[data-user='bob'] select").input_value() == "lead"
    assert page.locator("#status").inner_text() == ""  # the first error is gone
    audit = page.locator("#audit tbody").inner_text()
    assert "user created" in audit and "bob" in audit
    assert page.locator("#damage").is_hidden()  # nothing was lost here
    # the refresh after a create fails: the password is still shown, it is never sent again
    page.route(
        "**/api/audit*",
        lambda route: route.fulfill(
            status=503,
            content_type="application/json",
            body='{"error": {"code": "unavailable", "message": "audit log away"}}',
        ),
    )
    page.fill("#new-username", "carol")
    page.click("#new-user button")
    page.wait_for_selector("text=carol: one-time password")
    assert "audit log away" in page.locator("#status").inner_text()
    errors = [
        e for e in page.console_errors if "422 (Unprocessable" not in e and "503" not in e
    ]  # bob's, and the audit's
    assert errors == []


def test_the_review_plots_show_the_active_models_p_slip(model_server, page):
    page.goto(f"{model_server}/review.html?item=1")
    _wait_item(page)
    legend = page.locator("[data-plot=traces] .u-legend").inner_text()
    assert "anomaly score" in legend and "p_slip (m0001)" in legend
    assert page.console_errors == []


def test_a_lead_adjudicates_a_disputed_item_from_the_dashboard(live_server, queued, page, tmp_path):
    import sqlite3

    with sqlite3.connect(tmp_path / "data" / "annotations.db") as con:
        item = con.execute("SELECT id FROM items WHERE kind = 'anomaly' ORDER BY id").fetchone()[0]
        con.execute("UPDATE items SET needs_labels = 2 WHERE id = ?", [item])
    with demo_client(live_server) as api:  # a lead may act for annotators
        for who, verdict in (("ann", "slip"), ("bob", "no_slip")):
            r = api.post(
                "/api/labels", json={"annotator": who, "item_id": item, "verdict": verdict}
            )
            assert r.status_code == 201, r.text
    page.goto(f"{live_server}/dashboard.html")
    page.wait_for_selector("body[data-ready=true]")
    assert "ann says slip, bob says no slip" in page.locator("#adjudication").inner_text()
    page.click(f"#adjudication a[href*='item={item}&']")
    assert _wait_item(page) == item
    assert "adjudication" in page.locator("#what").inner_text()
    page.keyboard.press("n")
    page.keyboard.press("Enter")
    page.wait_for_url("**/dashboard.html")
    page.wait_for_selector("body[data-ready=true]")
    assert page.locator("#adjudication-empty").is_visible()
    with demo_client(live_server) as api:
        final = [
            lab
            for lab in api.get("/api/labels").json()["labels"]
            if lab["item_id"] == item and lab["role"] == "lead"
        ]
    assert [lab["verdict"] for lab in final] == ["no_slip"]
    assert page.console_errors == []


def test_every_page_says_the_database_is_damaged_and_names_prepare_restore(
    broken_page_server, page
):
    """Issue 43 item 9: start-up's quick_check found the overwritten leases page; the
    pages say so at their top, and claiming the item is a 503 the review page shows."""
    for path in ("/", "/review.html", "/dashboard.html"):
        page.goto(broken_page_server + path)
        banner = page.locator("#damage-banner")
        banner.wait_for()
        said = banner.inner_text()
        assert banner.get_attribute("role") == "alert", path
        assert "The database is damaged." in said and "prepare restore" in said, said
        assert "found by start-up" in said


def test_an_active_version_that_is_not_usable_is_said_in_red_until_a_lead_chooses(
    model_server, page, tmp_path
):
    """Issue 44 item 4: a version active from before the rule, whose verdict is not usable,
    stays active (no robot loses its safe mode) and the models page says so until a lead
    keeps it with a reason; a deployment replay through it says at its top it is not usable."""
    import sqlite3

    with sqlite3.connect(tmp_path / "data" / "annotations.db") as con:
        con.execute("UPDATE models SET metrics = json_set(metrics, '$.events.events', 3)")
    page.goto(f"{model_server}/models.html")
    warning = page.locator("#active-warning")
    warning.wait_for()
    said = warning.inner_text()
    assert "m0001 is active but not usable" in said and "stays active" in said
    assert warning.get_attribute("role") == "alert"
    page.once("dialog", lambda d: d.accept("a supervised trial on the ice"))
    page.click("#active-warning button")
    page.wait_for_selector("#active-warning", state="hidden")
    assert "a supervised trial on the ice" in page.locator("#models tbody").inner_text()
    page.goto(f"{model_server}/run.html?run=1")
    page.wait_for_selector("body[data-ready=true]")
    page.click("#deploy")
    page.wait_for_selector("body[data-deployment=shown]", timeout=120_000)
    top = page.locator("#deploy-warning")
    assert top.is_visible() and "m0001, which is not usable" in top.inner_text()
    assert page.console_errors == []
