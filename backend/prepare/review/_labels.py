"""Label events: append-only; the current label is the newest event no undo took back."""

from __future__ import annotations

import dataclasses
import json
import sqlite3
import time
from typing import Annotated, Any, cast

import sqlite_utils
from annotated_types import Interval
from pydantic import BeforeValidator, Field, StrictBool

from prepare.db import insert_row, transaction, utcnow
from prepare.errors import BadLabel, Conflict, Forbidden, NotFound
from prepare.records import JsonInt, json_integer
from prepare.review._records import VERDICTS, LabelEvent, Leg, Span, Verdict
from prepare.review._spans import (
    DEFAULT_LIMITS,
    SpanIn,
    SpanLimits,
    check_spans,
    extent,
    spans_of,
    store_spans,
)

LEASE_BACK_S = 600.0  # an undo gives the item back to its annotator this long
MS = "Time spent, as the page measured it"


@dataclasses.dataclass(frozen=True)
class LabelIn:
    """A label as submitted: on an item (``item_id``) or, for a lead or an import, on a free
    range of a run (``free_range`` true, with ``run_id``, ``start_ns``, ``end_ns``). The
    free range is said in a field of its own so that a page whose item has gone (an emptied
    queue) cannot label the range it last showed by accident. Times in ns on the log's clock.

    A slip label lists its slips in ``spans``. ``onset_ns``, ``offset_ns`` and ``legs``
    are the one-slip shorthand (of labels written before spans): they make one span, and
    none of them makes one over the whole range.

    The one declaration of the label body: the API validates requests against these types
    and bounds (pydantic reads them), and :func:`submit` checks the rest against the item.
    """

    verdict: Verdict
    item_id: JsonInt | None = None
    free_range: StrictBool = False
    run_id: JsonInt | None = None
    start_ns: JsonInt | None = None
    end_ns: JsonInt | None = None
    onset_ns: JsonInt | None = None
    offset_ns: JsonInt | None = None
    legs: tuple[Leg, ...] = ()
    spans: tuple[SpanIn, ...] = ()
    comment: Annotated[str, Field(max_length=2000)] = ""
    # JsonInt with the bound before the validator, or the schema shows it raw
    client_ms: (
        Annotated[int, Interval(ge=0), BeforeValidator(json_integer), Field(description=MS)] | None
    ) = None  # JsonInt: `false` is no number of milliseconds
    idempotency_key: Annotated[str | None, Field(max_length=200)] = None


def _range(db, label: LabelIn) -> tuple[int, int, int, int | None]:
    """(run_id, start_ns, end_ns, item_id) the label is about."""
    if label.item_id is not None and label.free_range:
        raise BadLabel("a label is on an item (item_id) or on a free range (free_range), not both")
    if label.item_id is not None:
        rows = list(
            db.query("SELECT run_id, start_ns, end_ns FROM items WHERE id = ?", [label.item_id])
        )
        if not rows:
            raise NotFound(f"item {label.item_id} does not exist", item_id=label.item_id)
        r = rows[0]
        return r["run_id"], r["start_ns"], r["end_ns"], label.item_id
    run_id, start, end = label.run_id, label.start_ns, label.end_ns
    if not label.free_range:
        raise BadLabel(
            "a label needs an item_id; a label on a free range of a run says so with "
            '"free_range": true beside run_id, start_ns and end_ns (a lead\'s action)'
        )
    if run_id is None or start is None or end is None:
        raise BadLabel("a free-range label needs run_id, start_ns and end_ns")
    if end <= start:
        raise BadLabel(f"end_ns={end} must be after start_ns={start}")
    return int(run_id), int(start), int(end), None


def _validate(label: LabelIn, start: int, end: int, limits: SpanLimits) -> list[Span]:
    """The label's slip spans, checked (none for a verdict other than slip)."""
    if label.verdict not in VERDICTS:
        raise BadLabel(f"verdict {label.verdict!r} is not one of {', '.join(VERDICTS)}")
    shorthand = label.onset_ns is not None or label.offset_ns is not None or label.legs
    if label.verdict != "slip":
        if shorthand or label.spans:
            raise BadLabel("spans, onset, offset and legs belong to slip labels only")
        return []
    if label.spans and shorthand:
        raise BadLabel("give the slips as spans, or one as onset_ns/offset_ns/legs, not both")
    one = SpanIn(
        start if label.onset_ns is None else label.onset_ns,
        end if label.offset_ns is None else label.offset_ns,
        tuple(label.legs),
    )
    return check_spans(label.spans or (one,), start, end, limits)


