"""The run page: a deployment replay through the active model, and the slip-risk map."""

from browser_helpers import until


def test_run_page_shows_a_deployment_replay_and_the_risk_map(model_server, page):
    page.goto(model_server)
    page.click("#runs tbody tr a")  # the file name links to the run page
    page.wait_for_selector("body[data-ready=true]")
    assert "run 1" in page.locator("#what").inner_text()
    assert page.locator("#risk-none").is_visible()
    summary = page.locator("#summary").inner_text()  # the detection in force, and its cue
    assert "stance" in summary and "vertical from odometry, reference odometry twist" in summary
    assert page.locator("#deploy-model").input_value() == "m0001"  # the active one first
    page.click("#deploy")
    page.wait_for_selector("body[data-deployment=shown]", timeout=60_000)
    counts = page.locator("#counts").inner_text()
    assert "model m0001" in counts and "confirmed slips began in safe mode" in counts
    until(page, "document.querySelector('#timeline').naturalWidth > 0")
    until(page, "document.querySelector('#risk').naturalWidth > 0")
    assert page.locator("#risk").is_visible() and not page.locator("#risk-none").is_visible()
    svg = page.request.get(f"{model_server}/api/runs/1/deployment.svg").text()
    assert svg.count('class="slip"') > 5 and 'class="safe"' in svg
    assert page.console_errors == []
