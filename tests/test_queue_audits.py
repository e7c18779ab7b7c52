"""Blind audits take uniformly random places in each annotator's served order (the score and
uncertainty orders once served every audit last, which gave them away), and among themselves
keep their random order, which the recall estimate assumes."""

import pytest
from scipy import stats

from prepare.detect import _store
from prepare.ingest import ingest_file
from prepare.review import LabelIn, add_audits_and_doubles, next_item, submit

S = 1_000_000_000
ANNOTATORS = ("ann", "bob", "cat", "dan", "eve")


@pytest.fixture
def queue(db, settings, make_mcap):
    """40 anomaly items of falling score in the first 80 s of a 300 s run, 10% of the normal
    windows as audits, every item open to all five annotators."""
    run = ingest_file(db, settings, make_mcap(15000)).run
    t0 = run.start_ns
    found = [(t0 + 2 * k * S, t0 + (2 * k + 1) * S, 40.0 - k) for k in range(40)]
    det = _store(db, run.id, "manual", {}, 1000, 84, found)
    added = add_audits_and_doubles(db, det, audit_share=0.1, double_share=0.0, seed=3)
    assert added["audits"] >= 20
    db.execute("UPDATE items SET needs_labels = 10")
    return db


def _served(db, annotator: str, order: str) -> list[tuple[str, float]]:
    """(kind, rank_random) of each item in the order ``annotator`` is served them."""
    out = []
    while (item := next_item(db, annotator=annotator, order=order)) is not None:
        out.append(
            db.execute("SELECT kind, rank_random FROM items WHERE id = ?", [item["id"]]).fetchone()
        )
        submit(db, LabelIn("no_slip", item_id=item["id"]), annotator=annotator)
    return out


@pytest.mark.parametrize("order", ["score", "uncertainty"])
def test_audits_are_spread_like_uniform_ranks(queue, order):
    audit_ranks, other_ranks = [], []
    for who in ANNOTATORS:
        served = _served(queue, who, order)
        n = len(served)
        ranks = [(k + 0.5) / n for k, (kind, _) in enumerate(served) if kind == "audit"]
        audit_ranks += ranks
        other_ranks += [(k + 0.5) / n for k, (kind, _) in enumerate(served) if kind != "audit"]
        assert min(ranks) < 0.5  # some in the first half (all 4 of 4 came last before)
        # among themselves the audits keep their random order
        draws = [r for kind, r in served if kind == "audit"]
        assert draws == sorted(draws)
    assert 0.35 < sum(audit_ranks) / len(audit_ranks) < 0.65  # was 0.92 of the queue
    assert stats.kstest(audit_ranks, "uniform").pvalue > 0.01
    assert stats.mannwhitneyu(audit_ranks, other_ranks).pvalue > 0.01


def test_the_anomaly_items_keep_their_order_around_the_audits(queue):
    served = _served(queue, "ann", "score")
    scores = [r for kind, r in served if kind != "audit"]
    assert len(scores) == 40
    rows = queue.execute(
        "SELECT rank_random FROM items WHERE kind != 'audit' ORDER BY score DESC, id"
    ).fetchall()
    assert scores == [r[0] for r in rows]


def test_the_held_item_comes_back_whatever_the_draw(queue):
    first = next_item(queue, annotator="ann")
    assert all(next_item(queue, annotator="ann")["id"] == first["id"] for _ in range(5))
