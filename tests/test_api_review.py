"""The review API: detection job after upload, queue, labels, import/export, stats."""

import time

import pytest
from helpers import T0_NS


def _wait_jobs(client, timeout=60):
    deadline = time.time() + timeout
    while time.time() < deadline:
        jobs = client.get("/api/jobs").json()["jobs"]
        if jobs and all(j["status"] in ("done", "failed") for j in jobs):
            return jobs
        time.sleep(0.05)
    raise AssertionError(f"jobs still running: {jobs}")


def _upload(client, path):
    with open(path, "rb") as f:
        return client.post("/api/runs", params={"wait": 30}, files={"file": (path.name, f)})


def test_upload_then_detection_then_review(client, worker, make_mcap):
    run = _upload(client, make_mcap(1500)).json()["run"]
    jobs = _wait_jobs(client)
    assert [j["kind"] for j in jobs] == ["detect", "ingest"]
    assert all(j["status"] == "done" for j in jobs), jobs
    det = client.get(f"/api/runs/{run['id']}/detection").json()
    assert det["items"] and 0 <= det["effort_reduction"] <= 1 and det["params"]["tradeoff"]
    item = client.post("/api/queue/next", json={"annotator": "ann"}).json()["item"]
    assert item["run_id"] == run["id"] and "score" not in item
    r = client.post(
        "/api/labels",
        json={
            "annotator": "ann",
            "item_id": item["id"],
            "verdict": "slip",
            "legs": ["fl"],
            "client_ms": 2500,
            "idempotency_key": "x1",
        },
    )
    assert r.status_code == 201
    again = client.post(
        "/api/labels",
        json={
            "annotator": "ann",
            "item_id": item["id"],
            "verdict": "slip",
            "legs": ["fl"],
            "idempotency_key": "x1",
        },
    )
    assert again.json()["id"] == r.json()["id"]
    assert len(client.get("/api/labels").json()["labels"]) == 1
    stats = client.get("/api/stats").json()
    assert stats["per_annotator"]["ann"]["labels"] == 1
    assert stats["per_annotator"]["ann"]["median_decision_s"] is not None
    undo = client.post(f"/api/labels/{r.json()['id']}/undo", json={"annotator": "ann"})
    assert undo.status_code == 201 and client.get("/api/labels").json()["labels"] == []
    export = client.get("/api/labels/export", params={"format": "json"})
    assert export.status_code == 200 and export.json() == []


@pytest.mark.slow
def test_redetect_with_the_paper_detector(client, worker, make_mcap):
    run = _upload(client, make_mcap(800)).json()["run"]
    _wait_jobs(client)
    r = client.post(
        f"/api/runs/{run['id']}/detect", json={"detector": "paper", "contamination": 0.02}
    )
    assert r.status_code == 202
    _wait_jobs(client)
    assert client.get(f"/api/runs/{run['id']}/detection").json()["detector"] == "paper"
    bad = client.post(f"/api/runs/{run['id']}/detect", json={"detector": "magic"})
    assert bad.status_code == 422 and bad.json()["error"]["code"] == "invalid_request"


def test_import_and_bad_requests(client, make_mcap, worker):
    run = _upload(client, make_mcap(500)).json()["run"]
    _wait_jobs(client)
    csv = f"run_id,start_ns,end_ns,verdict\n{run['id']},{T0_NS},{T0_NS + 10**9},slip\n"
    done = client.post("/api/labels/import", content=csv)
    assert done.status_code == 200 and (done.json()["rows"], done.json()["imported"]) == (1, 1)
    assert done.json()["job"]["kind"] == "import_labels"
    bad = client.post("/api/labels/import", content="a,b\n1,2\n")
    assert bad.status_code == 422 and "lacks the columns" in bad.json()["error"]["message"]
    r = client.post("/api/labels", json={"annotator": "ann", "verdict": "slip", "item_id": 9999})
    assert r.status_code == 404
    r = client.post("/api/labels", json={"annotator": "", "verdict": "slip", "item_id": 1})
    assert r.status_code == 422
    r = client.post("/api/queue/next", json={"annotator": "ann", "order": "best"})
    assert r.status_code == 422
    assert client.get("/api/labels/export", params={"format": "xls"}).status_code == 422
    assert client.get("/api/runs/999/detection").status_code == 404
    assert client.get("/api/adjudication").json() == {"items": []}


@pytest.mark.slow
def test_a_large_import_is_a_job_and_the_api_answers_while_it_runs(client, items_run, worker):
    """Issue 30 item 6: 900,000 rows once froze every request for 90 s. The import is a job
    in the worker, written in batches with progress; the API answers meanwhile."""
    rows = 40_000
    csv = "run_id,start_ns,end_ns,verdict,annotator\n" + "".join(
        f"{items_run},{k * 1000},{k * 1000 + 500},no_slip,imp{k % 7}\n" for k in range(rows)
    )
    r = client.post("/api/labels/import", params={"wait": 0}, content=csv)
    assert r.status_code == 202, r.text
    job = r.json()["job"]
    assert job["kind"] == "import_labels" and "rows" not in r.json()
    answered_while_running, stages = 0, set()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        state = client.get(f"/api/jobs/{job['id']}").json()
        stages.add(state["stage"])
        if state["status"] in ("done", "failed"):
            break
        if state["status"] == "running":
            assert client.get("/api/health").status_code == 200
            nxt = client.post("/api/queue/next", json={"annotator": "ann"})
            assert nxt.status_code == 200
            answered_while_running += 1
        time.sleep(0.05)
    assert state["status"] == "done", state
    assert state["result"]["rows"] == rows and state["result"]["imported"] == rows
    assert answered_while_running >= 2, stages
    assert any("labels written" in (s or "") for s in stages), stages


def test_lists_come_in_pages_with_a_cursor(client, items_run, db):
    """Issue 30 item 6: /api/labels once answered 412 MB. Lists have a limit (capped) and a
    keyset cursor, ``next``, None on the last page."""
    from prepare.review import LabelIn, submit

    for k in range(5):
        submit(db, LabelIn("no_slip", item_id=1), annotator=f"a{k}", role="import")
    seen, after = [], None
    while True:
        page = client.get("/api/labels", params={"limit": 2, **({"after": after} if after else {})})
        body = page.json()
        seen += [lab["annotator"] for lab in body["labels"]]
        after = body["next"]
        if after is None:
            break
    assert sorted(seen) == [f"a{k}" for k in range(5)] and len(seen) == 5
    assert client.get("/api/labels", params={"limit": 5001}).status_code == 422
    jobs = client.get("/api/jobs", params={"limit": 1}).json()
    assert "next" in jobs and client.get("/api/jobs", params={"limit": 501}).status_code == 422
    runs = client.get("/api/runs", params={"limit": 1}).json()
    assert len(runs["runs"]) == 1 and runs["next"] == runs["runs"][0]["id"]
    assert client.get("/api/runs", params={"after": runs["next"]}).json() == {
        "runs": [],
        "next": None,
    }
