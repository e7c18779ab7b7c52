"""The OpenAPI describes every response: each JSON route names its body's schema, the file
routes their media types, every route the one error shape; and models generated from
``/openapi.json`` by datamodel-code-generator read the real responses of a tour of the API."""

from __future__ import annotations

import importlib.util
import json
import re
import sys
import typing

import pytest
from helpers import as_user, local_client, token

from prepare.api import create_app

FILE_TYPES = {
    "application/json",
    "application/octet-stream",
    "application/vnd.apache.parquet",
    "application/x-mcap",
    "image/png",
    "image/svg+xml",
    "text/csv",
}
ERROR_CODES = ("400", "401", "403", "404", "409", "422")


def _operations(spec: dict):
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            yield method.upper(), path, op


def _is_file(op: dict) -> bool:
    """A download or a picture: its success body has a media type other than JSON."""
    return any(
        media != "application/json"
        for code, response in op["responses"].items()
        if code.startswith("2")
        for media in response.get("content", {})
    )


def test_every_route_declares_its_response_body(settings):
    spec = create_app(settings).openapi()
    schemas = spec["components"]["schemas"]
    for method, path, op in _operations(spec):
        ok = {code: r for code, r in op["responses"].items() if code.startswith("2")}
        assert ok, f"{method} {path} declares no success response"
        for code, response in ok.items():
            content = response.get("content") or {}
            assert content, f"{method} {path} {code} declares no body"
            for media, body in content.items():
                ref = body.get("schema", {}).get("$ref")
                if ref is None:
                    # a file download declares its media type instead of a schema
                    assert _is_file(op) and media in FILE_TYPES, (method, path, media)
                    continue
                named = schemas[ref.rsplit("/", 1)[1]]
                assert named["type"] == "object" and named["additionalProperties"] is False, ref


def test_every_route_declares_the_error_shape(settings):
    spec = create_app(settings).openapi()
    for method, path, op in _operations(spec):
        for code in ERROR_CODES:
            response = op["responses"].get(code)
            assert response, f"{method} {path} does not declare {code}"
            ref = response["content"]["application/json"]["schema"]["$ref"]
            assert ref == "#/components/schemas/ErrorBody", (method, path, code)


def test_bodies_carry_examples(settings):
    schemas = create_app(settings).openapi()["components"]["schemas"]
    for name in ("Job", "Run", "LabelEvent", "LabelBody", "ModelVersion", "ErrorBody"):
        assert schemas[name]["examples"], name


def _generated(spec: dict, tmp_path):
    from datamodel_code_generator import DataModelType, InputFileType, generate
    from datamodel_code_generator.format import Formatter

    out = tmp_path / "client_models.py"
    generate(
        json.dumps(spec),
        input_file_type=InputFileType.OpenAPI,
        output=out,
        output_model_type=DataModelType.PydanticV2BaseModel,
        formatters=[Formatter.BUILTIN],
    )
    assert "extra='forbid'" in out.read_text()  # strict: a key the spec lacks fails
    loaded = importlib.util.spec_from_file_location("client_models", out)
    module = importlib.util.module_from_spec(loaded)
    sys.modules["client_models"] = module  # pydantic resolves the models' references there
    loaded.loader.exec_module(module)
    return module


class Checker:
    """Validates each JSON answer with the generated model its operation names."""

    def __init__(self, spec: dict, models):
        self.spec, self.models, self.seen = spec, models, set()
        self.routes = [
            (method, re.compile("^" + re.sub(r"\{[^}]+\}", "[^/]+", path) + "$"), path, op)
            for method, path, op in _operations(spec)
        ]

    def __call__(self, response):
        method, url = response.request.method, response.request.url.path
        op, path = next((o, p) for m, rx, p, o in self.routes if m == method and rx.match(url))
        declared = op["responses"].get(str(response.status_code))
        assert declared, f"{method} {path} answered {response.status_code}, not declared"
        ref = declared["content"]["application/json"]["schema"]["$ref"]
        getattr(self.models, ref.rsplit("/", 1)[1]).model_validate(response.json())
        self.seen.add((method, path))
        return response.json()


