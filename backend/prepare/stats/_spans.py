"""Slips counted as spans, how well two annotators' spans overlap, and the conflicts of a
slip span with a neighbouring item labelled no slip."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import sqlite_utils

from prepare.review import Covering, Span, deciding_label


def slips_of(item: Mapping[str, Any], spans: Mapping[int, list[Span]]) -> int:
    """The slips an item with a slip verdict holds: the spans of its deciding label (the
    newest final one, else the newest slip label of an annotator)."""
    if item["verdict"] != "slip":
        return 0
    deciding = deciding_label(item)
    if deciding is None:  # agreed without a slip label of its own: one slip
        return 1
    return max(1, len(spans.get(deciding["id"], [])))


def overlap(a: Sequence[Span], b: Sequence[Span]) -> float:
    """Intersection over union of the time two span lists cover (1.0: the same slips)."""
    both = sum(
        max(0, min(x["offset_ns"], y["offset_ns"]) - max(x["onset_ns"], y["onset_ns"]))
        for x in a
        for y in b
    )
    total = sum(s["offset_ns"] - s["onset_ns"] for s in (*a, *b)) - both
    return both / total if total > 0 else 1.0


MAX_CONFLICTS = 100  # listed; the rest counted (an import of slips under no-slip items)
SLACK_NS = 1_000_000_000  # a span reaches at most this far past its label's range


_NEAR = (
    "SELECT f.event_id, f.run_id, f.start_ns, f.end_ns, f.role, s.onset_ns, s.offset_ns "
    "FROM labels_in_force f JOIN label_spans s ON s.event_id = f.event_id "
    "JOIN label_events e ON e.id = f.event_id WHERE f.run_id = ? AND f.start_ns > ? "
    "AND f.start_ns < ? AND f.end_ns > ? AND s.onset_ns < ? AND s.offset_ns > ? "
    "AND e.verdict = 'slip'"
)


def conflicts(db: sqlite_utils.Database, items: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Each confirmed slip span that reaches into an item whose verdict is no slip (the
    slip wins on the ticks they share, and a lead should look at both): the first
    ``MAX_CONFLICTS`` by run and onset, and how many in all. Read near each no-slip item
    through the labels' range index, not over every slip label."""
    covers = Covering([dict(i) for i in items])
    reach = db.execute("SELECT COALESCE(MAX(end_ns - start_ns), 0) FROM labels_in_force")
    longest = reach.fetchone()[0] + 2 * SLACK_NS
    found: list[dict[str, Any]] = []
    total = 0
    for item in (i for i in items if i["verdict"] == "no_slip"):
        a, b = item["start_ns"], item["end_ns"]
        near = [item["run_id"], a - longest, b + SLACK_NS, a - SLACK_NS, b, a]
        mine = [
            (event, run, onset, offset)
            for event, run, start, end, role, onset, offset in db.execute(_NEAR, near)
            if role in ("lead", "import")
            or covers.confirms({"run_id": run, "start_ns": start, "end_ns": end})
        ]
        total += len(mine)
        found = sorted(found + [_conflict(r, item) for r in mine], key=_order)[:MAX_CONFLICTS]
    return {"listed": found, "total": total}


def _conflict(row: tuple, item: Mapping[str, Any]) -> dict[str, Any]:
    event, run, onset, offset = row
    shared = min(offset, item["end_ns"]) - max(onset, item["start_ns"])
    return {
        "run_id": run,
        "label_id": event,
        "item_id": item["id"],
        "onset_ns": onset,
        "offset_ns": offset,
        "shared_ns": shared,
    }


def _order(c: Mapping[str, Any]) -> tuple:
    return (c["run_id"], c["onset_ns"], c["label_id"], c["item_id"])
