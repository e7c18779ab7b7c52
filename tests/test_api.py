"""The HTTP API: uploads go through the worker; every failure has one JSON error shape."""

import json
import time

import pytest
from helpers import REALDATA

from prepare.robot import JOINTS
from prepare.settings import Settings


def _upload(client, path, **params):
    with open(path, "rb") as f:
        return client.post(
            "/api/runs", params=params, files={"file": (path.name, f)}, data={"site": "cave-1"}
        )


def _error(response, status, code):
    assert response.status_code == status, response.text
    body = response.json()
    assert set(body) == {"error"} and set(body["error"]) == {"code", "message", "detail"}
    assert body["error"]["code"] == code
    return body["error"]["message"]


def _uploads_empty(settings: Settings) -> bool:
    folder = settings.data_dir / "uploads"
    return not folder.exists() or not any(folder.iterdir())


def test_upload_is_ingested_by_the_worker(client, worker, make_mcap, settings):
    r = _upload(client, make_mcap(200), wait=30)
    assert r.status_code == 201, r.text
    run = r.json()["run"]
    assert run["samples"] == 200 and run["site"] == "cave-1" and len(run["signals_present"]) == 36
    assert r.json()["job"]["status"] == "done" and r.json()["job"]["progress"] == 1
    assert client.get(f"/api/runs/{run['id']}").json()["sha256"] == run["sha256"]
    assert [x["id"] for x in client.get("/api/runs").json()["runs"]] == [run["id"]]
    assert _uploads_empty(settings)


def test_without_wait_the_job_is_returned_and_progresses(client, worker, make_mcap):
    r = _upload(client, make_mcap(200))
    assert r.status_code == 202
    job = r.json()["job"]
    assert job["kind"] == "ingest" and "path" not in job["params"]
    for _ in range(200):
        job = client.get(f"/api/jobs/{job['id']}").json()
        if job["status"] == "done":
            break
        time.sleep(0.02)
    assert job["status"] == "done" and job["result"]["run_id"] >= 1
    assert job["id"] in [j["id"] for j in client.get("/api/jobs").json()["jobs"]]


def test_same_upload_twice_answers_the_existing_run(client, worker, make_mcap):
    path = make_mcap(100)
    first = _upload(client, path, wait=30)
    second = _upload(client, path, wait=30)
    assert (first.status_code, second.status_code) == (201, 200)
    assert second.json()["existing"] is True
    assert first.json()["run"]["id"] == second.json()["run"]["id"]


def test_not_a_log_is_415_and_leaves_no_file(client, settings, tmp_path):
    path = tmp_path / "photo.jpg"
    path.write_bytes(b"\xff\xd8\xff\xe0" + bytes(100))
    message = _error(_upload(client, path), 415, "unsupported_format")
    assert "photo.jpg" in message and "expected MCAP" in message
    assert _uploads_empty(settings)


def test_no_joint_states_is_422_with_the_channels(client, worker, settings):
    r = _upload(client, REALDATA / "mcap/rosbag2/talker/talker.mcap", wait=30)
    assert "/rosout" in _error(r, 422, "no_joint_states")
    assert client.get("/api/runs").json()["runs"] == [] and _uploads_empty(settings)


def test_over_the_cap_is_413(tmp_path, make_mcap):
    from helpers import local_client

    from prepare.api import create_app

    small = Settings(data_dir=tmp_path / "small", max_upload_bytes=2000)
    from helpers import token

    with local_client(create_app(small)) as c:
        c.headers["Authorization"] = f"Bearer {token(small)}"
        message = _error(_upload(c, make_mcap(300)), 413, "file_too_large")
    assert "PREPARE_MAX_UPLOAD_BYTES" in message
    assert _uploads_empty(small)


@pytest.mark.parametrize(
    "kwargs, status, code",
    [
        ({"data": {"site": "x"}}, 400, "bad_upload"),  # not multipart at all
        ({"files": {"other": ("a.mcap", b"x")}}, 400, "bad_upload"),  # no 'file' part
    ],
)
def test_malformed_uploads_are_400(client, kwargs, status, code):
    assert "file" in _error(client.post("/api/runs", **kwargs), status, code)


def test_a_bad_joint_map_field_is_400(client, make_mcap, settings):
    with open(make_mcap(10), "rb") as f:
        r = client.post(
            "/api/runs", files={"file": ("a.mcap", f)}, data={"joint_map": '{"a": "elbow"}'}
        )
    assert "'elbow' is not a Spot joint" in _error(r, 400, "bad_upload")
    assert _uploads_empty(settings)


def test_joint_map_field_maps_names(client, worker, make_mcap):
    names = [f"j{i}" for i in range(12)]
    joint_map = json.dumps({f"j{i}": joint for i, joint in enumerate(JOINTS)})
    with open(make_mcap(50, names=names), "rb") as f:
        r = client.post(
            "/api/runs",
            params={"wait": 30},
            files={"file": ("a.mcap", f)},
            data={"joint_map": joint_map, "robot": "boston_dynamics_spot"},
        )
    assert r.status_code == 201, r.text
    present = r.json()["run"]["signals_present"]  # every Spot joint, found by its mapped name
    assert {signal.split(".")[0] for signal in present} == set(JOINTS), present


def test_unknown_ids_are_404_in_the_error_shape(client):
    _error(client.get("/api/runs/999"), 404, "not_found")
    _error(client.get("/api/jobs/999"), 404, "not_found")
    _error(client.get("/api/nothing-here"), 404, "not_found")


def test_validation_errors_use_the_same_shape(client):
    assert "run_id" in _error(client.get("/api/runs/abc"), 422, "invalid_request")


def test_signals_for_plots(client, worker, make_mcap):
    run = _upload(client, make_mcap(500), wait=30).json()["run"]
    r = client.get(
        f"/api/runs/{run['id']}/signals",
        params={"names": "fl_hx.position,hr_kn.effort", "max_points": 50},
    )
    body = r.json()
    assert set(body["signals"]) == {"fl_hx.position", "hr_kn.effort"}
    assert len(body["t_ns"]) <= 50 and len(body["signals"]["fl_hx.position"]) == len(body["t_ns"])
    _error(
        client.get(f"/api/runs/{run['id']}/signals", params={"names": "nope"}), 400, "bad_request"
    )


def test_cancel_a_queued_job(client, make_mcap):
    job = _upload(client, make_mcap(20)).json()["job"]  # no worker: stays queued
    assert client.post(f"/api/jobs/{job['id']}/cancel").json()["status"] == "cancelled"


def test_health_and_frontend_shell(client):
    assert client.get("/api/health").json()["status"] == "ok"
    page = client.get("/")
    assert page.status_code == 200 and "PrePARE Annotator" in page.text
