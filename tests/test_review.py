"""The review queue, label events, double labelling, audits, import/export and stats."""

import contextlib
import dataclasses
import json
import sqlite3
import threading
import time

import numpy as np
import pytest
import sqlite_utils
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from prepare.db import connect
from prepare.detect import _store
from prepare.errors import BadRequest, Conflict, NotFound, PrepareError
from prepare.ingest import ingest_file
from prepare.review import (
    BadLabel,
    LabelIn,
    add_audits_and_doubles,
    adjudication_queue,
    confirmed_slips,
    current_labels,
    export,
    import_csv,
    item_states,
    next_item,
    release,
    submit,
    undo,
)
from prepare.stats import cohen_kappa, compute_stats, wilson

S = 1_000_000_000


@pytest.fixture
def run(db, settings, make_mcap):
    return ingest_file(db, settings, make_mcap(3000)).run  # 60 s at 50 Hz


@pytest.fixture
def items(db, run):
    """Five 1 s anomaly items at 5, 15, 25, 35, 45 s with falling scores."""
    t0 = run.start_ns
    found = [(t0 + k * S, t0 + (k + 1) * S, 10.0 - k) for k in (5, 15, 25, 35, 45)]
    det = _store(db, run.id, "manual", {}, 1000, 84, found)
    ids = [r[0] for r in db.execute("SELECT id FROM items ORDER BY start_ns").fetchall()]
    return det, ids


def test_next_item_orders_by_score_and_leases(db, items):
    _, ids = items
    first = next_item(db, annotator="ann")
    assert first["id"] == ids[0]
    assert next_item(db, annotator="ann")["id"] == ids[0]  # the held item, again
    assert next_item(db, annotator="bob")["id"] == ids[1]  # never the same item
    assert release(db, ids[0], annotator="ann") and not release(db, ids[0], annotator="bob")
    assert next_item(db, annotator="carol")["id"] == ids[0]


@pytest.mark.parametrize("order", ["time", "random", "uncertainty"])
def test_other_orders(db, items, order):
    _, ids = items
    db.execute("UPDATE items SET p_slip = 0.49 WHERE id = ?", [ids[3]])
    item = next_item(db, annotator="ann", order=order)
    if order == "time":
        assert item["id"] == ids[0]
    if order == "uncertainty":
        assert item["id"] == ids[3]
    assert item["id"] in ids


def test_unknown_order(db, items):
    with pytest.raises(BadRequest, match="'best'"):
        next_item(db, annotator="a", order="best")


def test_an_expired_lease_returns_the_item(db, items):
    _, ids = items
    next_item(db, annotator="ann", lease_s=0.01)
    time.sleep(0.02)
    assert next_item(db, annotator="bob")["id"] == ids[0]


def test_filter_by_run_and_site(db, items, run):
    assert next_item(db, annotator="a", run_id=run.id + 1) is None
    assert next_item(db, annotator="a", site="elsewhere") is None
    assert next_item(db, annotator="a", run_id=run.id) is not None


def test_labels_are_events_and_undo_is_a_new_one(db, items):
    _, ids = items
    item = next_item(db, annotator="ann")
    a = submit(db, LabelIn(verdict="no_slip", item_id=item["id"]), annotator="ann")
    b = submit(
        db,
        LabelIn(
            verdict="slip",
            item_id=item["id"],
            onset_ns=item["start_ns"] + S // 4,
            offset_ns=item["end_ns"] + S // 2,
            legs=("hl", "fl"),
        ),
        annotator="ann",
    )
    assert a["server_ms"] is not None and b["server_ms"] is None  # the lease ended at a
    assert b["legs"] == ["fl", "hl"]
    assert [c["id"] for c in current_labels(db)] == [b["id"]]
    u = undo(db, b["id"], annotator="ann", idempotency_key="undo-1")
    assert u["verdict"] == "undone" and u["undoes"] == b["id"]
    assert undo(db, b["id"], annotator="ann", idempotency_key="undo-1") == u  # a retry
    assert [c["id"] for c in current_labels(db)] == [a["id"]]  # back to the earlier label
    assert db.execute("SELECT COUNT(*) FROM label_events").fetchone()[0] == 3
    with pytest.raises(Conflict, match="undone already"):
        undo(db, b["id"], annotator="ann")
    with pytest.raises(NotFound, match=f"label event {a['id']} does not exist"):
        undo(db, a["id"], annotator="bob")  # another's event: as if absent, not whose it is
    assert next_item(db, annotator="ann")["id"] == ids[1]  # ann is done with it


