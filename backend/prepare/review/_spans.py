"""Slip spans: every slip a slip label records, each with its onset, offset and legs."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable, Sequence

import sqlite_utils

from prepare.errors import BadLabel
from prepare.records import JsonInt
from prepare.review._records import Leg, Span
from prepare.robot import LEGS

ONSET_SLACK_NS = 1_000_000_000  # a slip may reach up to 1 s beyond its item's edges


@dataclasses.dataclass(frozen=True)
class SpanIn:
    """One slip as submitted: ``[onset_ns, offset_ns)`` on the log's clock, and the legs
    that slipped (none named: not said)."""

    onset_ns: JsonInt
    offset_ns: JsonInt
    legs: tuple[Leg, ...] = ()


def check_spans(spans: Sequence[SpanIn], start: int, end: int) -> list[Span]:
    """The spans sorted by onset, each inside the item's slack, none overlapping another;
    BadLabel naming the first that is not."""
    out: list[Span] = []
    for s in sorted(spans, key=lambda s: (s.onset_ns, s.offset_ns)):
        bad_legs = [leg for leg in s.legs if leg not in LEGS]
        if bad_legs:
            raise BadLabel(f"legs {bad_legs} are not among {', '.join(LEGS)}")
        if s.offset_ns <= s.onset_ns:
            raise BadLabel(f"offset_ns={s.offset_ns} must be after onset_ns={s.onset_ns}")
        if s.onset_ns < start - ONSET_SLACK_NS or s.offset_ns > end + ONSET_SLACK_NS:
            raise BadLabel(
                f"the slip [{s.onset_ns}, {s.offset_ns}) reaches more than 1 s beyond the "
                f"item [{start}, {end})"
            )
        if out and s.onset_ns < out[-1]["offset_ns"]:
            raise BadLabel(
                f"the slips [{out[-1]['onset_ns']}, {out[-1]['offset_ns']}) and "
                f"[{s.onset_ns}, {s.offset_ns}) overlap: one slip is one span"
            )
        out.append(Span(onset_ns=s.onset_ns, offset_ns=s.offset_ns, legs=sorted(set(s.legs))))
    return out


def store_spans(db: sqlite_utils.Database, event_id: int, spans: Iterable[Span]) -> None:
    db.conn.executemany(
        "INSERT INTO label_spans (event_id, onset_ns, offset_ns, legs) VALUES (?, ?, ?, ?)",
        [(event_id, s["onset_ns"], s["offset_ns"], json.dumps(s["legs"])) for s in spans],
    )


def spans_of(db: sqlite_utils.Database, event_ids: Sequence[int]) -> dict[int, list[Span]]:
    """The spans of each event, by onset (events without spans are left out)."""
    out: dict[int, list[Span]] = {}
    ids = list(event_ids)
    for k in range(0, len(ids), 500):  # under SQLite's limit of bound parameters
        chunk = ids[k : k + 500]
        rows = db.execute(
            "SELECT event_id, onset_ns, offset_ns, legs FROM label_spans WHERE event_id IN "
            f"({', '.join('?' * len(chunk))}) ORDER BY event_id, onset_ns",
            chunk,
        ).fetchall()
        for event_id, onset, offset, legs in rows:
            out.setdefault(event_id, []).append(
                Span(onset_ns=onset, offset_ns=offset, legs=json.loads(legs))
            )
    return out


def extent(spans: Sequence[Span]) -> tuple[int | None, int | None, list[Leg]]:
    """The first onset, the last offset and the legs of any span (None, None, [] for none)."""
    if not spans:
        return None, None, []
    legs = sorted({leg for s in spans for leg in s["legs"]})
    return spans[0]["onset_ns"], max(s["offset_ns"] for s in spans), legs