def _tour(lead, ann, check, settings, db) -> None:
    """Every JSON route once at least, as a lead and as an annotator would call them."""
    from prepare.jobs import run_one
    from prepare.review import undo

    run = check(lead.get("/api/runs"))["runs"][0]["id"]
    for url in (
        "/api/health",
        "/api/auth/me",
        "/api/auth/tokens",
        "/api/users",
        "/api/audit",
        "/api/detectors",
        f"/api/runs/{run}",
        f"/api/runs/{run}/signals?max_points=50",
        f"/api/runs/{run}/detection",
        "/api/labels",
        "/api/adjudication",
        "/api/stats",
        "/api/worklist",
        "/api/jobs",
        "/api/models",
        "/api/models/active",
        "/api/experiments",
        f"/api/runs/{run}/deployments",
    ):
        check(lead.get(url))
    check(ann.get("/api/stats"))
    # every item of the labelled run has its final label: one is taken back to be reviewed
    first = db.execute("SELECT MIN(id) FROM current_labels WHERE item_id IS NOT NULL").fetchone()
    undo(db, first[0], annotator="truth")
    db.execute("DELETE FROM leases")  # the undo gave the item back to "truth"
    item = check(ann.post("/api/queue/next", json={}))["item"]
    t0 = item["start_ns"]
    check(lead.get(f"/api/runs/{run}/traces?start_ns={t0}&end_ns={t0 + 10**9}"))
    check(lead.get(f"/api/runs/{run}/foot-cues?start_ns={t0}&end_ns={t0 + 10**9}"))
    label = {"verdict": "slip", "item_id": item["id"], "legs": ["fl"], "client_ms": 900}
    event = check(ann.post("/api/labels", json=label))
    check(ann.post(f"/api/labels/{event['id']}/undo", json={}))
    check(ann.post(f"/api/items/{item['id']}/release", json={}))
    check(lead.post(f"/api/adjudication/{item['id']}", json={"verdict": "no_slip"}))
    csv = f"run_id,start_ns,end_ns,verdict\n{run},{t0},{t0 + 10**9},no_slip\n"
    check(lead.post("/api/labels/import?wait=0", content=csv))  # 202: the job (no worker)
    check(lead.post(f"/api/runs/{run}/detect", json={"contamination": 0.05}))
    check(lead.post(f"/api/runs/{run}/release"))
    check(lead.post("/api/train", json={}))
    job = check(lead.post("/api/experiments", json={"kind": "lookahead", "values": [0]}))["job"]
    check(lead.get(f"/api/jobs/{job['id']}"))
    check(lead.post(f"/api/jobs/{job['id']}/cancel"))
    deploy = check(lead.post(f"/api/runs/{run}/deployment", json={"model": "m0001"}))["job"]
    db.execute("UPDATE jobs SET status = 'cancelled' WHERE id != ?", [deploy["id"]])
    run_one(db, settings)
    check(lead.get(f"/api/runs/{run}/deployment"))
    check(lead.post("/api/models/m0001/promote"))
    session = check(lead.post("/api/replay/sessions", json={"item_id": item["id"]}))
    check(lead.get(f"/api/replay/sessions/{session['id']}"))
    check(lead.post(f"/api/replay/sessions/{session['id']}/cursor", json={"t_ns": t0}))
    check(lead.post(f"/api/replay/sessions/{session['id']}/item", json={"item_id": item["id"]}))
    check(lead.delete(f"/api/replay/sessions/{session['id']}"))


def _accounts(lead, admin, check, app) -> None:
    """The account routes: users, tokens, passwords, log-in and log-out."""
    made = check(admin.post("/api/users", json={"username": "newbie", "role": "annotator"}))
    check(admin.patch(f"/api/users/{made['user']['id']}", json={"role": "lead"}))
    new = check(admin.post("/api/auth/tokens", json={"name": "ci", "scope": "read"}))
    check(admin.delete(f"/api/auth/tokens/{new['id']}"))
    with local_client(app) as browser:
        body = {"username": "newbie", "password": made["one_time_password"]}
        csrf = check(browser.post("/api/auth/login", json=body))["csrf"]
        browser.headers["X-CSRF-Token"] = csrf
        new_pw = {"old": body["password"], "new": "a long new passphrase 7"}
        check(browser.post("/api/auth/password", json=new_pw))
        check(browser.post("/api/auth/logout"))
    with local_client(app) as browser:
        check(browser.post("/api/auth/demo"))


def _json_routes(spec: dict) -> set[tuple[str, str]]:
    """The operations with a JSON success body in a named schema (files left out)."""
    out = set()
    for method, path, op in _operations(spec):
        for code, response in op["responses"].items():
            schema = response.get("content", {}).get("application/json", {}).get("schema", {})
            if code.startswith("2") and "$ref" in schema and not _is_file(op):
                out.add((method, path))
    return out


@pytest.mark.slow
def test_models_generated_from_the_openapi_read_the_real_responses(with_model, make_mcap, tmp_path):
    settings, db = with_model
    app = create_app(settings)
    spec = app.openapi()
    check = Checker(spec, _generated(spec, tmp_path))
    lead = local_client(app, headers={"Authorization": f"Bearer {token(settings, 'lead')}"})
    admin = local_client(app, headers={"Authorization": f"Bearer {token(settings, 'admin')}"})
    with lead, admin, as_user(settings, "annotator", "ann") as ann:
        _tour(lead, ann, check, settings, db)
        _accounts(lead, admin, check, app)
        log = make_mcap(100).read_bytes()
        check(lead.post("/api/runs", files={"file": ("walk.mcap", log)}))  # 202: the job
        missing = lead.get("/api/runs/999")
        assert missing.status_code == 404
        check.models.ErrorBody.model_validate(missing.json())
    unvisited = _json_routes(spec) - check.seen
    # a rollback needs a version active before the current one: test_train_jobs.py has one
    assert unvisited == {("POST", "/api/models/rollback")}, sorted(unvisited)