@pytest.mark.parametrize(
    "label, message",
    [
        (LabelIn(verdict="maybe", item_id=1), "verdict 'maybe'"),
        (LabelIn(verdict="no_slip", item_id=1, legs=("fl",)), "slip labels only"),
        (LabelIn(verdict="slip", item_id=1, legs=("xx",)), "legs"),
        (LabelIn(verdict="slip", item_id=1, onset_ns=0, offset_ns=10**9), "more than 1 s beyond"),
        (LabelIn(verdict="slip", run_id=1, start_ns=5, end_ns=5, free_range=True), "must be after"),
        (LabelIn(verdict="slip"), "needs an item_id"),
        # the body an emptied review page once sent: a range, and no word that it is one
        (LabelIn(verdict="no_slip", run_id=1, start_ns=5, end_ns=9), '"free_range": true'),
        (LabelIn(verdict="no_slip", item_id=1, free_range=True), "not both"),
        (LabelIn(verdict="no_slip", free_range=True), "needs run_id, start_ns and end_ns"),
    ],
)
def test_bad_labels_say_what_is_wrong(db, items, label, message):
    with pytest.raises(BadLabel, match=message):
        submit(db, label, annotator="ann")
    assert db.execute("SELECT COUNT(*) FROM label_events").fetchone()[0] == 0


def test_unknown_item_is_not_found(db, items):
    with pytest.raises(NotFound):
        submit(db, LabelIn(verdict="slip", item_id=999), annotator="ann")


def test_idempotency_key_makes_one_event(db, items):
    _, ids = items
    one = submit(db, LabelIn(verdict="slip", item_id=ids[0], idempotency_key="k1"), annotator="a")
    two = submit(db, LabelIn(verdict="slip", item_id=ids[0], idempotency_key="k1"), annotator="a")
    assert one["id"] == two["id"]
    assert db.execute("SELECT COUNT(*) FROM label_events").fetchone()[0] == 1


def test_double_labelling_agreement_and_adjudication(db, items):
    _, ids = items
    db.execute("UPDATE items SET needs_labels = 2")
    for who, verdicts in (
        ("ann", ["slip", "slip", "no_slip"]),
        ("bob", ["slip", "no_slip", "no_slip"]),
    ):
        for item_id, v in zip(ids, verdicts):
            submit(db, LabelIn(verdict=v, item_id=item_id), annotator=who)
    states = {i["id"]: i for i in item_states(db)}
    assert states[ids[0]]["verdict"] == "slip" and states[ids[1]]["verdict"] == "disputed"
    assert [i["id"] for i in adjudication_queue(db)] == [ids[1]]
    assert next_item(db, annotator="carol")["id"] == ids[3]  # disputed ones wait for a lead
    submit(db, LabelIn(verdict="no_slip", item_id=ids[1]), annotator="lead1", role="lead")
    assert adjudication_queue(db) == []
    assert {i["id"]: i for i in item_states(db)}[ids[1]]["verdict"] == "no_slip"
    kappa = compute_stats(db)["kappa"]
    assert kappa == [
        {
            "annotators": ["ann", "bob"],
            "items": 3,
            "kappa": pytest.approx(
                cohen_kappa(["slip", "slip", "no_slip"], ["slip", "no_slip", "no_slip"])
            ),
            "both_slip": 1,
            "span_overlap": 1.0,  # both slip labels span the whole item
        }
    ]


def test_kappa_and_wilson():
    assert cohen_kappa(["a", "b", "a", "b"], ["a", "b", "a", "b"]) == 1.0
    assert cohen_kappa(["a", "a", "b", "b"], ["a", "b", "a", "b"]) == 0.0
    lo, hi = wilson(0, 40)
    assert lo == 0.0 and 0.08 < hi < 0.09  # the rule of three, roughly
    lo, hi = wilson(20, 40)
    assert lo < 0.5 < hi and hi - lo == pytest.approx(2 * 1.96 * 0.5 / np.sqrt(40), rel=0.1)