KEY_SEP = "\x1f"  # stored keys are "<user>\x1f<key>": each user has their own keys


def scoped_key(key: str | None, user: str) -> str | None:
    return None if not key else f"{user}{KEY_SEP}{key}"


def submit(
    db: sqlite_utils.Database,
    label: LabelIn,
    *,
    annotator: str,
    role: str = "annotator",
    user: str | None = None,
    privileged: bool = True,
    limits: SpanLimits = DEFAULT_LIMITS,
) -> LabelEvent:
    """Store a label event; a repeated idempotency key of the same ``user`` (default: the
    annotator) returns the first event unchanged. Without ``privileged`` (an annotator's own
    request) the label must be on an item, and one another annotator holds a lease on is
    refused; a privileged caller (a lead, an import) may label a free range or override a
    lease, which the label's ``lease_override`` says so that the caller can audit it."""
    key = scoped_key(label.idempotency_key, user or annotator)
    if key:
        again = list(db.query("SELECT * FROM label_events WHERE idempotency_key = ?", [key]))
        if again:
            return _with_spans(db, again[0])
    run_id, start, end, item_id = _range(db, label)
    if item_id is None:
        limits.check_range(start, end)
    spans = _validate(label, start, end, limits)
    holder = _lease_holder(db, item_id, annotator)
    if not privileged:
        _annotator_may_label(item_id, holder)
    row = _event_row(label, (run_id, item_id, start, end), spans, annotator, role, key)
    try:
        with transaction(db):
            row["server_ms"] = _lease_ms(db, item_id, annotator)
            event_id = insert_row(db, "label_events", row)
            store_spans(db, event_id, spans)
            if item_id is not None:
                db.execute(
                    "DELETE FROM leases WHERE item_id = ? AND annotator = ?", [item_id, annotator]
                )
    except sqlite3.IntegrityError as exc:
        if "idempotency_key" in str(exc):
            return submit(db, label, annotator=annotator, role=role, user=user, limits=limits)
        if "FOREIGN KEY" in str(exc):
            raise NotFound(f"run {run_id} does not exist", run_id=run_id) from None
        raise
    event = get_event(db, event_id)
    if holder:
        event["lease_override"] = holder
    return event


def _event_row(label: LabelIn, where: tuple, spans, annotator: str, role: str, key) -> dict:
    """The label_events row of ``label`` on ``where`` (run, item, start, end); its
    server_ms (the lease's age) is read inside the insert's transaction."""
    run_id, item_id, start, end = where
    onset, offset, legs = extent(spans)
    return {
        "run_id": run_id,
        "item_id": item_id,
        "start_ns": start,
        "end_ns": end,
        "verdict": label.verdict,
        "onset_ns": onset,
        "offset_ns": offset,
        "legs": json.dumps(legs),
        "comment": label.comment,
        "annotator": annotator,
        "role": role,
        "client_ms": label.client_ms,
        "server_ms": None,
        "idempotency_key": key,
        "created_at": utcnow(),
    }


def _annotator_may_label(item_id: int | None, holder: str | None) -> None:
    """An annotator's own request labels an item that nobody else holds."""
    if item_id is None:
        raise Forbidden(
            "a label on a free range (no item_id) needs the lead role or the "
            "import path; an annotator labels review items"
        )
    if holder is not None:
        raise Conflict(
            f"item {item_id} is leased to {holder}: claim another (POST /api/queue/next)",
            item_id=item_id,
            holder=holder,
        )


def _lease_holder(db, item_id: int | None, annotator: str) -> str | None:
    """Who else holds a live lease on the item, or None."""
    if item_id is None:
        return None
    row = db.execute(
        "SELECT annotator FROM leases WHERE item_id = ? AND annotator != ? AND expires_at > ?",
        [item_id, annotator, time.time()],
    ).fetchone()
    return row[0] if row else None


def _lease_ms(db, item_id: int | None, annotator: str) -> int | None:
    if item_id is None:
        return None
    row = db.execute(
        "SELECT claimed_at FROM leases WHERE item_id = ? AND annotator = ?", [item_id, annotator]
    ).fetchone()
    return int((time.time() - row[0]) * 1000) if row else None


