"""The review budget: a queue that never floods. Candidates go in by their peak while the
items' ticks stay within budget; the rest wait as a second tier that a lead releases."""

import dataclasses

import numpy as np
from helpers import local_client, token
from hypothesis import given, settings
from hypothesis import strategies as st

from prepare.api import create_app
from prepare.detect import effort_reduction, get_detection, inside
from prepare.detect._budget import within_budget
from prepare.ingest import get_run, ingest_file, load_arrays
from prepare.jobs import detect_and_queue

T = np.arange(1000, dtype=np.int64) * 10


@st.composite
def _items(draw):
    """Disjoint items over T, each with a score."""
    cuts = sorted(set(draw(st.lists(st.integers(0, 9990), min_size=2, max_size=40))))
    pairs = list(zip(cuts[::2], cuts[1::2]))
    return [(a, b, draw(st.floats(0, 5))) for a, b in pairs if b > a]


@settings(max_examples=200, deadline=None)
@given(_items(), st.floats(0, 0.99))
def test_the_first_tier_keeps_the_budget_and_outranks_the_second(items, budget):
    first, held = within_budget(T, items, budget)
    assert sorted(first + held) == sorted(items)
    assert effort_reduction(T, first) >= budget - 1e-9
    if first and held:
        assert min(s for *_, s in first) >= max(s for *_, s in held)
    if budget == 0:
        assert held == []


def test_a_flooding_operating_point_keeps_the_budget_and_audits_stay_outside_both(
    db, settings, make_mcap
):
    # many audits, a sharp check; a tight budget, which the synthetic log floods
    settings = dataclasses.replace(settings, audit_share=0.5, min_effort_reduction=0.9)
    run = ingest_file(db, settings, make_mcap(3000)).run  # a minute
    out = detect_and_queue(db, settings, run.id, threshold=0.0)  # every peak a candidate
    det = get_detection(db, run.id)
    assert out["held"] == len(det.held) > 0
    assert det.effort_reduction >= settings.min_effort_reduction
    assert det.params["budget"]["held"] == len(det.held)
    audits = [
        (r[0], r[1]) for r in db.execute("SELECT start_ns, end_ns FROM items WHERE kind = 'audit'")
    ]
    assert len(audits) >= 5
    tiers = sorted(det.spans + [(i["start_ns"], i["end_ns"], i["score"]) for i in det.held])
    for a, b in audits:
        assert not inside(np.arange(a, b, 10_000_000), tiers).any()


def test_a_lead_releases_the_second_tier_and_an_annotator_cannot(labelled):
    settings, db = labelled
    detect_and_queue(db, settings, 1, threshold=0.0)
    before = get_detection(db, 1)
    app = create_app(settings)
    annotator = local_client(
        app, headers={"Authorization": f"Bearer {token(settings, 'annotator')}"}
    )
    assert annotator.post("/api/runs/1/release").status_code == 403
    lead = local_client(app, headers={"Authorization": f"Bearer {token(settings, 'lead')}"})
    r = lead.post("/api/runs/1/release")
    assert r.status_code == 200, r.text
    after = r.json()
    assert after["held"] == [] and len(after["items"]) == len(before.items) + len(before.held)
    t = np.asarray(load_arrays(settings.data_dir, get_run(db, 1)).tick_t_ns)
    spans = [(i["start_ns"], i["end_ns"]) for i in after["items"]]
    assert abs(after["effort_reduction"] - effort_reduction(t, sorted(spans))) < 1e-9
    served = db.execute(
        "SELECT COUNT(*) FROM items WHERE run_id = 1 AND kind = 'anomaly' AND active = 1"
    ).fetchone()[0]
    assert served == len(after["items"])
    assert lead.post("/api/runs/1/release").json()["items"] == after["items"]  # nothing waits