def test_audits_are_blind_and_measure_recall(db, settings, items, run):
    det, ids = items
    out = add_audits_and_doubles(db, det, audit_share=0.2, double_share=0.0)
    assert out["normal_windows"] > 40 and out["audits"] == round(0.2 * out["normal_windows"])
    audits = [i for i in item_states(db) if i["kind"] == "audit"]
    anomalies = [(i["start_ns"], i["end_ns"]) for i in item_states(db) if i["kind"] == "anomaly"]
    for a in audits:
        assert a["end_ns"] - a["start_ns"] == S
        assert all(a["end_ns"] <= s or a["start_ns"] >= e for s, e in anomalies)
    claimed = [next_item(db, annotator=f"a{k}") for k in range(len(ids) + len(audits))]
    assert all(
        set(c) == {"id", "run_id", "start_ns", "end_ns", "lease_expires_at"} for c in claimed
    )  # nothing tells an audit apart
    for k, c in enumerate(claimed):
        is_audit = c["id"] not in ids
        verdict = "slip" if (not is_audit or k % 4 == 0) else "no_slip"
        submit(db, LabelIn(verdict=verdict, item_id=c["id"]), annotator=f"a{k}")
    floor = dataclasses.replace(settings, recall_min_audits=len(audits) + 1)
    st = compute_stats(db, settings=floor)["overall"]
    rec = st["detector_recall"]
    assert rec["estimate"] is None
    n = len(audits)  # the audits that exist, then the need ("0 of 20" once read as 20 drawn)
    assert rec["why"] == (
        f"not enough audits yet: {n} of the {n} drawn reviewed; the estimate needs {n + 1} reviewed"
    )
    floor = dataclasses.replace(settings, recall_min_audits=len(audits))
    st = compute_stats(db, settings=floor)["overall"]
    rec = st["detector_recall"]
    assert st["audits"]["reviewed"] == len(audits)
    assert 0 < rec["estimate"] < 1 and rec["ci95"][0] <= rec["estimate"] <= rec["ci95"][1]
    assert st["effort_reduction"] == pytest.approx(1 - 84 / 1000)


def test_stats_per_run_site_and_annotator(db, items, run):
    _, ids = items
    submit(db, LabelIn(verdict="slip", item_id=ids[0], client_ms=4000), annotator="ann")
    st = compute_stats(db)
    assert st["overall"]["items_reviewed"] == 1 and st["overall"]["items_left"] == 4
    assert st["overall"]["confirmed_slips"] == 1 and st["overall"]["slip_share_of_anomalies"] == 1
    assert st["per_run"][str(run.id)]["items"] == 5
    assert st["per_site"]["(none)"]["items"] == 5
    assert st["per_annotator"]["ann"]["median_decision_s"] == 4.0
    own = compute_stats(db, annotator="ann")
    assert own["own"]["labels"] == 1 and own["items_left"] == 4


def test_import_counts_as_reviewed_and_is_idempotent(db, items, run):
    _, ids = items
    t0 = run.start_ns
    text = (
        "run_id,start_ns,end_ns,verdict,legs,annotator\n"
        f"{run.id},{t0 + 5 * S},{t0 + 6 * S},slip,fl hr,expert\n"
        f"{run.id},{t0 + 14 * S},{t0 + 17 * S},no_slip,,\n"
    )
    assert import_csv(db, text) == {"rows": 2, "imported": 2}
    assert import_csv(db, text) == {"rows": 2, "imported": 0}
    states = {i["id"]: i for i in item_states(db)}
    assert states[ids[0]]["verdict"] == "slip" and states[ids[1]]["verdict"] == "no_slip"
    assert next_item(db, annotator="ann")["id"] == ids[2]


@pytest.mark.parametrize(
    "text, message",
    [
        ("run_id,start_ns,verdict\n1,2,slip\n", "lacks the columns \\['end_ns'\\]"),
        ("run_id,start_ns,end_ns,verdict\n1,2,x,slip\n", "row 2: end_ns='x'"),
        ("run_id,start_ns,end_ns,verdict\n99,2,3,slip\n", "run_id 99 does not exist"),
        ("run_id,start_ns,end_ns,verdict\n1,2,3,slip\n1,2,3,sure\n", "row 3: verdict 'sure'"),
    ],
)
def test_bad_imports_import_nothing(db, items, text, message):
    with pytest.raises(BadLabel, match=message):
        import_csv(db, text)
    assert db.execute("SELECT COUNT(*) FROM label_events").fetchone()[0] == 0