def undo(
    db: sqlite_utils.Database,
    event_id: int,
    *,
    annotator: str,
    idempotency_key: str | None = None,
    user: str | None = None,
) -> LabelEvent:
    """Take back one of the annotator's own label events (a new 'undone' event); a repeated
    idempotency key of the same ``user`` returns the first undo unchanged."""
    idempotency_key = scoped_key(idempotency_key, user or annotator)
    with transaction(db):  # the checks and the insert at once: two undos cannot both pass
        if idempotency_key:
            again = list(
                db.query("SELECT * FROM label_events WHERE idempotency_key = ?", [idempotency_key])
            )
            if again:
                return _with_spans(db, again[0])
        target = get_event(db, event_id)
        if target["annotator"] != annotator:  # as if absent: review is blind to others' labels
            raise NotFound(f"label event {event_id} does not exist", event_id=event_id)
        if target["verdict"] == "undone":
            raise Conflict(f"label event {event_id} is an undo itself")
        if db.execute("SELECT 1 FROM label_events WHERE undoes = ?", [event_id]).fetchone():
            raise Conflict(f"label event {event_id} has been undone already")
        row: dict[str, Any] = {
            "run_id": target["run_id"],
            "item_id": target["item_id"],
            "start_ns": target["start_ns"],
            "end_ns": target["end_ns"],
            "verdict": "undone",
            "annotator": annotator,
            "role": target["role"],
            "undoes": event_id,
            "idempotency_key": idempotency_key,
            "created_at": utcnow(),
        }
        undone = insert_row(db, "label_events", row)
        if target["item_id"] is not None:  # the item is theirs again, if nobody took it
            now = time.time()
            db.execute(
                "INSERT INTO leases (item_id, annotator, claimed_at, expires_at) VALUES "
                "(?, ?, ?, ?) ON CONFLICT(item_id) DO UPDATE SET annotator = "
                "excluded.annotator, claimed_at = excluded.claimed_at, expires_at = "
                "excluded.expires_at WHERE leases.expires_at <= ? OR leases.annotator "
                "= excluded.annotator",
                [target["item_id"], annotator, now, now + LEASE_BACK_S, now],
            )
        return get_event(db, undone)


def event_dict(row: dict[str, Any], spans: list[Span] | None = None) -> LabelEvent:
    """A label_events row as a record, with its spans (read from ``label_spans``)."""
    out = dict(row)
    out["legs"] = json.loads(out["legs"])
    out["spans"] = spans or []
    out["provenance"] = json.loads(out["provenance"]) if out.get("provenance") else None
    if out.get("idempotency_key"):
        out["idempotency_key"] = out["idempotency_key"].split(KEY_SEP, 1)[-1]
    return cast(LabelEvent, out)


def get_event(db: sqlite_utils.Database, event_id: int) -> LabelEvent:
    """One label event as a dict; NotFound when there is none."""
    rows = list(db.query("SELECT * FROM label_events WHERE id = ?", [event_id]))
    if not rows:
        raise NotFound(f"label event {event_id} does not exist", event_id=event_id)
    return _with_spans(db, rows[0])


def current_labels(
    db: sqlite_utils.Database,
    *,
    run_id: int | None = None,
    annotator: str | None = None,
    after: int | None = None,
    limit: int | None = None,
) -> list[LabelEvent]:
    """The label in force per (annotator, range), optionally of one run or one annotator.
    With ``limit``, one page in id order: at most ``limit`` labels with ids past ``after``
    (a keyset cursor: pages do not shift as labels come)."""
    where: list[str] = [] if after is None else ["id > ?"]
    args: list[Any] = [] if after is None else [after]
    if run_id is not None:
        where.append("run_id = ?")
        args.append(run_id)
    if annotator is not None:
        where.append("annotator = ?")
        args.append(annotator)
    sql = "SELECT * FROM current_labels" + (f" WHERE {' AND '.join(where)}" if where else "")
    order = (
        " ORDER BY run_id, start_ns, id" if limit is None else f" ORDER BY id LIMIT {int(limit)}"
    )
    rows = list(db.query(sql + order, args))
    spans = spans_of(db, [r["id"] for r in rows if r["verdict"] == "slip"])
    return [event_dict(r, spans.get(r["id"])) for r in rows]


def _with_spans(db: sqlite_utils.Database, row: dict[str, Any]) -> LabelEvent:
    return event_dict(row, spans_of(db, [row["id"]]).get(row["id"]))
