"""Schemathesis over the OpenAPI schema: every route, authenticated as an admin, with
generated inputs; nothing may answer 5xx."""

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


@pytest.mark.slow
@schema.parametrize()
@hsettings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
def test_no_route_answers_5xx(case):
    response = case.call(headers={"Authorization": f"Bearer {TOKEN}"})
    # the fuzzer may disable, demote or revoke its own admin: undo that for the next call
    db = connect(SETTINGS)
    db.execute(
        "UPDATE users SET disabled = 0, role = 'admin', must_change = 0 WHERE "
        "username = 'test-admin'"
    )
    db.execute("UPDATE api_tokens SET revoked_at = NULL")
    db.close()
    assert response.status_code < 500, (case.method, case.formatted_path, response.text[:300])
    if case.formatted_path not in ("/api/auth/login", "/api/auth/password"):  # wrong password
        assert response.status_code != 401, (
            "the fuzzing must run authenticated",
            case.method,
            case.formatted_path,
        )


def test_the_fuzzer_reaches_every_http_route():
    """Every FastAPI route of /api is an operation of the schema the fuzzer walks, unless it
    is deliberately left out of the OpenAPI (none is today)."""
    from fastapi.routing import APIRoute

    ops = {(r.ok().method.upper(), r.ok().path) for r in schema.get_all_operations()}
    api = [r for r in APP.routes if isinstance(r, APIRoute) and r.path.startswith("/api/")]
    served = {(m, r.path) for r in api if r.include_in_schema for m in r.methods - {"HEAD"}}
    assert served - ops == set()
    assert all(r.include_in_schema for r in api)
    assert len(ops) >= 40
