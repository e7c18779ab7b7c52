"""Which slip labels are final, and their spans, read as slip labels only.

A slip label is final when a lead or an import gave it, or when the annotators agreed: an
item it covers has the verdict slip, or it covers no item. Items are found by bisection
(:class:`Covering`), not by a scan of every item per label.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterator
from typing import Any

import sqlite_utils

from prepare.review._labels import event_dict
from prepare.review._records import LabelEvent
from prepare.review._spans import spans_of
from prepare.review._states import item_states

_SLIPS = (
    "FROM label_events e JOIN labels_in_force f ON f.event_id = e.id "
    "WHERE e.verdict = 'slip' ORDER BY e.id"
)


def confirmed_slips(db: sqlite_utils.Database) -> list[LabelEvent]:
    """Slip labels that are final: a lead's or an import, or agreed by every annotator (an
    annotator's slip label counts when an item it covers has the verdict slip, or when it
    covers no item)."""
    covers = Covering(item_states(db))
    out: list[LabelEvent] = []
    for batch in _final(db, covers, "e.*"):
        spans = spans_of(db, [lab["id"] for lab in batch])
        out.extend(event_dict(lab, spans.get(lab["id"])) for lab in batch)
    return out


class Covering:
    """The active items of each run by start, to find those a range overlaps by bisection
    (items are at most a few seconds long)."""

    def __init__(self, items: list[dict[str, Any]]) -> None:
        self.runs: dict[int, list[dict[str, Any]]] = {}
        for item in sorted(items, key=lambda i: i["start_ns"]):
            self.runs.setdefault(item["run_id"], []).append(item)
        self.starts = {r: [i["start_ns"] for i in its] for r, its in self.runs.items()}
        self.reach = max((i["end_ns"] - i["start_ns"] for i in items), default=0)

    def overlapping(self, run_id: int, a: int, b: int) -> list[dict[str, Any]]:
        starts = self.starts.get(run_id, [])
        lo = bisect.bisect_right(starts, a - self.reach)
        hi = bisect.bisect_left(starts, b)
        return [i for i in self.runs.get(run_id, [])[lo:hi] if i["end_ns"] > a]

    def confirms(self, lab: dict[str, Any]) -> bool:
        """An annotator's slip label is confirmed by an item it covers whose verdict is
        slip, or by covering none."""
        covering = self.overlapping(lab["run_id"], lab["start_ns"], lab["end_ns"])
        return not covering or any(i["verdict"] == "slip" for i in covering)


def _final(db: sqlite_utils.Database, covers: Covering, columns: str) -> Iterator[list]:
    """The final slip labels' rows (``columns`` of ``e``), 500 at a time."""
    rows = db.execute(f"SELECT {columns} {_SLIPS}")
    names = [d[0] for d in rows.description]
    batch: list[dict[str, Any]] = []
    for values in rows:
        lab = dict(zip(names, values))
        if lab["role"] in ("lead", "import") or covers.confirms(lab):
            batch.append(lab)
        if len(batch) == 500:
            yield batch
            batch = []
    if batch:
        yield batch


def confirmed_spans(
    db: sqlite_utils.Database, items: list[dict[str, Any]] | None = None
) -> dict[int, list[tuple[int, int]]]:
    """Each run's confirmed slips as ``(onset_ns, offset_ns)`` spans: what training reads,
    without a record per label (a million labels fit in tens of MB). ``items``: the
    :func:`item_states` the caller has already read."""
    covers = Covering(item_states(db) if items is None else items)
    out: dict[int, list[tuple[int, int]]] = {}
    for batch in _final(db, covers, "e.id, e.run_id, e.start_ns, e.end_ns, e.role"):
        spans = spans_of(db, [lab["id"] for lab in batch])
        for lab in batch:
            out.setdefault(lab["run_id"], []).extend(
                (s["onset_ns"], s["offset_ns"]) for s in spans.get(lab["id"], [])
            )
    return out
