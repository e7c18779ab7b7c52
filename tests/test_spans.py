"""Several slips per label: spans checked, stored, exported a row per span with the label's
id and imported back, counted by the dashboard, each one positive for training, and the old
one-slip labels carried over by the migration."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import database_at, legacy_run

from prepare.db import apply_migrations
from prepare.detect import _store
from prepare.ingest import ingest_file
from prepare.review import (
    BadLabel,
    LabelIn,
    SpanIn,
    SpanLimits,
    current_labels,
    export,
    import_csv,
    submit,
)
from prepare.settings import REPO_ROOT
from prepare.stats import compute_stats
from prepare.train import tick_labels

S = 1_000_000_000
MS = 1_000_000


@pytest.fixture
def item(db, settings, make_mcap):
    """A run and one 3 s item at 10 s (the run's start + 10 s)."""
    run = ingest_file(db, settings, make_mcap(1500)).run  # 30 s at 50 Hz
    t0 = run.start_ns + 10 * S
    _store(
        db, run.id, "manual", {}, 500, 150, [(t0, t0 + 3 * S, 1.0), (t0 + 3 * S, t0 + 4 * S, 0.5)]
    )
    ids = [r[0] for r in db.execute("SELECT id FROM items ORDER BY start_ns").fetchall()]
    return run, t0, ids


def _three(t0: int) -> tuple[SpanIn, ...]:
    return (
        SpanIn(t0 + 2000 * MS, t0 + 2300 * MS, ("hl",)),
        SpanIn(t0 + 200 * MS, t0 + 500 * MS, ("fl",)),
        SpanIn(t0 + 1100 * MS, t0 + 1300 * MS, ("fr", "fl")),
    )


def test_a_slip_label_keeps_every_span_sorted_with_its_extent(db, item):
    run, t0, ids = item
    event = submit(db, LabelIn("slip", item_id=ids[0], spans=_three(t0)), annotator="ann")
    assert [s["onset_ns"] - t0 for s in event["spans"]] == [200 * MS, 1100 * MS, 2000 * MS]
    assert event["spans"][1]["legs"] == ["fl", "fr"]
    assert (event["onset_ns"], event["offset_ns"]) == (t0 + 200 * MS, t0 + 2300 * MS)
    assert event["legs"] == ["fl", "fr", "hl"]
    assert current_labels(db)[0]["spans"] == event["spans"]


def test_the_one_slip_shorthand_is_one_span(db, item):
    run, t0, ids = item
    whole = submit(db, LabelIn("slip", item_id=ids[0]), annotator="ann")
    assert whole["spans"] == [{"onset_ns": t0, "offset_ns": t0 + 3 * S, "legs": []}]


@pytest.mark.parametrize(
    ("spans", "extra", "message"),
    [
        ((SpanIn(0, 1),), {"verdict": "no_slip"}, "slip labels only"),
        ((SpanIn(10, 20),), {"onset_ns": 10}, "not both"),
        ((SpanIn(200 * MS, 500 * MS), SpanIn(400 * MS, 700 * MS)), {}, "overlap"),
        ((SpanIn(200 * MS, 229 * MS),), {}, "lasts 29 ms; a slip lasts at least 30 ms"),
        ((SpanIn(500, 200),), {}, "must be after"),
        ((SpanIn(-1500 * MS, 100),), {}, "more than 1 s beyond"),
        ((SpanIn(10, 20, ("xx",)),), {}, "legs"),
    ],
)
def test_bad_spans_are_refused_with_the_reason(db, item, spans, extra, message):
    run, t0, ids = item
    shifted = tuple(SpanIn(t0 + s.onset_ns, t0 + s.offset_ns, s.legs) for s in spans)
    fields = {"verdict": "slip", "item_id": ids[0], "spans": shifted} | extra
    if "onset_ns" in extra:
        fields["onset_ns"] += t0
    with pytest.raises(BadLabel, match=message):
        submit(db, LabelIn(**fields), annotator="ann")
    assert current_labels(db) == []  # nothing half-written


def test_spans_export_a_row_each_and_import_back(db, item, settings, tmp_path):
    run, t0, ids = item
    event = submit(db, LabelIn("slip", item_id=ids[0], spans=_three(t0)), annotator="ann")
    submit(db, LabelIn("no_slip", item_id=ids[1]), annotator="ann")
    assert export(db, "csv", tmp_path / "l.csv")["records"] == 4
    rows = list(csv.DictReader(io.StringIO((tmp_path / "l.csv").read_text())))
    assert [int(r["label_id"]) for r in rows[:3]] == [event["id"]] * 3
    assert rows[3]["onset_ns"] == "" and rows[3]["verdict"] == "no_slip"
    assert export(db, "mcap", tmp_path / "l.mcap")["records"] == 3  # a message per slip span
    export(db, "json", tmp_path / "l.json")
    records = json.loads((tmp_path / "l.json").read_text())
    assert [r["label_id"] for r in records] == [event["id"]] * 3 + [event["id"] + 1]

    db.execute("DELETE FROM label_spans")
    db.execute("DELETE FROM label_events")
    text = (tmp_path / "l.csv").read_text()
    assert import_csv(db, text) == {"rows": 4, "imported": 2}
    again = current_labels(db)
    slip = next(lab for lab in again if lab["verdict"] == "slip")
    assert slip["spans"] == event["spans"] and slip["role"] == "import"
    assert import_csv(db, text)["imported"] == 0  # the same file adds nothing


def test_an_import_group_with_overlapping_spans_is_refused_whole(db, item):
    run, t0, ids = item
    text = (
        "label_id,run_id,start_ns,end_ns,verdict,onset_ns,offset_ns\n"
        f"7,{run.id},{t0},{t0 + 3 * S},no_slip,,\n"
        f"9,{run.id},{t0},{t0 + 3 * S},slip,{t0 + S},{t0 + 2 * S}\n"
        f"9,{run.id},{t0},{t0 + 3 * S},slip,{t0 + S + 5},{t0 + 2 * S}\n"
    )
    with pytest.raises(BadLabel, match="label_id '9'.*overlap"):
        import_csv(db, text)
    assert current_labels(db) == []


def test_every_span_is_a_positive_range_for_training():
    t = np.arange(0, 40, dtype=np.int64) * 100
    items = [{"start_ns": 0, "end_ns": 3000, "verdict": "slip"}]
    y = tick_labels(t, items, [(200, 450), (1100, 1250), (2000, 2300)])
    edges = np.flatnonzero(np.diff(np.concatenate(([0], (y == 1).astype(int), [0]))))
    assert len(edges) // 2 == 3  # three positive runs of ticks
    assert (y[30:] == 0).all() and y[10] == 0


def test_the_dashboard_counts_spans_and_lists_a_conflict(db, item):
    run, t0, ids = item
    spans = (*_three(t0)[:2], SpanIn(t0 + 2900 * MS, t0 + 3400 * MS))  # the last one reaches on
    submit(db, LabelIn("slip", item_id=ids[0], spans=spans), annotator="lead", role="lead")
    submit(db, LabelIn("no_slip", item_id=ids[1]), annotator="lead", role="lead")
    stats = compute_stats(db)
    assert stats["overall"]["confirmed_slips"] == 3 and stats["overall"]["slip_items"] == 1
    (conflict,) = stats["conflicts"]
    assert conflict["item_id"] == ids[1] and conflict["shared_ns"] == 400 * MS


def test_old_slip_labels_become_one_span_each(settings, tmp_path, make_mcap):
    db = database_at(settings, tmp_path, 10)
    run = SimpleNamespace(id=legacy_run(db))
    old_labels = [("a", "slip", 5, 9), ("b", "slip", None, None), ("c", "no_slip", None, None)]
    for who, verdict, onset, offset in old_labels:
        db.execute(
            "INSERT INTO label_events (run_id, start_ns, end_ns, verdict, onset_ns, offset_ns, "
            "legs, annotator, created_at) VALUES (?, 0, 10, ?, ?, ?, '[\"hr\"]', ?, 'x')",
            [run.id, verdict, onset, offset, who],
        )
    assert 11 in apply_migrations(db, REPO_ROOT / "schema")
    spans = {lab["verdict"] + str(lab["onset_ns"]): lab["spans"] for lab in current_labels(db)}
    assert spans["slip5"] == [{"onset_ns": 5, "offset_ns": 9, "legs": ["hr"]}]
    assert spans["slipNone"] == [{"onset_ns": 0, "offset_ns": 10, "legs": ["hr"]}]
    assert spans["no_slipNone"] == []
    db.close()


def test_the_api_takes_and_answers_spans(client, item):
    run, t0, ids = item
    spans = [
        {"onset_ns": t0 + 100 * MS, "offset_ns": t0 + 300 * MS, "legs": ["fl"]},
        {"onset_ns": t0 + 900 * MS, "offset_ns": t0 + 1200 * MS, "legs": []},
    ]
    r = client.post("/api/labels", json={"verdict": "slip", "item_id": ids[0], "spans": spans})
    assert r.status_code == 201 and r.json()["spans"] == spans
    bad = client.post(
        "/api/labels", json={"verdict": "no_slip", "item_id": ids[1], "spans": spans[:1]}
    )
    assert bad.status_code == 422, bad.text  # BadLabel: a well-formed body with a bad label
    assert "slip labels only" in bad.json()["error"]["message"]
    example = client.get("/openapi.json").json()["components"]["schemas"]["LabelBody"]
    assert len(example["examples"][0]["spans"]) == 2


def test_a_label_holds_at_most_the_spans_that_fit_and_says_the_bound(db, item):
    """Issue 43 item 7: 100,000 spans once got a 201 in 6.8 s. Disjoint spans of 30 ms fit
    (120 s + 2 s) / 30 ms = 4,067 times in the longest range; PREPARE_MAX_SPANS can lower it."""
    run, t0, ids = item
    assert SpanLimits().spans == 4067 and SpanLimits(max_spans=10).spans == 10
    many = tuple(SpanIn(t0 + k * 40 * MS, t0 + k * 40 * MS + 30 * MS) for k in range(11))
    with pytest.raises(BadLabel, match="11 slip spans; a label holds at most 10") as info:
        submit(
            db,
            LabelIn("slip", item_id=ids[0], spans=many),
            annotator="ann",
            limits=SpanLimits(max_spans=10),
        )
    assert info.value.http_status == 422 and info.value.detail["max_spans"] == 10
    event = submit(
        db,
        LabelIn("slip", item_id=ids[0], spans=many[:10]),
        annotator="ann",
        limits=SpanLimits(max_spans=10),
    )
    assert len(event["spans"]) == 10


def test_a_free_range_is_bounded(db, item):
    run, t0, ids = item
    long = LabelIn("no_slip", run_id=run.id, start_ns=t0, end_ns=t0 + 121 * S, free_range=True)
    with pytest.raises(BadLabel, match="121.000 s long; a label's range is at most 120 s"):
        submit(db, long, annotator="lead", role="lead")
    ok = dataclasses.replace(long, end_ns=t0 + 120 * S)
    assert submit(db, ok, annotator="lead", role="lead")["end_ns"] == t0 + 120 * S


def test_the_api_applies_the_settings_bounds(settings, db, item, token_for):
    from helpers import local_client

    from prepare.api import create_app

    run, t0, ids = item
    tight = dataclasses.replace(settings, max_range_s=2.0, max_spans=3)
    with local_client(create_app(tight)) as c:
        c.headers["Authorization"] = f"Bearer {token_for('lead')}"
        four = [
            {"onset_ns": t0 + k * 40 * MS, "offset_ns": t0 + k * 40 * MS + 30 * MS}
            for k in range(4)
        ]
        r = c.post("/api/labels", json={"verdict": "slip", "item_id": ids[0], "spans": four})
        assert (
            r.status_code == 422 and "at most 3 (PREPARE_MAX_SPANS)" in r.json()["error"]["message"]
        )
        r = c.post(
            "/api/labels",
            json={
                "verdict": "no_slip",
                "run_id": run.id,
                "start_ns": t0,
                "end_ns": t0 + 3 * S,
                "free_range": True,
            },
        )
        assert r.status_code == 422 and "PREPARE_MAX_RANGE_S" in r.json()["error"]["message"]


def test_an_import_applies_the_bounds_and_names_the_rows(db, item):
    run, t0, ids = item
    header = "run_id,start_ns,end_ns,verdict,onset_ns,offset_ns\n"
    short = header + f"{run.id},{t0},{t0 + S},slip,{t0},{t0 + 10 * MS}\n"
    with pytest.raises(BadLabel, match="row 2.*lasts 10 ms"):
        import_csv(db, short)
    long = header + f"{run.id},{t0},{t0 + 200 * S},no_slip,,\n"
    with pytest.raises(BadLabel, match="row 2: the range .* at most 120 s"):
        import_csv(db, long)
    assert current_labels(db) == []


def test_labels_stored_before_the_bounds_are_kept_and_reported(
    db, item, settings, monkeypatch, capsys
):
    from prepare import cli

    run, t0, ids = item
    event = submit(db, LabelIn("slip", item_id=ids[0], spans=_three(t0)), annotator="ann")
    # as a database of before the bounds holds it: five spans of 10 ms
    db.execute("DELETE FROM label_spans WHERE event_id = ?", [event["id"]])
    db.conn.executemany(
        "INSERT INTO label_spans (event_id, onset_ns, offset_ns, legs) VALUES (?, ?, ?, '[]')",
        [(event["id"], t0 + k * 100 * MS, t0 + k * 100 * MS + 10 * MS) for k in range(5)],
    )
    monkeypatch.setenv("PREPARE_DATA_DIR", str(settings.data_dir))
    monkeypatch.setenv("PREPARE_MAX_SPANS", "4")
    assert cli.main(["stats"]) == 0
    said = capsys.readouterr().out
    assert "1 with more than 4 spans (PREPARE_MAX_SPANS), 1 with a span under 30 ms" in said
    assert len(current_labels(db)[0]["spans"]) == 5  # kept


def test_training_reads_the_confirmed_slips_spans_as_the_records_have_them(db, item):
    from prepare.review import confirmed_slips, confirmed_spans

    run, t0, ids = item
    submit(db, LabelIn("slip", item_id=ids[0], spans=_three(t0)), annotator="ann", role="lead")
    submit(db, LabelIn("slip", item_id=ids[1]), annotator="ann")  # its item says slip: counts
    free = LabelIn("slip", run_id=run.id, start_ns=t0 + 20 * S, end_ns=t0 + 21 * S, free_range=True)
    submit(db, free, annotator="bob")  # covers no item: counts
    want: dict[int, list] = {}
    for lab in confirmed_slips(db):
        want.setdefault(lab["run_id"], []).extend(
            (s["onset_ns"], s["offset_ns"]) for s in lab["spans"]
        )
    assert confirmed_spans(db) == want and len(want[run.id]) == 5
