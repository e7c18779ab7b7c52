"""The run page: a deployment replay through the active model, and the slip-risk map."""

from browser_helpers import until


def test_the_runs_page_is_a_work_list(model_server, page):
    page.set_viewport_size({"width": 1400, "height": 900})
    page.goto(model_server)
    page.wait_for_selector("body[data-ready=true]")
    heads = page.locator("#runs thead th").all_inner_texts()
    for h in ("items", "reviewed (team)", "left (team)", "slips", "effort reduction", "detection"):
        assert h in heads, heads
    row = dict(zip(heads, page.locator("#runs tbody tr").first.locator("td").all_inner_texts()))
    # left: what the queue will serve this user from the run, audits included
    assert int(row["items"]) > 0
    assert int(row["left (team)"]) >= 0
    reviewed, audits = row["reviewed (team)"].split("\n")
    assert int(reviewed) <= int(row["items"]) and audits.startswith("audits ")
    assert int(row["slips"]) > 0 and row["effort reduction"].endswith("%")
    assert row["detection"].startswith("done") and row["model"] == "m0001, up to date"
    # one primary action, the links each with its own name, the table inside its card
    lefts = [
        int(v)
        for v in page.locator("#runs tbody tr").evaluate_all(
            "rows => rows.map(r => r.querySelector('[data-yours]').dataset.yours)"
        )
    ]
    primary = page.locator("#review-all").inner_text()
    assert primary == (
        f"Review {sum(lefts)} item{'s' if sum(lefts) > 1 else ''}"
        if sum(lefts)
        else "Nothing left to review"
    ), primary
    links = page.locator("#runs tbody tr").first.locator("td.links a").all_inner_texts()
    assert links[1:] == ["signals and 3D", "deployment and risk map"], links
    names = (
        page.locator("#runs tbody tr")
        .first.locator("td.links a")
        .evaluate_all("links => links.map(a => a.getAttribute('aria-label'))")
    )
    run_id = page.locator("#runs tbody tr").first.get_attribute("data-run-id")
    assert all(n and f"run {run_id}," in n for n in names), names  # says which run it opens
    assert page.locator("#runs tbody tr").first.locator("td").nth(1).locator("a").count() == 0
    fits = page.evaluate(
        "(() => { const t = document.querySelector('#runs'), c = t.closest('section');"
        " return t.getBoundingClientRect().right <= c.getBoundingClientRect().right + 1; })()"
    )
    assert fits
    page.click("#runs tbody tr a[data-review]")  # the queue of this run
    page.wait_for_selector("body[data-ready=true]")
    assert "queue_run=1" in page.url
    assert page.console_errors == []


def test_run_page_shows_a_deployment_replay_and_the_risk_map(model_server, page):
    page.set_viewport_size({"width": 1400, "height": 900})
    page.goto(model_server)
    page.click("#runs tbody tr a[data-deployment]")  # the run page, by its own link
    page.wait_for_selector("body[data-ready=true]")
    assert "run 1" in page.locator("#what").inner_text()
    assert page.locator("#risk-none").is_visible()
    # no map yet: its sentence and nothing else (an inline style once showed a broken image)
    assert page.locator("#risk").is_hidden()
    assert "safe-gait spells in pink" in page.locator("#risk").get_attribute("alt")  # as drawn
    summary = page.locator("#summary").inner_text()  # the detection in force, and its cue
    assert "stance" in summary and "vertical from odometry, reference odometry twist" in summary
    assert "contact point" in summary and "noise floor" in summary
    assert "m/s, items centred on the cue's peaks" in summary  # the operating point, a speed
    assert page.locator("#deploy-model").input_value() == "m0001"  # the active one first
    page.click("#deploy")
    page.wait_for_selector("body[data-deployment=shown]", timeout=60_000)
    counts = page.locator("#counts").inner_text()
    assert "model m0001" in counts and "confirmed slips began in safe mode" in counts
    assert "the card's recommendation" in counts and "calibrated p_slip" in counts
    # a lead keeps the flagged ticks here (the review page never shows them)
    assert page.locator("#score canvas").count() >= 1
    assert int(page.locator("#score").get_attribute("data-flagged")) > 0
    until(page, "document.querySelector('#timeline').naturalWidth > 0")
    until(page, "document.querySelector('#risk').naturalWidth > 0")
    assert page.locator("#risk").is_visible() and not page.locator("#risk-none").is_visible()
    svg = page.request.get(f"{model_server}/api/runs/1/deployment.svg").text()
    assert svg.count('class="slip"') > 5 and 'class="safe"' in svg
    # the map fits its card, and reads: metres on both axes, a colour bar, the path, slips,
    # the safe-gait spells
    card = page.locator("#risk").locator("xpath=..").bounding_box()
    shown = page.locator("#risk").bounding_box()
    assert shown["x"] + shown["width"] <= card["x"] + card["width"] and card["width"] <= 1400
    risk = page.request.get(f"{model_server}/api/runs/1/risk-map?format=svg").text()
    assert 'data-axis="x"' in risk and "x [m]" in risk and "y [m]" in risk
    assert risk.count("data-bar=") == 20 and "p_slip" in risk
    assert "data-path=" in risk and risk.count("data-slip=") > 5 and "data-safe=" in risk
    assert page.console_errors == []
