"""Schemathesis over the OpenAPI schema: every route, authenticated as an admin, with
generated inputs; nothing may answer 5xx."""

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings as hsettings

schemathesis = pytest.importorskip("schemathesis")

from prepare.api import create_app  # noqa: E402
from prepare.db import connect  # noqa: E402
from prepare.settings import Settings  # noqa: E402

from helpers import token  # noqa: E402

_DIR = Path(tempfile.mkdtemp(prefix="prepare-fuzz-"))
# the fuzzer calls the ASGI app under its own base URL's Host
SETTINGS = Settings(data_dir=_DIR / "data", retrain_after_labels=0,
                    allowed_hosts="localhost,127.0.0.1,testserver")
APP = create_app(SETTINGS)
TOKEN = token(SETTINGS, "admin")
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)
CALLS = {"n": 0}


@schema.parametrize()
@hsettings(max_examples=6, deadline=None, derandomize=True,
           suppress_health_check=list(HealthCheck))
def test_no_route_answers_5xx(case):
    response = case.call(headers={"Authorization": f"Bearer {TOKEN}"})
    CALLS["n"] += 1
    # the fuzzer may disable, demote or revoke its own admin: undo that for the next call
    db = connect(SETTINGS)
    db.execute("UPDATE users SET disabled = 0, role = 'admin', must_change = 0 WHERE "
               "username = 'test-admin'")
    db.execute("UPDATE api_tokens SET revoked_at = NULL")
    db.close()
    assert response.status_code < 500, (case.method, case.formatted_path, response.text[:300])
    if case.formatted_path not in ("/api/auth/login", "/api/auth/password"):   # wrong password
        assert response.status_code != 401, ("the fuzzing must run authenticated",
                                             case.method, case.formatted_path)


def test_report_calls():
    print(f"schemathesis: {CALLS['n']} generated requests over {len(list(schema.get_all_operations()))}"
          " operations, no 5xx")
    assert CALLS["n"] > 100