# -- issue 30 item 11: the spec and the server agree ---------------------------------------


def test_a_method_a_path_has_not_gets_405_with_the_methods_it_has(settings):
    c = as_user(settings, "admin", "ada")
    for method in ("TRACE", "GET", "OPTIONS", "PUT"):  # GET fell through to a 404 before
        r = c.request(method, "/api/auth/login")
        assert r.status_code == 405 and r.headers["allow"] == "POST", (method, r.headers)
        assert r.json()["error"]["code"] == "method_not_allowed"
    # a literal path is not another route's {parameter}
    assert c.options("/api/models/rollback").headers["allow"] == "POST"


def test_integers_are_json_integers_and_64_bit(settings, db):
    c = as_user(settings, "lead", "lee")
    for bad in ("3600", True, 3600.5):
        r = c.post("/api/train", json={"history_ms": bad})
        assert r.status_code == 422, (bad, r.text)
    assert c.post("/api/labels", json={"verdict": "slip", "item_id": "1"}).status_code == 422
    assert c.post("/api/queue/next", json={"run_id": False}).status_code == 422
    far = c.get("/api/runs/99999999999999999999")
    assert far.status_code == 422 and far.json()["error"]["code"] == "invalid_request"
    assert "64-bit" in far.json()["error"]["message"]
    spec = create_app(settings).openapi()
    run_id = next(
        p for p in spec["paths"]["/api/runs/{run_id}"]["get"]["parameters"] if p["name"] == "run_id"
    )
    assert run_id["schema"]["maximum"] == 2**63 - 1


def test_json_s_integral_numbers_are_integers(settings, db):
    from prepare.api.models import TrainIn

    assert TrainIn(history_ms=3600.0).history_ms == 3600  # JSON's 3600.0 is the integer 3600


def test_an_unreadable_upload_is_a_documented_415_and_exports_say_their_type(settings, db):
    spec = create_app(settings).openapi()
    assert "415" in spec["paths"]["/api/runs"]["post"]["responses"]
    c = as_user(settings, "lead", "lee")
    r = c.post("/api/runs", files={"file": ("x.png", b"\x89PNG\r\n\x1a\n" + b"\0" * 64)})
    assert r.status_code == 415
    got = c.get("/api/labels/export", params={"format": "mcap"})
    assert got.status_code == 200 and got.headers["content-type"] == "application/x-mcap"


def test_no_schema_shows_a_bound_raw(settings):
    """pydantic writes a bound it cannot place (``ge`` on a validated type inside a union or a
    list) as a raw key, which JSON Schema ignores: schemathesis then sends what we refuse."""
    spec = json.dumps(create_app(settings).openapi())
    raw = re.findall(r'"(ge|le|gt|lt)": ', spec)
    assert raw == [], raw


def _request_models(app) -> list:
    """The pydantic model (or dataclass) of every route's JSON body."""
    from fastapi.routing import APIRoute

    out = []
    routes = list(app.routes)
    while routes:
        route = routes.pop()
        if hasattr(route, "original_router"):  # FastAPI's included router: its own routes
            prefix = route.include_context.prefix if hasattr(route, "include_context") else ""
            routes += [(prefix, r) for r in route.original_router.routes]
            continue
        prefix, route = route if isinstance(route, tuple) else ("", route)
        if isinstance(route, APIRoute) and route.body_field is not None:
            model = route.body_field.field_info.annotation
            inner = [a for a in typing.get_args(model) if a is not type(None)]
            out.append((prefix + route.path, inner[0] if inner else model))  # a body or None
    return out


def _numeric(schema: dict) -> bool:
    kinds = [schema.get("type")] + [s.get("type") for s in schema.get("anyOf", [])]
    return any(k in ("number", "integer") for k in kinds)


def test_no_numeric_body_field_takes_a_boolean(settings):
    """Every number or integer in a request body refuses true and false (Python's bool is an
    int: {"contamination": false} was once stored as 0.0), read off the schema's fields."""
    from pydantic import TypeAdapter, ValidationError

    from prepare.api import create_app

    checked = []
    for path, model in _request_models(create_app(settings)):
        adapter = TypeAdapter(model)
        for name, field in adapter.json_schema().get("properties", {}).items():
            if not _numeric(field):
                continue
            for value in (True, False):
                with pytest.raises(ValidationError) as err:
                    adapter.validate_python({name: value})
                assert any(e["loc"][:1] == (name,) for e in err.value.errors()), (path, name)
            checked.append((path, name))
    assert ("/api/runs/{run_id}/detect", "contamination") in checked
    assert ("/api/runs/{run_id}/detect", "threshold") in checked
    assert len(checked) >= 8, checked
