"""Inputs an outside probe turned into 500s, and the demo lead behind a proxy (issue 30):
each is refused with a 4xx and a reason, and nothing is left half-written."""

from test_api import _error, _upload, _uploads_empty


def test_a_csv_field_over_the_csv_modules_limit_is_a_422_not_a_500(client, worker):
    text = "run_id,start_ns,end_ns,verdict,comment\n1,0,10,no_slip," + "x" * 140_000 + "\n"
    r = client.post("/api/labels/import", content=text.encode())
    assert r.status_code == 422 and "not a readable CSV" in r.json()["error"]["message"]
    assert client.get("/api/health").status_code == 200  # and the connection still serves


def test_a_csv_saved_by_excel_with_a_byte_order_mark_imports(client, make_mcap, worker):
    run = _upload(client, make_mcap(), wait=30).json()["run"]
    a = run["start_ns"]
    text = f"\ufeffrun_id,start_ns,end_ns,verdict\n{run['id']},{a},{a + 10**9},no_slip\n"
    r = client.post("/api/labels/import", content=text.encode("utf-8"))
    assert r.status_code == 200 and r.json()["imported"] == 1, r.json()


def test_a_joint_map_nested_past_the_parsers_depth_is_refused_and_leaves_nothing(
    client, make_mcap, settings
):
    path = make_mcap()
    with path.open("rb") as f:
        r = client.post(
            "/api/runs", files={"file": (path.name, f)}, data={"joint_map": "[" * 60000}
        )
    assert 400 <= r.status_code < 500 and "joint_map" in r.json()["error"]["message"], r.text
    assert "over the 20000" in r.json()["error"]["message"]
    deep = "[" * 3000 + "]" * 3000  # short enough to parse, past the parser's depth
    with path.open("rb") as f:
        r = client.post("/api/runs", files={"file": (path.name, f)}, data={"joint_map": deep})
    assert "nested too deep" in _error(r, 400, "bad_upload")
    assert _uploads_empty(settings)


def test_a_viewer_path_with_a_nul_is_a_400():
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    import pytest

    from prepare.api._viewer import fetch
    from prepare.errors import BadRequest

    # a loop of its own in a thread: the browser tests leave one running in this thread
    with ThreadPoolExecutor(1) as pool, pytest.raises(BadRequest, match="control character"):
        pool.submit(asyncio.run, fetch(1, "secret", "\x00", "")).result()


def test_booleans_are_not_numbers(client):
    """`client_ms: false` and `expires_days: true` were accepted as 0 and 1."""
    r = client.post("/api/labels", json={"verdict": "no_slip", "item_id": 1, "client_ms": False})
    assert r.status_code == 422 and "client_ms" in r.text, r.text
    r = client.post("/api/auth/tokens", json={"name": "t", "expires_days": True})
    assert r.status_code == 422 and "expires_days" in r.text, r.text
    r = client.post("/api/auth/tokens", json={"name": "t", "expires_days": 2})
    assert r.status_code == 201, r.text  # a whole number of days is still a number
