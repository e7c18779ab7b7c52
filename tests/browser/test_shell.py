"""The app shell in a real browser: upload a log, watch it ingest, see the run."""

from helpers import REALDATA


def test_upload_shows_progress_and_the_new_run(live_server, page, tmp_path):
    from prepare.simulate import simulate

    page.goto(live_server)
    page.wait_for_selector("#runs-empty:not([hidden])")
    assert "demo (lead)" in page.locator("#whoami").inner_text()
    log = simulate(minutes=0.3, seed=3, out_dir=tmp_path, jobs=1)  # a simulated walk
    page.set_input_files("#upload-file", str(log.mcap))
    page.fill("#upload-site", "<b>wells</b>")
    page.click("button[type=submit]")
    page.wait_for_selector("text=Ingested as run 1", timeout=30_000)
    row = page.locator("#runs tbody tr")
    assert row.count() == 1
    assert "<b>wells</b>" in row.inner_text()  # shown as text, never as markup
    assert page.locator("#runs b").count() == 0
    assert page.locator("#upload-progress").evaluate("el => el.value") == 1
    summary = page.locator("#summary")  # after ingest and detection
    assert summary.locator("[data-key='signals present']").inner_text() == "36 of 36"
    assert summary.locator("[data-key='items queued']").inner_text().isdigit()
    assert (
        "% of frames need no look" in summary.locator("[data-key='effort reduction']").inner_text()
    )
    assert "none yet" in summary.locator("[data-key='slip model in use']").inner_text()
    assert page.console_errors == []


def test_ingest_errors_are_shown_as_the_backend_words_them(live_server, page):
    page.goto(live_server)
    page.wait_for_selector("body[data-ready=true]")  # logged in (demo, loopback)
    page.set_input_files("#upload-file", str(REALDATA / "mcap/rosbag2/talker/talker.mcap"))
    page.click("button[type=submit]")
    status = page.locator("#upload-status.error")
    status.wait_for(timeout=30_000)
    assert "no joint-state channel" in status.inner_text()
    assert "/rosout" in status.inner_text()


def test_a_log_dropped_on_the_page_is_uploaded(live_server, page, make_mcap):
    data = make_mcap(400).read_bytes()
    page.goto(live_server)
    page.wait_for_selector("body[data-ready=true]")
    transfer = page.evaluate_handle(
        "(bytes) => { const dt = new DataTransfer(); "
        "dt.items.add(new File([new Uint8Array(bytes)], 'dropped.mcap')); return dt; }",
        list(data),
    )
    page.dispatch_event("#drop", "dragover", {"dataTransfer": transfer})
    assert "over" in page.locator("#drop").get_attribute("class")
    page.dispatch_event("#drop", "drop", {"dataTransfer": transfer})
    page.wait_for_selector("text=Ingested as run 1", timeout=30_000)
    assert "dropped.mcap" in page.locator("#runs tbody tr").inner_text()
    assert page.console_errors == []


def test_the_page_says_when_the_worker_is_down(live_server, page, tmp_path):
    """What `prepare serve`'s supervisor reports (tests/test_supervisor.py kills a real
    worker) reaches the page: a worker restarting after a crash is said, with why."""
    import json

    state = tmp_path / "data" / "worker.json"
    assert json.loads(state.read_text())["state"] == "running"  # the live server's worker
    state.write_text(
        json.dumps(
            {
                "state": "restarting",
                "pid": 1,
                "restarts": 2,
                "last_exit": "killed by SIGKILL",
                "retry_in_s": 4,
                "since": "2026-12-21T00:00:00+00:00",
            }
        )
    )
    page.goto(live_server)
    page.wait_for_selector("#worker-status:not([hidden])")
    text = page.locator("#worker-status").inner_text()
    assert "killed by SIGKILL" in text and "restarting it in 4 s" in text


def test_a_newcomer_uploads_the_real_go1_trot_and_picks_the_go1(live_server, page, tmp_path):
    """Issue 41's Done-when: the Go1 CSV uploaded with the Go1 picked becomes a Go1 run with a
    handful of items, and its run page names the robot, the references and the review budget."""
    import pytest

    go1 = REALDATA / "serow_go1_cerberus2/go1.csv"
    if not go1.is_file():
        pytest.skip(f"the shared real data is not at {REALDATA}")
    page.goto(live_server)
    page.wait_for_selector("#runs-empty:not([hidden])")
    page.set_input_files("#upload-file", str(go1))
    page.select_option("#upload-robot", "unitree_go1")
    page.click("button[type=submit]")
    page.wait_for_selector("text=Ingested as run 1", timeout=60_000)
    items = page.locator("#summary [data-key='items queued']").inner_text()
    assert items.isdigit() and 1 <= int(items) <= 12, items
    page.goto(f"{live_server}/run.html?run=1")
    page.wait_for_selector("body[data-ready=true]", timeout=30_000)
    summary = page.locator("#summary").inner_text()
    assert "unitree_go1" in summary
    assert "vertical from imu, reference imu gyro" in summary, summary
    assert "contact sensors" in summary and "what it means" in summary  # its FR_Force ...
    assert "candidates wait" in summary  # the trot floods: the budget holds the rest
    page.click("#release")
    page.wait_for_selector("text=released:")
    assert page.console_errors == []
