"""Deployment replays in a table of their own: stored by the job, read by the routes, and the
replays kept as job results before the table existed survive its migration."""

from __future__ import annotations

import json
from types import SimpleNamespace

from helpers import database_at, legacy_run, local_client, token

from prepare.api import create_app
from prepare.db import apply_migrations, connect
from prepare.ingest import ingest_file
from prepare.predict import latest_deployment, list_deployments, store_deployment
from prepare.settings import REPO_ROOT


def _record(run_id: int, model: str, marker: int) -> dict:
    """A replay shaped as the job stores it; ``marker`` (its slip count) tells them apart."""
    return {
        "run_id": run_id,
        "model": model,
        "lookahead_ms": 0,
        "threshold": 0.5,
        "slips": marker,
        "slips_preceded_by_safe_mode": 0,
        "slips_in_safe_mode_by_their_end": 0,
        "safe_time_share": 0.0,
        "lead_ms": [],
        "safe_intervals": [],
        "slips_ns": [],
        "timeline": {"t_ns": [], "p_slip": []},
        "risk": None,
    }


def test_replays_stored_as_job_results_survive_the_migration(settings, tmp_path, make_mcap):
    db = database_at(settings, tmp_path, 9)
    run = SimpleNamespace(id=legacy_run(db))
    for k, (status, model) in enumerate(
        [("done", "v0001"), ("failed", "v0002"), ("done", "v0002")]
    ):
        result = json.dumps(_record(run.id, model, k)) if status == "done" else None
        db.execute(
            "INSERT INTO jobs (kind, params, status, result, created_at, finished_at) "
            "VALUES ('deploy', ?, ?, ?, '2026-01-01', '2026-01-02')",
            [json.dumps({"run_id": run.id, "model": model}), status, result],
        )
    assert 10 in apply_migrations(db, REPO_ROOT / "schema")
    kept = list_deployments(db, run.id)
    assert [r["model"] for r in kept] == ["v0002", "v0001"]  # newest first; the failed one not
    assert latest_deployment(db, run.id)["slips"] == 2
    assert latest_deployment(db, run.id, "v0001")["slips"] == 0
    db.close()


def test_the_routes_read_the_table(settings, make_mcap):
    db = connect(settings, migrate=True)
    run = ingest_file(db, settings, make_mcap(200)).run
    first = store_deployment(db, _record(run.id, "v0001", 1))
    store_deployment(db, _record(run.id, "v0002", 2))
    db.close()
    client = local_client(
        create_app(settings), headers={"Authorization": f"Bearer {token(settings, 'lead')}"}
    )
    listed = client.get(f"/api/runs/{run.id}/deployments").json()["deployments"]
    assert [d["model"] for d in listed] == ["v0002", "v0001"] and listed[1]["id"] == first
    assert client.get(f"/api/runs/{run.id}/deployment").json()["slips"] == 2
    assert client.get(f"/api/runs/{run.id}/deployment?model=v0001").json()["slips"] == 1
    missing = client.get(f"/api/runs/{run.id}/deployment?model=v0009")
    assert missing.status_code == 404 and "no deployment replay with v0009" in missing.text


def test_an_annotator_sees_a_replay_without_the_confirmed_slips(settings, make_mcap):
    db = connect(settings, migrate=True)
    run = ingest_file(db, settings, make_mcap(200)).run
    rec = _record(run.id, "v0001", 3) | {
        "slips_ns": [[run.start_ns + 10**8, run.start_ns + 2 * 10**8]] * 3,
        "lead_ms": [120.0, -40.0, 0.0],
        "slips_preceded_by_safe_mode": 2,
        "risk": {
            "cell_m": 0.5,
            "origin": [0.0, 0.0],
            "shape": [1, 2],
            "mean_p": [[0.2, 0.4]],
            "samples": [[4, 5]],
            "slips": [[2, 1]],
        },
    }
    store_deployment(db, rec)
    db.close()
    app = create_app(settings)
    as_role = lambda r: (
        local_client(app, headers={"Authorization": f"Bearer {token(settings, r)}"})
        .get(f"/api/runs/{run.id}/deployment")
        .json()
    )
    lead, ann = as_role("lead"), as_role("annotator")
    assert lead["slips"] == 3 and len(lead["slips_ns"]) == 3 and lead["risk"]["slips"] == [[2, 1]]
    assert (ann["slips"], ann["slips_ns"], ann["lead_ms"]) == (0, [], [])  # review is blind
    assert ann["slips_preceded_by_safe_mode"] == 0 and ann["risk"]["slips"] == [[0, 0]]
    assert ann["risk"]["mean_p"] == lead["risk"]["mean_p"]  # the predictor's side stays
