"""Findings of the outside probe (issue 18), each with the test that failed before its fix:
Host names and the demo log-in, websocket Origins, private labels and jobs, idempotency keys,
leases and label ranges, and the small ones. Accounts, replays and uploads: the sibling
files test_security_accounts.py and test_security_replay.py."""

import pytest
from helpers import as_user, local_client, token
from starlette.websockets import WebSocketDisconnect

from prepare import auth
from prepare.api import create_app
from prepare.errors import ConfigError
from prepare.settings import Settings

WS = "ws://127.0.0.1:8000/api/predict/stream"  # TestClient's websockets ignore base_url


# -- 1. Host allow-list and the demo log-in ---------------------------------------------


def test_a_foreign_host_gets_400_on_every_request_and_websocket(settings, db):
    app = create_app(settings)
    rebound = local_client(app, base_url="http://rebind.test:8000")  # DNS rebinding
    for path in ("/api/health", "/", "/api/auth/me"):
        r = rebound.get(path)
        assert r.status_code == 400 and r.json()["error"]["code"] == "bad_host", path
        assert "rebind.test:8000" in r.json()["error"]["message"]
    assert rebound.post("/api/auth/demo").status_code == 400
    with pytest.raises(WebSocketDisconnect) as refused:
        with rebound.websocket_connect("ws://rebind.test:8000/api/predict/stream"):
            pass
    assert refused.value.code == 1008 and "rebind.test" in refused.value.reason
    other_port = local_client(app, base_url="http://127.0.0.1:9999")
    assert other_port.get("/api/health").status_code == 400
    for name in ("127.0.0.1:8000", "localhost:8000", "[::1]:8000"):
        ok = local_client(app, base_url=f"http://{name}")
        assert ok.get("/api/health").status_code == 200, name


def test_a_non_loopback_bind_needs_the_allow_list(settings, tmp_path):
    wide = Settings(data_dir=tmp_path / "wide", host="0.0.0.0")
    with pytest.raises(ConfigError, match="PREPARE_ALLOWED_HOSTS"):
        create_app(wide)
    listed = Settings(
        data_dir=tmp_path / "wide",
        host="0.0.0.0",
        allowed_hosts="lab-host:8000, lab-host.example.org",
    )
    app = create_app(listed)
    assert local_client(app, base_url="http://lab-host:8000").get("/api/health").status_code == 200
    assert (
        local_client(app, base_url="http://lab-host.example.org:81").get("/api/health").status_code
        == 200
    )  # an entry without a port: any port
    assert local_client(app).get("/api/health").status_code == 400


def test_demo_login_only_from_this_machine_directly_by_a_loopback_name(settings, db, tmp_path):
    app = create_app(settings)
    r = local_client(app).post("/api/auth/demo")
    assert r.status_code == 200 and r.json()["user"]["role"] == "lead"
    remote = local_client(app, client=("10.0.0.7", 40000))
    assert "not on this machine" in remote.post("/api/auth/demo").json()["error"]["message"]
    for header in (
        {"X-Forwarded-For": "10.0.0.7"},
        {"Forwarded": "for=10.0.0.7"},
        {"X-Forwarded-Host": "lab-host"},
        {"X-Forwarded-Proto": "https"},
        {"X-Real-IP": "10.0.0.7"},  # nginx's own, and a proxy's Via: the probe got a lead
        {"Via": "1.1 nginx"},
        {"CF-Connecting-IP": "10.0.0.7"},
        {"True-Client-IP": "10.0.0.7"},
        {"X-Client-IP": "10.0.0.7"},  # the probe's: each gave a lead before
        {"X-Cluster-Client-IP": "10.0.0.7"},
        {"Client-IP": "10.0.0.7"},
        {"Fastly-Client-IP": "10.0.0.7"},
        {"X-Anything-IP": "10.0.0.7"},  # any name ending in -IP
    ):
        r = local_client(app).post("/api/auth/demo", headers=header)
        assert r.status_code == 403 and "proxy" in r.json()["error"]["message"], header
    # through a proxy that adds no forwarding header the browser's page still says where it
    # is: an Origin or Referer that is not this server on loopback refuses the demo lead
    for header in (
        {"Origin": "https://lab.example.org"},
        {"Referer": "https://lab.example.org/review.html"},
        {"Origin": "http://127.0.0.1:9999"},  # another port: another server
        {"Origin": "https://127.0.0.1:8000"},  # another scheme
        {"Origin": "http://127.0.0.1:8000", "Referer": "http://lab:8000/"},  # each checked
        {"Origin": "null"},
    ):
        r = local_client(app).post("/api/auth/demo", headers=header)
        assert r.status_code == 403 and "another page" in r.json()["error"]["message"], header
    for header in (
        {"Origin": "http://127.0.0.1:8000"},
        {"Origin": "http://localhost:8000", "Referer": "http://127.0.0.1:8000/review.html"},
    ):
        assert local_client(app).post("/api/auth/demo", headers=header).status_code == 200
    named = create_app(Settings(data_dir=tmp_path / "named", allowed_hosts="lab-host:8000"))
    r = local_client(named, base_url="http://lab-host:8000").post("/api/auth/demo")
    assert r.status_code == 403 and "'lab-host'" in r.json()["error"]["message"]
    off = create_app(Settings(data_dir=tmp_path / "off", demo_login=False))
    assert local_client(off).post("/api/auth/demo").status_code == 403


