"""The newcomer's tour: from a fresh start the demo's two runs hold 30 slips or more, the
review page labels every item with the keys alone (by the simulator's ground truth, as an
annotator would; the first slip gets a span at a cue peak in three keys), the models page
trains a model, opens the new version and gives its verdict in words, and the run page
replays it."""

from __future__ import annotations

import time

import numpy as np
import pytest
from browser_helpers import demo_client, until

pytestmark = pytest.mark.slow


def _truth(data):
    from prepare.detect import events
    from prepare.simulate import load_truth

    out = {}
    for path in sorted((data / "demo").glob("*.truth.npz")):
        t = load_truth(path)
        out[path.name.split(".")[0]] = events(np.asarray(t["stamp_ns"]), t["slip"])
    return out


def _wait_demo(api, timeout: float = 300) -> list[dict]:
    deadline = time.monotonic() + timeout
    while True:
        demo = [j for j in api.get("/api/jobs").json()["jobs"] if j["kind"] == "demo"]
        if len(demo) == 2 and all(j["status"] == "done" for j in demo):
            return api.get("/api/runs").json()["runs"]
        assert time.monotonic() < deadline, demo
        assert not [j for j in demo if j["status"] == "failed"], demo
        time.sleep(0.5)


def _review_all(page, slips_of) -> tuple[int, int]:
    """Every item of the queue labelled on the review page: S where the truth has a slip in
    the item, N elsewhere, then Enter. Returns the slip verdicts and the spans marked."""
    slips, shown, spans = 0, 0, 0
    while True:
        until(
            page,
            f"document.body.dataset.ready === 'true' && (document.body.dataset.empty "
            f"=== 'true' || Number(document.body.dataset.shown) > {shown})",
            60,
        )
        if page.evaluate("document.body.dataset.empty === 'true'"):
            return slips, spans
        shown = int(page.evaluate("Number(document.body.dataset.shown)"))
        item = page.evaluate("({...replayState.item, run: replayState.session.run_id})")
        slip = slips_of(item)
        peaks = page.evaluate("replayState.peaks.filter((p) => p.t_ns > replayState.cursor)")
        if slip and not spans and peaks:  # a span at the cue's peak: . m (two keys)
            for key in (".", "m"):
                page.keyboard.press(key)
            got = page.evaluate(
                "replayState.label.spans.list.map((s) => [s.onset, s.offset, [...s.legs]])"
            )
            (onset, offset, legs), peak = got[0], peaks[0]
            assert len(got) == 1 and legs == [peak["leg"]], (got, peak)  # the peak's foot
            # from the rise above the resting level to the fall back: around the line's part
            assert onset <= peak["from_ns"] and offset >= peak["to_ns"], (got, peak)
            assert page.evaluate("replayState.label.verdict") == "slip"
            spans += 1
        page.keyboard.press("s" if slip else "n")
        page.keyboard.press("Enter")
        slips += slip


def _labels(api) -> list[dict]:
    out, after = [], None
    while True:
        page = api.get("/api/labels", params={"limit": 5000, **({"after": after} if after else {})})
        out += page.json()["labels"]
        if (after := page.json()["next"]) is None:
            return out


def _the_emptied_queue_labels_nothing(page, api) -> None:
    """Once the queue is empty the page shows that and the way back, no stale item; a second
    Enter (or a verdict and Enter) saves nothing (it once saved a label on the last range)."""
    before = _labels(api)
    assert page.locator(".review").is_hidden()  # no stale plots, no verdict panel
    assert "The queue is empty" in page.locator("#status").inner_text()
    assert page.locator("#status a").get_attribute("href") == "/"
    for key in ("Enter", "n", "Enter", "Enter"):
        page.keyboard.press(key)
    time.sleep(1.0)  # a request the keys sent would be back by now
    after = _labels(api)
    assert [x["id"] for x in after] == [x["id"] for x in before]
    assert all(x["item_id"] is not None for x in after)  # only the page's labels: on items


def test_newcomer_tour(demo_loop_server, tmp_path, page):
    url = demo_loop_server
    with demo_client(url) as api:
        runs = _wait_demo(api)
        truth = _truth(tmp_path / "data")
        assert sum(len(ev) for ev in truth.values()) >= 30, {k: len(v) for k, v in truth.items()}
        by_run = {r["id"]: truth[r["file_name"].split(".")[0]] for r in runs}

        def slips_of(item) -> bool:
            return any(a < item["end_ns"] and b >= item["start_ns"] for a, b in by_run[item["run"]])

        page.set_viewport_size({"width": 1400, "height": 900})
        page.goto(f"{url}/review.html")
        slips, spans = _review_all(page, slips_of)
        assert slips >= 10 and spans == 1
        _the_emptied_queue_labels_nothing(page, api)
        st = api.get("/api/stats").json()["overall"]
        # items drawn for double labelling wait for a second annotator; the rest are done
        assert st["items_reviewed"] >= st["items"] * 0.7 and st["confirmed_slips"] >= 10

        page.goto(f"{url}/models.html")
        page.wait_for_selector("body[data-ready=true]")
        page.click("#train")
        # the training in view with its progress, then its version opened when it lands
        page.locator("#trainings li").first.wait_for(timeout=30_000)
        text = page.locator("#trainings li").first.inner_text()
        assert text.startswith("job ") and "%" in text, text
        page.locator("#models tbody tr").first.wait_for(timeout=600_000)
        model = api.get("/api/models").json()["models"][0]
        assert model["version"] == "m0001" and model["rows"] > 0
        until(page, "document.querySelector('#detail-title').textContent.startsWith('m0001')", 30)
        verdict = page.locator("#verdict").inner_text()  # the new version's verdict in words
        assert verdict.startswith(("Usable: ", "Not usable yet: ")), verdict
        until(page, "document.querySelectorAll('#trainings li').length === 0", 30)

        run = runs[-1]["id"]
        page.goto(f"{url}/run.html?run={run}")
        page.wait_for_selector("body[data-ready=true]")
        page.select_option("#deploy-model", model["version"])
        page.click("#deploy")
        deadline = time.monotonic() + 300
        while (r := api.get(f"/api/runs/{run}/deployment")).status_code == 404:
            assert time.monotonic() < deadline, "the deployment replay did not finish"
            time.sleep(0.5)
        replay = r.json()
        page.wait_for_selector("#deploy-progress[hidden]", state="attached", timeout=60_000)
        assert replay["model"] == model["version"] and replay["slips"] >= 1
        assert page.console_errors == []
