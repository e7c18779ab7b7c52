"""The runs page's work list: per run what is left and found, the detection's state, and the
newest model trained on the run's labels with the labels since."""

from __future__ import annotations

import json

from prepare.db import utcnow
from prepare.detect import _store
from prepare.ingest import ingest_file
from prepare.jobs import DetectParams, enqueue
from prepare.review import LabelIn, SpanIn, submit
from prepare.stats import compute_stats, worklist

S = 1_000_000_000


def test_the_work_list_counts_spans_and_tells_detection_and_training(db, settings, make_mcap):
    run = ingest_file(db, settings, make_mcap(1500)).run
    t0 = run.start_ns + 5 * S
    _store(
        db, run.id, "stance", {}, 500, 100, [(t0, t0 + 3 * S, 1.0), (t0 + 9 * S, t0 + 10 * S, 0.5)]
    )
    ids = [r[0] for r in db.execute("SELECT id FROM items ORDER BY start_ns").fetchall()]
    spans = (SpanIn(t0 + S // 10, t0 + S // 5), SpanIn(t0 + S, t0 + S + S // 5))
    submit(db, LabelIn("slip", item_id=ids[0], spans=spans), annotator="a", role="lead")
    (row,) = worklist(db, compute_stats(db), user="a")
    assert (row["items"], row["reviewed"], row["left"], row["confirmed_slips"]) == (2, 1, 1, 2)
    assert row["detection"] == {"state": "done", "job_id": None, "detector": "stance"}
    assert row["training"] == {"model": None, "trained_at": None, "labels_since": 1}
    job = enqueue(db, DetectParams(run_id=run.id))
    db.execute(
        "INSERT INTO models (version, preset, history_ms, lookahead_ms, params, metrics, spec, "
        "label_snapshot, runs, rows, train_seconds, code_version, files, created_at) VALUES "
        "('m0001', 'fast', 3600, 0, '{}', '{}', '{}', 'x', ?, 10, 1.0, 'x', '{}', ?)",
        [json.dumps([run.id]), utcnow()],
    )
    (row,) = worklist(db, compute_stats(db), user="a")
    assert row["detection"]["state"] == "queued" and row["detection"]["job_id"] == job
    assert row["training"]["model"] == "m0001" and row["training"]["labels_since"] == 0


def test_annotators_do_not_get_the_work_list(settings, db, token_for):
    from helpers import local_client

    from prepare.api import create_app

    with local_client(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {token_for('annotator')}"
        assert c.get("/api/worklist").status_code == 403
        c.headers["Authorization"] = f"Bearer {token_for('lead')}"
        assert c.get("/api/worklist").json() == {"runs": []}


def test_items_left_counts_what_the_queue_serves_audits_included(db, settings, make_mcap):
    from prepare.review import items_left, next_item

    run = ingest_file(db, settings, make_mcap(1500)).run
    t0 = run.start_ns + 5 * S
    _store(db, run.id, "stance", {}, 500, 100, [(t0, t0 + S, 1.0)])
    det = db.execute("SELECT id FROM detections WHERE active = 1").fetchone()[0]
    db.execute(
        "INSERT INTO items (detection_id, run_id, start_ns, end_ns, score, kind, rank_random) "
        "VALUES (?, ?, ?, ?, 0.0, 'audit', 0.5)",
        [det, run.id, t0 + 10 * S, t0 + 11 * S],
    )
    assert items_left(db, annotator="ann") == {run.id: 2}
    served = 0
    while (it := next_item(db, annotator="ann")) is not None:
        submit(db, LabelIn("no_slip", item_id=it["id"]), annotator="ann")
        served += 1
        left = items_left(db, annotator="ann").get(run.id, 0)
        assert left == 2 - served
        assert compute_stats(db, annotator="ann")["items_left"] == left
        (row,) = worklist(db, compute_stats(db), user="ann")
        assert row["left"] == left
    assert served == 2 and items_left(db, annotator="ann") == {}


def test_stats_are_kept_until_what_they_read_changes(db, items_run, monkeypatch):
    """Issue 30 item 6: with 900,000 labels every dashboard request took a minute. The stats
    are computed once per change of what they read (schema 0013's counter)."""
    from prepare import stats
    from prepare.review import LabelIn, submit

    computed = []
    real = stats._full_stats
    monkeypatch.setattr(stats, "_full_stats", lambda *a: computed.append(1) or real(*a))
    first = stats.compute_stats(db)
    assert stats.compute_stats(db) == first and len(computed) == 1
    submit(db, LabelIn("no_slip", item_id=1), annotator="ann", role="annotator")
    after = stats.compute_stats(db)
    assert len(computed) == 2 and after != first
    assert after["per_annotator"]["ann"]["labels"] == 1
    own = stats.compute_stats(db, annotator="ann")
    assert len(computed) == 2 and own["own"] == after["per_annotator"]["ann"]


def test_the_team_counts_agree_across_the_stats_and_the_work_list(db, settings, make_mcap):
    """The dashboard reads /api/stats, the runs table /api/worklist: their team counts (left,
    audits drawn and reviewed) agree at the start, midway and at the end of a review, while
    each user's own "left" is what the queue serves them."""
    from prepare.review import add_audits_and_doubles, next_item

    run = ingest_file(db, settings, make_mcap(3000)).run
    t0 = run.start_ns
    det = _store(
        db,
        run.id,
        "stance",
        {},
        500,
        100,
        [(t0 + 2 * k * S, t0 + (2 * k + 1) * S, 9.0 - k) for k in range(6)],
    )
    add_audits_and_doubles(db, det, audit_share=0.2, double_share=0.0, seed=1)
    points = []
    while True:
        st = compute_stats(db)
        (row,) = worklist(db, st, user="ann")
        o = st["overall"]
        assert row["team_left"] == o["items_left"] and row["items"] == o["items"]
        assert (row["audits"], row["audits_reviewed"]) == (
            o["audits"]["drawn"],
            o["audits"]["reviewed"],
        )
        points.append((row["team_left"], row["audits_reviewed"], row["left"]))
        item = next_item(db, annotator="ann")
        if item is None:
            break
        submit(db, LabelIn("no_slip", item_id=item["id"]), annotator="ann")
    drawn = compute_stats(db)["overall"]["audits"]["drawn"]
    assert drawn >= 2 and points[0] == (6, 0, 6 + drawn) and points[-1] == (0, drawn, 0)
    assert len(points) >= 3  # the start, the points between, the end