def test_demo_sessions_and_tokens_end_with_the_process(settings, db):
    browser = local_client(create_app(settings))
    csrf = browser.post("/api/auth/demo").json()["csrf"]
    assert browser.get("/api/runs").status_code == 200
    r = browser.post("/api/auth/tokens", json={"name": "keep"}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 403 and "demo" in r.json()["error"]["message"]
    # a token made before this rule existed
    _, old_token = auth.new_token(db, auth.demo_user(db)["id"], "old")
    cookie = browser.cookies.get("prepare_session")
    restarted = create_app(Settings(data_dir=settings.data_dir, demo_login=False))
    again = local_client(restarted, cookies={"prepare_session": cookie})
    assert again.get("/api/runs").status_code == 401
    robot = local_client(restarted, headers={"Authorization": f"Bearer {old_token}"})
    assert robot.get("/api/runs").status_code == 401


# -- 12. websockets with a cookie need an allowed Origin ---------------------------------


@pytest.mark.slow
def test_a_cookie_websocket_needs_an_allowed_origin(settings, db):
    app = create_app(settings)
    browser = local_client(app)
    browser.post("/api/auth/demo")
    for origin in (None, "http://127.0.0.1:8001", "http://evil.test"):
        headers = {} if origin is None else {"Origin": origin}
        with pytest.raises(WebSocketDisconnect) as refused:
            with browser.websocket_connect(WS, headers=headers):
                pass
        assert refused.value.code == 1008 and "Origin" in refused.value.reason, origin
    with browser.websocket_connect(WS, headers={"Origin": "http://127.0.0.1:8000"}) as ws:
        assert ws.receive_json()["fatal"]  # past the guard: the route says no model
    bridge = local_client(app, headers={"Authorization": f"Bearer {token(settings, 'lead')}"})
    with bridge.websocket_connect(WS) as ws:  # no Origin, no cookie
        assert ws.receive_json()["fatal"]


# -- 3. labels and jobs are private between annotators -----------------------------------


@pytest.mark.slow
def test_an_annotator_sees_only_their_own_labels_and_jobs(settings, db, items_run):
    from prepare import jobs

    ann1, ann2 = as_user(settings, "annotator", "ann1"), as_user(settings, "annotator", "ann2")
    lead = as_user(settings, "lead", "boss")
    body = {"item_id": 1}
    assert ann1.post("/api/labels", json=body | {"verdict": "no_slip"}).status_code == 201
    assert (
        ann2.post(
            "/api/labels", json=body | {"verdict": "slip", "comment": "ann2's secret"}
        ).status_code
        == 201
    )
    for query in ("?annotator=ann2", "", f"?run_id={items_run}"):
        seen = ann1.get(f"/api/labels{query}").json()["labels"]
        assert {e["annotator"] for e in seen} == {"ann1"}, query
    assert {e["annotator"] for e in lead.get("/api/labels").json()["labels"]} == {"ann1", "ann2"}
    assert lead.get("/api/labels?annotator=ann2").json()["labels"][0]["comment"] == "ann2's secret"
    theirs = jobs.enqueue(db, jobs.DetectParams(run_id=items_run), created_by="boss")
    system = jobs.enqueue(db, jobs.DemoParams(minutes=1, seed=0))
    listed = ann1.get("/api/jobs").json()["jobs"]
    assert [j["id"] for j in listed] == [system] and "params" not in listed[0]
    assert ann1.get(f"/api/jobs/{theirs}").status_code == 404
    assert "params" not in ann1.get(f"/api/jobs/{system}").json()
    assert {j["id"] for j in lead.get("/api/jobs").json()["jobs"]} == {theirs, system}
    assert lead.get(f"/api/jobs/{theirs}").json()["params"] == {"run_id": items_run}


# -- 6. idempotency keys are scoped per user ---------------------------------------------


@pytest.mark.slow
def test_the_same_idempotency_key_of_two_users_gives_two_labels(settings, db, items_run):
    ann1, ann2 = as_user(settings, "annotator", "ann1"), as_user(settings, "annotator", "ann2")
    body = {"item_id": 1, "idempotency_key": "k-1"}
    e2 = ann2.post("/api/labels", json=body | {"verdict": "slip"}).json()
    e1 = ann1.post("/api/labels", json=body | {"verdict": "no_slip"}).json()
    assert e1["id"] != e2["id"] and e1["annotator"] == "ann1" and e1["verdict"] == "no_slip"
    assert e1["idempotency_key"] == "k-1"
    again = ann1.post("/api/labels", json=body | {"verdict": "no_slip"}).json()
    assert again["id"] == e1["id"]  # a retry of ann1's own still joins
    u2 = ann2.post(f"/api/labels/{e2['id']}/undo", json={"idempotency_key": "u"}).json()
    u1 = ann1.post(f"/api/labels/{e1['id']}/undo", json={"idempotency_key": "u"}).json()
    assert u1["id"] != u2["id"] and u1["undoes"] == e1["id"]


# -- 10. leases and label ranges ---------------------------------------------------------


@pytest.mark.slow
def test_a_leased_item_needs_its_lease_and_free_ranges_need_a_lead(settings, db, items_run):
    ann1, ann2 = as_user(settings, "annotator", "ann1"), as_user(settings, "annotator", "ann2")
    lead = as_user(settings, "lead", "boss")
    held = ann1.post("/api/queue/next", json={}).json()["item"]["id"]
    taken = ann2.post("/api/labels", json={"item_id": held, "verdict": "slip"})
    assert taken.status_code == 409 and "leased to ann1" in taken.json()["error"]["message"]
    free = ann2.post(
        "/api/labels",
        json={
            "free_range": True,
            "run_id": items_run,
            "start_ns": 5 * 10**9,
            "end_ns": 35 * 10**9,
            "verdict": "slip",
        },
    )
    assert free.status_code == 403 and "free range" in free.json()["error"]["message"]
    unsaid = {"run_id": items_run, "start_ns": 5 * 10**9, "end_ns": 6 * 10**9, "verdict": "slip"}
    refused = lead.post("/api/labels", json=unsaid)  # a range with no word that it is one
    assert refused.status_code == 422 and "free_range" in refused.json()["error"]["message"]
    assert (
        lead.post(
            "/api/labels",
            json={
                "free_range": True,
                "run_id": items_run,
                "start_ns": 5 * 10**9,
                "end_ns": 6 * 10**9,
                "verdict": "no_slip",
            },
        ).status_code
        == 201
    )
    # a lead may override the lease, and the audit log says so
    over = lead.post(
        "/api/labels", json={"item_id": held, "verdict": "no_slip", "annotator": "boss"}
    )
    assert over.status_code == 201
    entry = [e for e in auth.audit_entries(db) if e["action"] == "lease override"][0]
    assert entry["actor"] == "boss" and entry["detail"]["holder"] == "ann1"
    # the holder labels; an undo gives the item back to them, with its lease
    mine = ann1.post("/api/labels", json={"item_id": held, "verdict": "no_slip"}).json()
    assert not db.execute("SELECT 1 FROM leases WHERE item_id = ?", [held]).fetchone()
    ann1.post(f"/api/labels/{mine['id']}/undo", json={})
    assert db.execute("SELECT annotator FROM leases WHERE item_id = ?", [held]).fetchone() == (
        "ann1",
    )
    assert ann2.post("/api/labels", json={"item_id": held, "verdict": "slip"}).status_code == 409


# -- 13. small ones ----------------------------------------------------------------------


def test_cookies_are_secure_over_tls_and_csp_connects_to_self_only(settings, db):
    app = create_app(settings)
    plain = local_client(app).post("/api/auth/demo")
    assert "secure" not in plain.headers["set-cookie"].lower()
    # https://localhost: as uvicorn reports a TLS request (or a trusted proxy's)
    tls = local_client(app, base_url="https://localhost:8000").post("/api/auth/demo")
    assert all("secure" in c.lower() for c in tls.headers.get_list("set-cookie"))
    csp = plain.headers["content-security-policy"]
    assert "connect-src 'self';" in csp and "ws:" not in csp


def test_the_upload_declares_its_body_and_training_refuses_booleans(settings, db):
    lead = as_user(settings, "lead", "boss")
    body = lead.get("/openapi.json").json()["paths"]["/api/runs"]["post"]["requestBody"]
    form = body["content"]["multipart/form-data"]["schema"]
    assert form["required"] == ["file"] and form["properties"]["file"]["format"] == "binary"
    r = lead.post("/api/train", json={"history_ms": True})
    assert r.status_code == 422 and "history_ms" in r.json()["error"]["message"]