def test_exports_in_every_format(db, items, tmp_path):
    _, ids = items
    submit(db, LabelIn(verdict="slip", item_id=ids[0], legs=("fl",)), annotator="ann")
    submit(db, LabelIn(verdict="no_slip", item_id=ids[1]), annotator="ann")
    for fmt in ("csv", "json", "parquet", "mcap"):
        out = export(db, fmt, tmp_path / f"l.{fmt}")
        assert out["records"] == (1 if fmt == "mcap" else 2)
    assert json.loads((tmp_path / "l.json").read_text())[0]["legs"] == ["fl"]
    assert (tmp_path / "l.csv").read_text().splitlines()[0].startswith("label_id,run_id,start_ns")
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "l.parquet").column("verdict").to_pylist() == [
        "slip",
        "no_slip",
    ]
    from mcap.reader import make_reader

    with open(tmp_path / "l.mcap", "rb") as f:
        msgs = [(c.topic, json.loads(m.data)) for _, c, m in make_reader(f).iter_messages()]
    assert msgs[0][0] == "/prepare/slips" and msgs[0][1]["legs"] == ["fl"]
    assert len(confirmed_slips(db)) == 1


@pytest.mark.slow
def test_twenty_annotators_at_once_never_share_and_lose_nothing(settings, db, run):
    t0 = run.start_ns
    found = [(t0 + k * S // 2, t0 + k * S // 2 + S // 4, float(k)) for k in range(100)]
    _store(db, run.id, "manual", {}, 1000, 500, found)
    held: dict[int, str] = {}
    lock = threading.Lock()
    clashes, submitted = [], []

    def annotator(name: str) -> None:
        conn = connect(settings)
        while True:
            item = next_item(conn, annotator=name)
            if item is None:
                break
            with lock:
                if held.get(item["id"]) not in (None, name):
                    clashes.append(item["id"])
                held[item["id"]] = name
            event = submit(conn, LabelIn(verdict="no_slip", item_id=item["id"]), annotator=name)
            with lock:
                held.pop(item["id"], None)
                submitted.append(event["id"])
        conn.close()

    threads = [threading.Thread(target=annotator, args=(f"a{k}",)) for k in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert clashes == []
    assert len(submitted) == 100 and len(set(submitted)) == 100
    labelled = db.execute("SELECT COUNT(DISTINCT item_id) FROM label_events").fetchone()[0]
    assert labelled == 100 and len(current_labels(db)) == 100


@hsettings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(0, 10**12),
            st.integers(1, 10**11),
            st.sampled_from(["annotator", "import", "lead"]),
        ),
        min_size=0,
        max_size=30,
    ),
    st.integers(0, 10**12),
    st.integers(1, 10**10),
)
def test_an_items_deciding_labels_are_what_a_scan_finds(tmp_path_factory, labels, a, length):
    """item_states reads each item's labels through the range index, summed up in SQL
    (issue 43 item 2: 953,000 labels took 3.6 GB); it keeps what a scan over every label
    keeps: each annotator label overlapping the item, and the newest final one."""
    from prepare.review._states import _deciding_keys, _reach

    db = sqlite_utils.Database(memory=True)
    db.execute(
        "CREATE TABLE labels_in_force (event_id INTEGER PRIMARY KEY, run_id INTEGER, "
        "start_ns INTEGER, end_ns INTEGER, annotator TEXT, role TEXT)"
    )
    rows = [(k + 1, 1, s, s + n, f"a{k}", role) for k, (s, n, role) in enumerate(labels)]
    db.conn.executemany("INSERT INTO labels_in_force VALUES (?, ?, ?, ?, ?, ?)", rows)
    b = a + length
    hits = [r for r in rows if r[2] < b and r[3] > a]
    final = max((r[0] for r in hits if r[5] != "annotator"), default=None)
    scan = sorted([r[0] for r in hits if r[5] == "annotator"] + ([final] if final else []))
    item = {"run_id": 1, "start_ns": a, "end_ns": b}
    assert _deciding_keys(db, item, *_reach(db)) == scan


