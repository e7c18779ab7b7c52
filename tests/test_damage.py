"""A damaged page of annotations.db is said loudly (issue 43 item 9): start-up's and the
worker's quick_check, health "damaged", an audit entry, a 503 that names `prepare restore`."""

from __future__ import annotations

import json
import threading

from helpers import damage_page_of, local_client, token, wait_for

from prepare.api import create_app
from prepare.db import connect
from prepare.detect import _store
from prepare.ingest import ingest_file
from prepare.jobs import run_worker


def test_a_damaged_page_is_found_at_start_said_by_health_and_a_503(settings, db, make_mcap):
    run = ingest_file(db, settings, make_mcap(500)).run
    t0 = run.start_ns + 2 * 10**9
    _store(db, run.id, "manual", {}, 500, 150, [(t0, t0 + 3 * 10**9, 1.0)])
    db.close()
    lead = token(settings, "lead")
    damage_page_of(settings, "leases")
    with local_client(create_app(settings)) as c:
        health = c.get("/api/health").json()
        assert health["status"] == "damaged" and health["damage"]["by"] == "start-up"
        assert "prepare restore" in health["damage"]["what_to_do"]
        r = c.post("/api/queue/next", json={}, headers={"Authorization": f"Bearer {lead}"})
        assert r.status_code == 503, r.text
        err = r.json()["error"]
        assert err["code"] == "database_damaged" and "prepare restore" in err["message"]
    db = connect(settings)
    audit = db.execute(
        "SELECT detail FROM audit_log WHERE action = 'database check failed'"
    ).fetchall()
    assert audit and json.loads(audit[0][0])["by"] == "start-up"


def test_the_worker_checks_on_its_schedule(settings, db, capsys, monkeypatch):
    from prepare._damage import damage
    from prepare.jobs import _worker

    db.close()
    damage_page_of(settings, "leases")
    monkeypatch.setattr(_worker, "CHECK_EVERY_S", 0.0)  # due at every recovery period
    stop = threading.Event()
    thread = threading.Thread(
        target=run_worker, args=(settings,), kwargs={"stop": stop, "recover_every_s": 0.05}
    )
    thread.start()
    try:
        assert wait_for(lambda: damage(settings) is not None)
    finally:
        stop.set()
        thread.join(timeout=30)
    assert damage(settings)["by"] == "the worker's scheduled check"
    assert "is damaged: stop the app" in capsys.readouterr().out


def test_an_intact_database_says_ok_and_clears_old_damage(settings, client):
    (settings.data_dir / "damaged.json").write_text(json.dumps({"by": "old"}))
    from prepare._damage import check_database, damage

    assert check_database(connect(settings), settings, by="test") == "ok"
    assert damage(settings) is None and client.get("/api/health").json()["status"] == "ok"
