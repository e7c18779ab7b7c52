"""Schemathesis over the OpenAPI schema: every route, authenticated as an admin, with
generated inputs, and every one of schemathesis' response checks: no 5xx, only documented
status codes, content types and headers, bodies that match their schema, schema-violating
requests refused, schema-valid ones accepted, and a 405 with the right ``Allow`` for a method
a path has not (issue 30 item 11)."""

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck
from hypothesis import settings as hsettings

pytestmark = pytest.mark.slow  # and not collected by ./dev check (see conftest.SLOW_MODULES)

schemathesis = pytest.importorskip("schemathesis")

from helpers import token  # noqa: E402

from prepare.api import create_app  # noqa: E402
from prepare.db import connect  # noqa: E402
from prepare.settings import Settings  # noqa: E402

_DIR = Path(tempfile.mkdtemp(prefix="prepare-fuzz-"))
# the fuzzer calls the ASGI app under its own base URL's Host
SETTINGS = Settings(
    data_dir=_DIR / "data", retrain_after_labels=0, allowed_hosts="localhost,127.0.0.1,testserver"
)
APP = create_app(SETTINGS)
TOKEN = token(SETTINGS, "admin")
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


# Operations whose valid requests JSON Schema cannot tell from invalid ones: what makes them
# valid is a file's content or a relation between fields. A request the schema allows may be
# refused there with a 4xx naming the value; the other checks still run on them.
CROSS_FIELD = {
    ("POST", "/api/runs"): "the uploaded file must be a log (its bytes, not its type)",
    ("POST", "/api/labels"): "an item_id, or free_range with a run_id and start_ns < end_ns",
    ("POST", "/api/labels/import"): "the CSV's columns and rows",
    ("POST", "/api/replay/sessions"): "an item_id, or a run_id with start_ns < end_ns",
    ("POST", "/api/replay/sessions/{session_id}/item"): "as /api/replay/sessions",
    ("GET", "/api/runs/{run_id}/foot-cues"): "start_ns < end_ns, at most 10 minutes apart",
    ("GET", "/api/runs/{run_id}/signals"): "start_ns < end_ns, at most 10 minutes apart",
    ("GET", "/api/runs/{run_id}/traces"): "start_ns < end_ns, at most 10 minutes apart",
}


@pytest.mark.slow
@schema.parametrize()
@hsettings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
def test_every_route_answers_as_its_schema_says(case):
    from schemathesis.specs.openapi.checks import positive_data_acceptance

    auth = {"Authorization": f"Bearer {TOKEN}"}
    if case.operation.path in ("/api/runs", "/api/labels/import") and case.method == "POST":
        case.query = {**(case.query or {}), "wait": 0}  # no worker runs here: it would sleep
    response = case.call(headers=auth)
    # the fuzzer may disable, demote or revoke its own admin: undo that for the next call
    db = connect(SETTINGS)
    db.execute(
        "UPDATE users SET disabled = 0, role = 'admin', must_change = 0 WHERE "
        "username = 'test-admin'"
    )
    db.execute("UPDATE api_tokens SET revoked_at = NULL")
    db.close()
    assert response.status_code < 500, (case.method, case.formatted_path, response.text[:300])
    where = (case.method.upper(), case.operation.path)
    skip = [positive_data_acceptance] if where in CROSS_FIELD else []
    case.validate_response(response, headers=auth, excluded_checks=skip)
    if case.formatted_path not in ("/api/auth/login", "/api/auth/password"):  # wrong password
        assert response.status_code != 401, (
            "the fuzzing must run authenticated",
            case.method,
            case.formatted_path,
        )


def test_the_fuzzer_reaches_every_http_route():
    """Every FastAPI route of /api is an operation of the schema the fuzzer walks, unless it
    is deliberately left out of the OpenAPI: only the relay of viser's own files (any path
    of viser's client, not an API of ours)."""
    from fastapi.routing import APIRoute

    from prepare.api.access import api_routes

    ops = {(r.ok().method.upper(), r.ok().path) for r in schema.get_all_operations()}
    api = [r for r in api_routes(APP) if isinstance(r, APIRoute) and r.path.startswith("/api/")]
    served = {(m, r.path) for r in api if r.include_in_schema for m in r.methods - {"HEAD"}}
    assert len(api) >= 40  # the included routers' routes, not only the app's own
    assert served - ops == set()
    left_out = {r.path for r in api if not r.include_in_schema}
    assert left_out == {"/api/replay/sessions/{session_id}/view/{path:path}"}
    assert len(ops) >= 40
