"""Authorization derived from the route table: every route x every role gets its status."""

import re

import pytest
from helpers import local_client, token

from prepare import auth
from prepare.api import create_app
from prepare.api.access import routes, rules
from prepare.roles import RANK

ROLES = ["anonymous", "annotator", "lead", "admin"]
PARAMS = {
    "run_id": "1",
    "job_id": "1",
    "item_id": "1",
    "event_id": "1",
    "session_id": "x",
    "version": "m0001",
    "fmt": "onnx",
    "experiment_id": "1",
    "site": "s",
    "token_id": "999",
    "user_id": "1",
}


@pytest.fixture
def clients(settings, db):
    app = create_app(settings)
    out = {}
    for role in ROLES:
        c = local_client(app)
        if role != "anonymous":
            c.headers["Authorization"] = f"Bearer {token(settings, role)}"
        out[role] = c
    return out


def test_every_route_declares_exactly_one_rule(settings):
    app = create_app(settings)
    served, table = set(routes(app)), rules(app)
    assert served - set(table) == set(), "routes without an access rule"
    assert set(table) - served == set(), "rules for routes that do not exist"
    spec = app.openapi()  # the OpenAPI says who may call what
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            assert op["x-role"] == table[(method.upper(), path)], (method, path)
            assert op["description"].endswith(("role or higher.", "Anyone may call it."))


def test_a_route_without_a_rule_is_refused_and_two_rules_are_a_bug(settings):
    from fastapi import Depends

    from prepare.api.deps import ADMIN, AccessRule, Lead

    app = create_app(settings)

    @app.get("/api/forgot")
    def forgot() -> dict:
        return {"reached": True}

    app.router.routes.insert(0, app.router.routes.pop())  # before the static files' mount
    c = local_client(app)
    c.headers["Authorization"] = f"Bearer {token(settings, 'admin')}"
    r = c.get("/api/forgot")
    assert r.status_code == 403 and "has no access rule" in r.json()["error"]["message"]
    assert ("GET", "/api/forgot") not in rules(app)

    @app.get("/api/both", dependencies=[ADMIN])
    def both(user: Lead) -> dict:
        return {}

    with pytest.raises(ValueError, match="declares the access rules"):
        rules(app)
    with pytest.raises(ValueError, match="access rule 'leader'"):
        Depends(AccessRule("leader"))


@pytest.mark.slow
def test_each_route_answers_each_role_as_its_rule_says(clients, settings):
    checked, app = 0, create_app(settings)
    table = rules(app)
    for method, path in routes(app):
        if method == "WS":
            continue
        url = re.sub(r"\{(\w+)\}", lambda m: PARAMS[m.group(1)], path)
        rule = table[(method, path)]
        for role in ROLES:
            clients[role].cookies.clear()  # log-in routes set cookies; each call stands alone
            r = clients[role].request(method, url, json={} if method != "GET" else None)
            if rule == "public":
                want_denied = None
            elif role == "anonymous":
                want_denied = 401
            elif RANK[role] < RANK[rule]:
                want_denied = 403
            else:
                want_denied = None
            if want_denied:
                assert r.status_code == want_denied, (method, path, role, r.text)
            else:
                assert r.status_code not in (401, 403), (method, path, role, r.text)
            assert r.status_code < 500, (method, path, role, r.text)
            checked += 1
    assert checked > 200


@pytest.mark.slow
def test_websockets_need_a_user(clients):
    from starlette.websockets import WebSocketDisconnect

    for url in ("/api/predict/stream", "/api/replay/sessions/x/cursor"):
        with pytest.raises(WebSocketDisconnect) as exc:
            with clients["anonymous"].websocket_connect("ws://127.0.0.1:8000" + url) as ws:
                ws.receive_json()
        assert exc.value.code == 1008
    with pytest.raises(WebSocketDisconnect) as exc:  # the robot bridge needs a lead
        with clients["annotator"].websocket_connect("ws://127.0.0.1:8000/api/predict/stream") as ws:
            ws.receive_json()
    assert exc.value.code == 1008


