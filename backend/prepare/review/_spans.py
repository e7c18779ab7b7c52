"""Slip spans: every slip a slip label records, each with its onset, offset and legs."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Sequence

import sqlite_utils

from prepare.db import id_chunks
from prepare.errors import BadLabel
from prepare.records import JsonInt
from prepare.review._records import Leg, Span
from prepare.robot import LEGS

ONSET_SLACK_NS = 1_000_000_000  # a slip may reach up to 1 s beyond its item's edges
MIN_SPAN_NS = 30_000_000  # the slip definition's shortest slip: a shorter span is a slip of none


@dataclasses.dataclass(frozen=True)
class SpanLimits:
    """How long a label's range may be and how many spans it may hold: a free range at most
    ``max_range_s`` (PREPARE_MAX_RANGE_S), and spans at most ``max_spans``
    (PREPARE_MAX_SPANS; 0: as many as fit, disjoint, of at least 30 ms, in the longest
    range and its slack). A label of 200,000 spans once made the stats take 24 s."""

    max_range_s: float = 120.0
    max_spans: int = 0

    @property
    def spans(self) -> int:
        fit = math.ceil((self.max_range_s * 1e9 + 2 * ONSET_SLACK_NS) / MIN_SPAN_NS)
        return min(self.max_spans, fit) if self.max_spans else fit

    @classmethod
    def of(cls, settings) -> SpanLimits:
        return cls(settings.max_range_s, settings.max_spans)

    def check_range(self, start: int, end: int) -> None:
        if end - start > self.max_range_s * 1e9:
            raise BadLabel(
                f"the range [{start}, {end}) is {(end - start) / 1e9:.3f} s long; a label's "
                f"range is at most {self.max_range_s:g} s (PREPARE_MAX_RANGE_S)",
                max_range_s=self.max_range_s,
            )


@dataclasses.dataclass(frozen=True)
class SpanIn:
    """One slip as submitted: ``[onset_ns, offset_ns)`` on the log's clock, and the legs
    that slipped (none named: not said)."""

    onset_ns: JsonInt
    offset_ns: JsonInt
    legs: tuple[Leg, ...] = ()


DEFAULT_LIMITS = SpanLimits()


def check_spans(
    spans: Sequence[SpanIn], start: int, end: int, limits: SpanLimits = DEFAULT_LIMITS
) -> list[Span]:
    """The spans sorted by onset, each of at least 30 ms inside the item's slack, none
    overlapping another, at most ``limits.spans``; BadLabel naming the first that is not."""
    if len(spans) > limits.spans:
        raise BadLabel(
            f"{len(spans)} slip spans; a label holds at most {limits.spans} (PREPARE_MAX_SPANS)",
            spans=len(spans),
            max_spans=limits.spans,
        )
    out: list[Span] = []
    for s in sorted(spans, key=lambda s: (s.onset_ns, s.offset_ns)):
        bad_legs = [leg for leg in s.legs if leg not in LEGS]
        if bad_legs:
            raise BadLabel(f"legs {bad_legs} are not among {', '.join(LEGS)}")
        if s.offset_ns <= s.onset_ns:
            raise BadLabel(f"offset_ns={s.offset_ns} must be after onset_ns={s.onset_ns}")
        if s.offset_ns - s.onset_ns < MIN_SPAN_NS:
            raise BadLabel(
                f"the slip [{s.onset_ns}, {s.offset_ns}) lasts "
                f"{(s.offset_ns - s.onset_ns) / 1e6:g} ms; a slip lasts at least 30 ms"
            )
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


def over_bounds(db: sqlite_utils.Database, limits: SpanLimits) -> dict[str, int]:
    """Labels in force stored before the bounds that break them (kept as they are): with more
    spans than ``limits.spans``, a span under 30 ms, a free range over ``max_range_s``."""
    many = db.execute(
        "SELECT COUNT(*) FROM (SELECT s.event_id FROM label_spans s JOIN current_labels c "
        "ON c.id = s.event_id GROUP BY s.event_id HAVING COUNT(*) > ?)",
        [limits.spans],
    ).fetchone()[0]
    short = db.execute(
        "SELECT COUNT(DISTINCT s.event_id) FROM label_spans s JOIN current_labels c "
        "ON c.id = s.event_id WHERE s.offset_ns - s.onset_ns < ?",
        [MIN_SPAN_NS],
    ).fetchone()[0]
    long = db.execute(
        "SELECT COUNT(*) FROM current_labels WHERE item_id IS NULL AND end_ns - start_ns > ?",
        [int(limits.max_range_s * 1e9)],
    ).fetchone()[0]
    return {"too_many_spans": many, "short_spans": short, "long_ranges": long}


def store_spans(db: sqlite_utils.Database, event_id: int, spans: Iterable[Span]) -> None:
    db.conn.executemany(
        "INSERT INTO label_spans (event_id, onset_ns, offset_ns, legs) VALUES (?, ?, ?, ?)",
        [(event_id, s["onset_ns"], s["offset_ns"], json.dumps(s["legs"])) for s in spans],
    )


def spans_of(db: sqlite_utils.Database, event_ids: Sequence[int]) -> dict[int, list[Span]]:
    """The spans of each event, by onset (events without spans are left out)."""
    out: dict[int, list[Span]] = {}
    ids = sorted(set(event_ids))  # a label on two items is asked for twice
    for chunk, marks in id_chunks(ids):
        rows = db.execute(
            "SELECT event_id, onset_ns, offset_ns, legs FROM label_spans WHERE event_id IN "
            f"({marks}) ORDER BY event_id, onset_ns",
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
