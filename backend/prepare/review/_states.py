"""What every item's labels come to: its verdict (or "disputed"), whether it is reviewed,
and the labels that decide it, read near each item through the range index.

An item's outcome needs its annotators' labels and its newest final one (a lead's or an
import), not every import on its range: a database of 953,000 imported labels once made the
stats load them all (3.6 GB, then a MemoryError). So each item reads the keys of the labels
in force that overlap it (``labels_in_force``, which its range index covers) and keeps
those; the kept labels' rows are read afterwards, a few hundred at a time.
"""

from __future__ import annotations

from typing import Any

import sqlite_utils

from prepare.db import id_chunks

LONG_NS = 60_000_000_000  # labels longer than this are few, and looked at apart
FINAL = ("lead", "import")


def item_states(db: sqlite_utils.Database, *, run_id: int | None = None) -> list[dict[str, Any]]:
    """Every active item with its labels' outcome: verdict (or 'disputed'), reviewed, and
    its deciding labels (every annotator's, and the newest final one) in id order."""
    items = list(
        db.query(
            "SELECT i.*, r.site FROM items i JOIN runs r ON r.id = i.run_id "
            "WHERE i.active = 1 AND (? IS NULL OR i.run_id = ?) ORDER BY i.id",
            [run_id, run_id],
        )
    )
    reach, long = _reach(db)
    kept = {item["id"]: _deciding_keys(db, item, reach, long) for item in items}
    rows = _rows(db, sorted({k for ids in kept.values() for k in ids}))
    for item in items:
        labels = [rows[k] for k in kept[item["id"]] if k in rows]
        item.update(_outcome(labels, item["needs_labels"]))
    return items


def _reach(db: sqlite_utils.Database) -> tuple[int, list[tuple]]:
    """The longest label up to LONG_NS, and the labels past it (run, start, end, id, who,
    role): an item's labels start at most that far before it, or are among those."""
    reach = db.execute(
        "SELECT COALESCE(MAX(end_ns - start_ns), 0) FROM labels_in_force "
        "WHERE end_ns - start_ns <= ?",
        [LONG_NS],
    ).fetchone()[0]
    long = db.execute(
        "SELECT run_id, start_ns, end_ns, event_id, annotator, role FROM labels_in_force "
        "WHERE end_ns - start_ns > ?",
        [LONG_NS],
    ).fetchall()
    return reach, long


def _deciding_keys(db, item: dict[str, Any], reach: int, long: list[tuple]) -> list[int]:
    """The ids of an item's annotator labels and of its newest final label, in id order;
    summed up in SQL (an item under an import can have thousands of labels)."""
    a, b = item["start_ns"], item["end_ns"]
    final, mine = db.execute(
        "SELECT MAX(CASE WHEN role IN ('lead', 'import') THEN event_id END), "
        "group_concat(CASE WHEN role NOT IN ('lead', 'import') THEN event_id END) "
        "FROM labels_in_force WHERE run_id = ? AND start_ns > ? AND start_ns < ? "
        "AND end_ns > ? AND end_ns - start_ns <= ?",
        [item["run_id"], a - reach - 1, b, a, LONG_NS],
    ).fetchone()
    keys = [int(k) for k in (mine or "").split(",") if k]
    run = item["run_id"]
    for r, s, e, k, _who, role in long:
        if r == run and s < b and e > a:
            if role in FINAL:
                final = k if final is None else max(final, k)
            else:
                keys.append(k)
    return sorted(keys + ([final] if final is not None else []))


def _rows(db: sqlite_utils.Database, ids: list[int]) -> dict[int, dict[str, Any]]:
    out: dict[int, dict[str, Any]] = {}
    for chunk, marks in id_chunks(ids):
        for row in db.query(f"SELECT * FROM label_events WHERE id IN ({marks})", chunk):
            out[row["id"]] = row
    return out


def _outcome(labels: list[dict], needs: int) -> dict[str, Any]:
    final = [c for c in labels if c["role"] in FINAL]
    if final:
        return {
            "reviewed": True,
            "verdict": max(final, key=lambda c: c["id"])["verdict"],
            "labels": labels,
        }
    annotators = {c["annotator"] for c in labels}
    if len(annotators) < needs:
        return {"reviewed": False, "verdict": None, "labels": labels}
    verdicts = {c["verdict"] for c in labels}
    verdict = verdicts.pop() if len(verdicts) == 1 else "disputed"
    return {"reviewed": verdict != "disputed", "verdict": verdict, "labels": labels}