@pytest.mark.slow
def test_cookie_sessions_need_the_csrf_token_and_a_changed_one_time_password(settings, db):
    user, once = auth.create_user(db, "ann", "annotator")
    c = local_client(create_app(settings))
    assert (
        c.post("/api/auth/login", json={"username": "ann", "password": "wrong" * 3}).status_code
        == 401
    )
    r = c.post("/api/auth/login", json={"username": "ann", "password": once})
    assert r.status_code == 200 and r.json()["user"]["must_change"]
    cookie = r.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie.replace("Strict", "strict")
    csrf = r.json()["csrf"]
    assert c.get("/api/runs").json()["error"]["message"].startswith("change your one-time")
    assert (
        c.post("/api/auth/password", json={"old": once, "new": "a-new-password"}).status_code == 403
    )  # no CSRF header
    assert (
        c.post(
            "/api/auth/password",
            json={"old": once, "new": "a-new-password"},
            headers={"X-CSRF-Token": csrf},
        ).status_code
        == 200
    )
    assert c.get("/api/runs").status_code == 200
    body = {"run_id": 1, "start_ns": 0, "end_ns": 10, "verdict": "no_slip"}
    assert c.post("/api/labels", json=body).status_code == 403
    assert c.post("/api/labels", json=body, headers={"X-CSRF-Token": "forged"}).status_code == 403
    assert c.get("/api/auth/me").json()["user"]["username"] == "ann"
    c.post("/api/auth/logout", headers={"X-CSRF-Token": csrf})
    assert c.get("/api/auth/me").json() == {"user": None}
    assert c.get("/api/runs").status_code == 401


@pytest.mark.slow
def test_tokens_revoke_and_annotators_act_as_themselves(settings, db, client, labelled_free):
    ann = local_client(create_app(settings))
    t = token(settings, "annotator", "carol")
    ann.headers["Authorization"] = f"Bearer {t}"
    made = ann.post("/api/auth/tokens", json={"name": "robot"}).json()
    assert made["token"].startswith("pp_")
    body = {"item_id": labelled_free, "verdict": "no_slip", "annotator": "mallory"}
    ev = ann.post("/api/labels", json=body).json()
    assert ev["annotator"] == "carol"  # not who the body claims
    assert client.post("/api/labels", json=body).json()["annotator"] == "mallory"  # a lead may
    own = ann.get("/api/stats?annotator=mallory").json()  # asks for another's: gets own
    assert own["annotator"] == "carol" and own["own"]["labels"] == 1 and "per_run" not in own
    ann.delete(f"/api/auth/tokens/{made['id']}")
    robot = local_client(create_app(settings))
    robot.headers["Authorization"] = f"Bearer {made['token']}"
    assert robot.get("/api/runs").status_code == 401
    admin = local_client(create_app(settings))
    admin.headers["Authorization"] = f"Bearer {token(settings, 'admin')}"
    actions = [e["action"] for e in admin.get("/api/audit").json()["entries"]]
    assert "label" in actions and "token revoked" in actions and "token created" in actions


@pytest.fixture
def labelled_free(db, items_run):
    """The id of a review item of a bare run (annotators label items only)."""
    return db.execute("SELECT MIN(id) FROM items WHERE run_id = ?", [items_run]).fetchone()[0]


@pytest.mark.slow
def test_every_response_carries_the_content_security_policy(clients):
    for path in ("/", "/api/health", "/api/runs", "/api/does-not-exist"):
        r = clients["lead"].get(path)
        csp = r.headers.get("content-security-policy", "")
        assert "default-src 'self'" in csp and "object-src 'none'" in csp, (path, r.headers)
        assert r.headers["x-content-type-options"] == "nosniff"
        assert r.headers.get_list("content-security-policy") == [csp]  # added once
