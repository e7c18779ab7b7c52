"""The annotation queue: claim the next item with a lease, release it, adjudicate.

Two annotators never hold the same item (one lease row per item, claimed inside
``BEGIN IMMEDIATE``); an expired lease frees the item. Items are compared with
labels by time range, so labels given before a re-detection still count.
"""

from __future__ import annotations

import random
import time
from typing import Any, Literal, cast

import sqlite_utils

from prepare.db import transaction
from prepare.errors import BadRequest, NotFound
from prepare.review._records import ClaimedItem, ItemState
from prepare.review._states import item_states

Order = Literal["score", "time", "random", "uncertainty"]
ORDERS: dict[str, str] = {
    "score": "i.score DESC, i.id",
    "time": "i.run_id, i.start_ns",
    "random": "i.rank_random",
    "uncertainty": "CASE WHEN i.p_slip IS NULL THEN 1 ELSE 0 END, ABS(i.p_slip - 0.5), "
    "i.score DESC",
}

# A label overlaps an item when their ranges meet. The lower bound on c.start_ns (the longest
# label range back from the item) is implied by the others; it is there so the range index
# scans only the labels near the item, not every earlier one of the run.
_OVERLAP = (
    "c.run_id = i.run_id AND c.start_ns < i.end_ns AND c.end_ns > i.start_ns AND "
    "c.start_ns > i.start_ns - (SELECT COALESCE(MAX(end_ns - start_ns), 0) "
    "FROM label_events)"
)
_LABELLERS = f"(SELECT COUNT(DISTINCT c.annotator) FROM labels_in_force c WHERE {_OVERLAP})"


def next_item(
    db: sqlite_utils.Database,
    *,
    annotator: str,
    order: str = "score",
    run_id: int | None = None,
    site: str | None = None,
    lease_s: float = 600.0,
) -> ClaimedItem | None:
    """Claim the next item for ``annotator`` (or the one they hold already); None if none left.

    In the score and uncertainty orders the blind audits (score 0, no p_slip) would all come
    last and so give themselves away: there each claim serves an audit with the chance
    ``audits / items`` left for this annotator, so the audits take uniformly random places in
    the served order, and among themselves their random order (the recall estimate takes the
    reviewed audits for a random sample of them)."""
    if order not in ORDERS:
        raise BadRequest(f"order {order!r} is not one of {', '.join(ORDERS)}")
    now = time.time()
    args = [run_id, run_id, site, site, now, annotator, annotator]
    kind = _kind_to_serve(db, args, annotator, now) if order in _SPREAD else ""
    # Pick outside the write lock (a read, which WAL lets run beside writers), then claim
    # inside it after checking the one item again: holding the lock for the whole ordered
    # search made 20 annotators queue behind each other's searches.
    ranked = ORDERS["random"] if kind == "audit" else ORDERS[order]
    pick = (
        f"SELECT i.id, i.run_id, i.start_ns, i.end_ns FROM {_FREE} {_KIND_FILTERS[kind]} ORDER BY "
        "EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id AND l.annotator = ? AND "
        f"l.expires_at > ?) DESC, {ranked} LIMIT 1"
    )
    for _ in range(3):
        row = db.execute(pick, [*args, annotator, now]).fetchone()
        if row is None:
            return None
        with transaction(db):
            if db.execute(f"SELECT 1 FROM {_FREE} AND i.id = ?", [*args, row[0]]).fetchone():
                return _claim(db, row, annotator, now, lease_s)
    with transaction(db):  # lost three races: search where nobody can overtake
        row = db.execute(pick, [*args, annotator, now]).fetchone()
        return None if row is None else _claim(db, row, annotator, now, lease_s)


# The items an annotator may claim now; parameters: run_id x2, site x2, now, annotator x2.
_FREE = f"""items i JOIN runs r ON r.id = i.run_id
    WHERE i.active = 1 AND (? IS NULL OR i.run_id = ?) AND (? IS NULL OR r.site = ?)
      AND NOT EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id
                      AND l.expires_at > ? AND l.annotator != ?)
      AND NOT EXISTS (SELECT 1 FROM labels_in_force c WHERE {_OVERLAP}
                      AND (c.annotator = ? OR c.role IN ('lead', 'import')))
      AND {_LABELLERS} < i.needs_labels"""


_SPREAD = ("score", "uncertainty")  # the orders that would put every audit last
_KIND_FILTERS = {"": "", "audit": "AND i.kind = 'audit'", "other": "AND i.kind != 'audit'"}


def _kind_to_serve(db, args: list, annotator: str, now: float) -> str:
    """ "audit", "other" or "" (either: the one this annotator holds, or no audit left).
    The draw is seeded by the annotator and what is left, so a queue replays the same."""
    held = db.execute(
        f"SELECT 1 FROM {_FREE} AND EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id "
        "AND l.annotator = ? AND l.expires_at > ?)",
        [*args, annotator, now],
    ).fetchone()
    if held:
        return ""
    audits, total = db.execute(
        f"SELECT COALESCE(SUM(i.kind = 'audit'), 0), COUNT(*) FROM {_FREE}", args
    ).fetchone()
    if audits == 0:
        return ""
    draw = random.Random(f"{annotator}\x1f{audits}\x1f{total}").random()
    return "audit" if draw < audits / total else "other"


def items_left(db: sqlite_utils.Database, *, annotator: str) -> dict[int, int]:
    """{run_id: the items ``annotator`` would be served from it now}, audits included: the
    very items :func:`next_item` picks from, so the count reaches 0 when the queue does."""
    rows = db.execute(
        f"SELECT i.run_id, COUNT(*) FROM {_FREE} GROUP BY i.run_id",
        [None, None, None, None, time.time(), annotator, annotator],
    ).fetchall()
    return {int(r): int(n) for r, n in rows}


def _claim(db, row, annotator: str, now: float, lease_s: float) -> ClaimedItem:
    db.execute(
        "INSERT INTO leases (item_id, annotator, claimed_at, expires_at) "
        "VALUES (?, ?, ?, ?) ON CONFLICT(item_id) DO UPDATE SET annotator = excluded."
        "annotator, claimed_at = CASE WHEN leases.annotator = excluded.annotator AND "
        "leases.expires_at > ? THEN leases.claimed_at ELSE excluded.claimed_at END, "
        "expires_at = excluded.expires_at",
        [row[0], annotator, now, now + lease_s, now],
    )
    return {
        "id": row[0],
        "run_id": row[1],
        "start_ns": row[2],
        "end_ns": row[3],
        "lease_expires_at": now + lease_s,
    }


def release(db: sqlite_utils.Database, item_id: int, *, annotator: str) -> bool:
    """Give an item back; True if the annotator held it."""
    cur = db.execute("DELETE FROM leases WHERE item_id = ? AND annotator = ?", [item_id, annotator])
    return cur.rowcount > 0


def get_item(db: sqlite_utils.Database, item_id: int) -> dict[str, Any]:
    """One review item as a row dict; NotFound when there is none."""
    rows = list(db.query("SELECT * FROM items WHERE id = ?", [item_id]))
    if not rows:
        raise NotFound(f"item {item_id} does not exist", item_id=item_id)
    return rows[0]


def adjudication_queue(db: sqlite_utils.Database) -> list[ItemState]:
    """Double-labelled items whose annotators disagree and no lead has decided."""
    return [
        cast(ItemState, {k: v for k, v in i.items() if k != "rank_random"})
        for i in item_states(db)
        if i["verdict"] == "disputed"
    ]
