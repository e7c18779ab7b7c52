"""The operating point chosen by recall: the weighted estimator, the rule, and the job that
re-detects a site's runs while keeping labels, audits and their sampling record."""

import dataclasses
import math

import pytest

from prepare.jobs import detect_and_queue, run_one
from prepare.review import (
    ScoredSlip,
    Stratum,
    current_labels,
    item_states,
)
from prepare.review import choose as _choose
from prepare.review import recall_at as _recall_at
from prepare.stats import compute_stats


def slips(scores, weights, audited=None):
    """Slips of weight w each from a stratum of their own, one slip per reviewed unit: a
    stratum of ``w * count`` units of which ``count`` were reviewed."""
    audited = audited or [w > 1 for w in weights]
    return [
        ScoredSlip(1, 0, 1, s, w, a, f"{'audit' if a else 'anomaly'}:{w}")
        for s, w, a in zip(scores, weights, audited)
    ]


def strata_of(found):
    keys = {x.stratum: x.weight for x in found}
    out = {}
    for key, w in keys.items():
        n = sum(x.stratum == key for x in found)
        out[key] = Stratum(int(round(w * n)), n)
    return out


def recall_at(found, threshold):
    return _recall_at(found, threshold, strata_of(found))


def choose(found, **kw):
    return _choose(found, strata_of(found), **kw)


def test_audit_slips_weigh_by_their_sampling_share_and_shrink_the_sample():
    found = slips([5.0] * 90, [1.0] * 90)
    missed = slips([0.5] * 3, [1 / 0.03] * 3)  # three audit slips stand for 100
    recall, lo, hi, n_eff = recall_at(found + missed, 1.0)
    assert recall == pytest.approx(90 / 190)
    assert n_eff == pytest.approx(190**2 / (90 + 3 / 0.03**2))  # Kish: far fewer than 93
    assert lo < recall < hi
    assert recall_at(found + missed, 0.0)[0] == 1.0


def test_no_threshold_before_enough_audited_slips():
    op = choose(slips([3.0, 2.0], [1.0, 1 / 0.03]), target=0.9, min_audited=30)
    assert op.threshold is None and "1 of the 30 audited slips" in op.why


def test_the_highest_threshold_whose_lower_bound_reaches_the_target():
    s = slips([float(k) for k in range(1, 201)], [1.0] * 200, [True] * 200)
    op = choose(s, target=0.9, min_audited=30)
    recall, lo, _, _ = recall_at(s, op.threshold)
    assert lo >= 0.9
    higher = min(x.score for x in s if x.score > op.threshold)
    assert recall_at(s, higher)[1] < 0.9  # one step higher misses the target


def test_an_unreachable_target_is_said():
    op = choose(slips([1.0] * 40, [1 / 0.03] * 40), target=0.99, min_audited=30)
    assert op.threshold is None and "no threshold reaches recall 0.99" in op.why
    assert op.recall == 1.0 and op.recall_lower < 0.99 and math.isclose(op.effective_n, 40)


def _first_detection_at(db, s, truth, threshold: float) -> None:
    """As if the run's first detection had been strict: at the default speed the ice walk's
    slips are nearly all in items (effort reduction 0.24) and its two audits hold none."""
    from helpers import label_from_truth

    run_id = db.execute("SELECT id FROM runs").fetchone()[0]
    for table in ("label_spans", "label_events", "leases", "items", "held_items", "detections"):
        db.execute(f"DELETE FROM {table}")
    detect_and_queue(db, s, run_id, threshold=threshold)
    label_from_truth(db, run_id, truth)


def test_the_job_redetects_the_site_and_keeps_labels_audits_and_their_record(
    labelled, labelled_template
):
    s, db = labelled
    s = dataclasses.replace(s, audit_share=0.5)
    _first_detection_at(db, s, labelled_template.parent / "spot_sim_ice_seed31.truth.npz", 0.6)
    audit_slips = [i for i in item_states(db) if i["kind"] == "audit" and i["verdict"] == "slip"]
    assert audit_slips, "a strict first detection leaves slips in the blind audits"
    s = dataclasses.replace(s, min_audited_slips=len(audit_slips), target_recall=0.5)
    audits = {
        r["id"]: r["sample_share"]
        for r in db.query("SELECT id, sample_share FROM items WHERE kind = 'audit' AND active = 1")
    }
    labels = len(current_labels(db))
    held = db.execute(
        "SELECT id FROM items WHERE kind = 'anomaly' AND active = 1 LIMIT 1"
    ).fetchone()[0]  # a lease on an item that will go
    db.execute("INSERT INTO leases VALUES (?, 'ann1', 0, 9e9)", [held])
    from prepare.jobs import maybe_recalibrate

    event = next(c for c in audit_slips[0]["labels"] if c["verdict"] == "slip")
    job = maybe_recalibrate(db, s, event)
    assert job is not None and maybe_recalibrate(db, s, event) is None  # one queued per site
    assert run_one(db, s) == job
    row = db.execute("SELECT status, result FROM jobs WHERE id = ?", [job]).fetchone()
    assert row[0] == "done", row[1]
    op = compute_stats(db)["per_site"]["ice hall"]["operating_point"]
    assert op["rule"] == "recall", op
    assert op["recall_lower"] >= 0.5 and op["runs_redetected"] == 1
    det = db.execute("SELECT params FROM detections WHERE active = 1").fetchone()[0]
    assert f'"threshold": {op["threshold"]}' in det
    assert {
        r["id"]: r["sample_share"]
        for r in db.query("SELECT id, sample_share FROM items WHERE kind = 'audit' AND active = 1")
    } == audits
    assert len(current_labels(db)) == labels
    assert not db.execute("SELECT COUNT(*) FROM leases WHERE item_id = ?", [held]).fetchone()[0]
    assert not db.execute("SELECT active FROM items WHERE id = ?", [held]).fetchone()[0]
    run_id = db.execute("SELECT id FROM runs").fetchone()[0]
    again = detect_and_queue(db, s, run_id)  # later detections use the threshold
    params = db.execute(
        "SELECT params FROM detections WHERE id = ?", [again["detection_id"]]
    ).fetchone()[0]
    assert f'"threshold": {op["threshold"]}' in params and again["audits"] == 0


def test_a_csv_import_of_audited_slips_queues_the_operating_point(labelled):
    from prepare.jobs import recalibrate_sites
    from prepare.review import import_csv

    s, db = labelled
    states = [i for i in item_states(db) if i["kind"] == "audit"]
    slipped = sum(i["verdict"] == "slip" for i in states)
    clear = next(i for i in states if i["verdict"] != "slip")
    s = dataclasses.replace(s, min_audited_slips=slipped + 1)
    assert recalibrate_sites(db, s) == []  # one audited slip short
    run_id = db.execute("SELECT run_id FROM items WHERE id = ?", [clear["id"]]).fetchone()[0]
    import_csv(
        db,
        f"run_id,start_ns,end_ns,verdict\n{run_id},{clear['start_ns']},"
        f"{clear['start_ns'] + 10**8},slip\n",
    )
    jobs = recalibrate_sites(db, s)
    assert len(jobs) == 1 and recalibrate_sites(db, s) == []
    assert (
        db.execute("SELECT json_extract(params, '$.site') FROM jobs WHERE id = ?", jobs).fetchone()[
            0
        ]
        == "ice hall"
    )