R = 100_000_000  # 100 ms apart, 50 ms long: a slip over a whole range lasts at least 30 ms
OLD_VIEW = """SELECT e.id FROM label_events e
WHERE e.verdict != 'undone'
  AND NOT EXISTS (SELECT 1 FROM label_events u WHERE u.undoes = e.id)
  AND e.id = (SELECT MAX(e2.id) FROM label_events e2
              WHERE e2.annotator = e.annotator AND e2.run_id = e.run_id
                AND e2.start_ns = e.start_ns AND e2.end_ns = e.end_ns
                AND e2.verdict != 'undone'
                AND NOT EXISTS (SELECT 1 FROM label_events u2 WHERE u2.undoes = e2.id))"""


@hsettings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["label", "label", "undo", "delete"]),
            st.integers(0, 2),  # which range
            st.sampled_from(["ann", "bob"]),
            st.sampled_from(["slip", "no_slip", "unsure"]),
            st.integers(0, 50),  # which earlier event to undo or delete
        ),
        max_size=25,
    )
)
def test_the_labels_in_force_are_the_old_views(tmp_path_factory, steps):
    """Schema 0014 keeps which label is in force in a table its triggers maintain (the
    queue's claim read it through a view, per label, and took seconds at 800,000 labels);
    after any labels, undos and deletions it holds what the view's rule gives."""
    from prepare.review import undo
    from prepare.settings import Settings

    s = Settings(data_dir=tmp_path_factory.mktemp("force"))
    db = connect(s, migrate=True)
    db.execute(
        "INSERT INTO runs (sha256, file_name, format, samples, start_ns, end_ns, duration_ns, "
        "model_clock_ns, model_samples, signals_present, signals_derived, created_at) VALUES "
        "('x', 'a.mcap', 'mcap', 2, 0, 100, 100, 10, 2, '[]', '[]', 'now')"
    )
    for what, r, who, verdict, k in steps:
        ids = [row[0] for row in db.execute("SELECT id FROM label_events ORDER BY id")]
        if what == "label":
            submit(
                db,
                LabelIn(verdict, run_id=1, start_ns=R * r, end_ns=R * r + R // 2, free_range=True),
                annotator=who,
                role="lead",
            )
        elif what == "undo" and ids:
            with contextlib.suppress(PrepareError):
                undo(db, ids[k % len(ids)], annotator=who)
        elif what == "delete" and ids:  # one no undo and no span refers to
            with contextlib.suppress(sqlite3.IntegrityError):
                db.execute("DELETE FROM label_events WHERE id = ?", [ids[k % len(ids)]])
    force = sorted(r[0] for r in db.execute("SELECT event_id FROM labels_in_force"))
    assert force == sorted(r[0] for r in db.execute(OLD_VIEW))
    db.close()


def test_an_import_yields_the_write_lock_while_others_commit(db, settings):
    """Issue 30 item 6: between two of its transactions the import pauses, and keeps pausing
    (up to IMPORT_YIELD_S) while other connections commit, so that annotators' claims and
    labels are not queued behind it for seconds."""
    import threading
    import time

    from prepare.db import connect
    from prepare.review import _io

    t0 = time.monotonic()
    _io._yield_to_writers(db)
    alone = time.monotonic() - t0
    stop = threading.Event()

    def annotators() -> None:
        other = connect(settings)
        other.execute("CREATE TABLE IF NOT EXISTS busy (x)")
        while not stop.is_set():
            other.execute("INSERT INTO busy VALUES (1)")  # a commit (autocommit mode)
            time.sleep(0.01)
        other.close()

    thread = threading.Thread(target=annotators)
    thread.start()
    try:
        time.sleep(0.05)
        t0 = time.monotonic()
        _io._yield_to_writers(db)
        busy = time.monotonic() - t0
    finally:
        stop.set()
        thread.join()
    assert _io.IMPORT_PAUSE_S <= alone < 2 * _io.IMPORT_PAUSE_S + 0.05
    assert _io.IMPORT_YIELD_S - 0.01 <= busy < _io.IMPORT_YIELD_S + 0.2
