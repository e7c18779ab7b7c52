"""Bulk import of labels from CSV, and export as CSV, JSON, Parquet or MCAP.

The MCAP export writes each confirmed slip as a JSON message on ``/prepare/slips``
(log time = onset) so it opens beside the original log in Foxglove or Lichtblick.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal, cast, get_args

import sqlite_utils

from prepare.csvcells import restore, safe
from prepare.db import inserted_id, transaction, utcnow
from prepare.errors import BadLabel
from prepare.review._confirmed import confirmed_slips
from prepare.review._labels import VERDICTS, current_labels
from prepare.review._records import ImportResult, LabelEvent, Leg, Span
from prepare.review._spans import (
    DEFAULT_LIMITS,
    SpanIn,
    SpanLimits,
    check_spans,
    extent,
    store_spans,
)
from prepare.robot import LEGS

Format = Literal["csv", "json", "parquet", "mcap"]
EXPORT_FORMATS: tuple[str, ...] = get_args(Format)
COLUMNS = (
    "label_id",
    "run_id",
    "start_ns",
    "end_ns",
    "verdict",
    "onset_ns",
    "offset_ns",
    "legs",
    "annotator",
    "role",
    "comment",
    "created_at",
)
SLIP_TOPIC = "/prepare/slips"
MAX_ANNOTATOR = 64  # a user name's bound (prepare.auth)
MAX_COMMENT = 2000  # LabelIn.comment's


def _row(n: int, rec: dict[str, str], runs: set[int], limits: SpanLimits) -> dict[str, Any]:
    """One CSV row checked: its label's fields, and its slip span (a slip row's onset and
    offset, or its whole range where they are empty)."""

    def integer(key: str, default: int | None = None) -> int:
        if default is not None and not (rec.get(key) or "").strip():
            return default
        try:
            return int(rec[key])
        except (KeyError, ValueError, TypeError):
            raise BadLabel(f"row {n}: {key}={rec.get(key)!r} is not an integer", row=n) from None

    run_id, start, end = integer("run_id"), integer("start_ns"), integer("end_ns")
    if run_id not in runs:
        raise BadLabel(f"row {n}: run_id {run_id} does not exist", row=n)
    if end <= start:
        raise BadLabel(f"row {n}: end_ns must be after start_ns", row=n)
    try:
        limits.check_range(start, end)
    except BadLabel as exc:
        raise BadLabel(f"row {n}: {exc.message}", row=n) from None
    verdict = (rec.get("verdict") or "").strip()
    if verdict not in VERDICTS:
        raise BadLabel(f"row {n}: verdict {verdict!r} is not one of {', '.join(VERDICTS)}", row=n)
    legs = [x for x in (rec.get("legs") or "").replace(";", " ").replace(",", " ").split() if x]
    if any(leg not in LEGS for leg in legs):
        raise BadLabel(f"row {n}: legs {legs} must be among {', '.join(LEGS)}", row=n)
    span = None
    if verdict == "slip":
        span = SpanIn(
            integer("onset_ns", start), integer("offset_ns", end), tuple(cast(list[Leg], legs))
        )
    annotator = (rec.get("annotator") or "").strip() or "import"
    if len(annotator) > MAX_ANNOTATOR:
        raise BadLabel(
            f"row {n}: an annotator name of {len(annotator)} characters; at most "
            f"{MAX_ANNOTATOR}, as a user name",
            row=n,
        )
    if len(rec.get("comment") or "") > MAX_COMMENT:
        raise BadLabel(f"row {n}: a comment over {MAX_COMMENT} characters, as in the API", row=n)
    return {
        "n": n,
        "label": (rec.get("label_id") or "").strip() or f"row {n}",
        "key": (run_id, start, end, verdict, annotator),
        "span": span,
        "comment": (rec.get("comment") or "").strip(),
        "provenance": _provenance(rec),
    }


def _provenance(rec: dict[str, str]) -> dict[str, str] | None:
    """What an export said of the label beside what the import makes it: the role it had
    there (an import is always role ``import``) and when it was made."""
    kept = {k: (rec.get(k) or "").strip()[:40] for k in ("role", "created_at")}
    kept = {k: v for k, v in kept.items() if v}
    return kept or None


def _events(rows: list[dict[str, Any]], limits: SpanLimits) -> list[tuple]:
    """The rows grouped into label events by ``label_id`` (a row without one is a label of
    its own): each event's fields, its checked spans, its comment and provenance (its first
    row's: an export repeats them on each span's row)."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r["label"], []).append(r)
    out = []
    for label, group in groups.items():
        key = group[0]["key"]
        odd = next((r for r in group if r["key"] != key), None)
        if odd is not None:
            raise BadLabel(
                f"row {odd['n']}: label_id {label!r} names another run, range, verdict or "
                "annotator than its first row",
                row=odd["n"],
            )
        try:
            spans = check_spans([r["span"] for r in group if r["span"]], key[1], key[2], limits)
        except BadLabel as exc:
            raise BadLabel(f"label_id {label!r} (row {group[0]['n']}): {exc.message}") from None
        out.append((key, spans, group[0]["comment"], group[0]["provenance"]))
    return out


IMPORT_BATCH = 2_000  # label events per transaction at most
IMPORT_HOLD_S = 0.05  # and at most this long: a long import never holds the database
IMPORT_PAUSE_S = 0.05  # then at least this long out, which a writer in SQLite's busy wait needs
IMPORT_YIELD_S = 0.5  # and longer, up to this, while others commit: annotators come first


def import_csv(
    db: sqlite_utils.Database,
    text: str,
    *,
    progress=None,
    limits: SpanLimits = DEFAULT_LIMITS,
) -> ImportResult:
    """Import labels. Every row is checked before any is written (a bad row refuses the
    file); then they are written in batches of :data:`IMPORT_BATCH`, each its own
    transaction, so that annotators' labels are not kept waiting behind a long import.
    Importing the same file again adds nothing, so an interrupted import is finished by
    importing it again. The rows of one ``label_id`` are one label with a span per row (an
    export's layout). ``progress(fraction, stage)`` is told after each batch."""
    reader = csv.DictReader(io.StringIO(text.removeprefix("\ufeff")))  # Excel's byte-order mark
    try:
        return _import_rows(db, reader, progress or (lambda f, s: None), limits)
    except csv.Error as exc:  # a field over csv.field_size_limit() (128 KiB), a stray quote
        raise BadLabel(f"not a readable CSV: {exc}") from None


def _import_rows(
    db: sqlite_utils.Database, reader: csv.DictReader, progress, limits: SpanLimits
) -> ImportResult:
    missing = {"run_id", "start_ns", "end_ns", "verdict"} - set(reader.fieldnames or [])
    if missing:
        raise BadLabel(
            f"the CSV lacks the columns {sorted(missing)}; expected run_id, start_ns, "
            "end_ns, verdict[, label_id, onset_ns, offset_ns, legs, annotator]"
        )
    runs = {r[0] for r in db.execute("SELECT id FROM runs").fetchall()}
    rows = [
        _row(n, {k: restore(v) for k, v in rec.items()}, runs, limits)  # type: ignore[misc]
        for n, rec in enumerate(reader, start=2)
    ]
    events = _events(rows, limits)
    progress(0.0, f"{len(rows)} rows checked: {len(events)} labels to write")
    imported = done = 0
    while done < len(events):
        if done:
            _yield_to_writers(db)
        with transaction(db):
            until, stop = time.monotonic() + IMPORT_HOLD_S, min(done + IMPORT_BATCH, len(events))
            while done < stop and (done % 25 or time.monotonic() < until):
                imported += _insert_event(db, *events[done])
                done += 1
        progress(done / len(events), f"{done} of {len(events)} labels written")
    return ImportResult(rows=len(rows), imported=imported)


def _yield_to_writers(db: sqlite_utils.Database) -> None:
    """Pause between two of the import's transactions, and go on pausing while other
    connections commit (``PRAGMA data_version`` moves): 20 annotators write about 40 times
    a second, and a fixed gap left them about a third of the write lock, which queued their
    claims for seconds (bench/load.py)."""
    end = time.monotonic() + IMPORT_YIELD_S
    seen = db.execute("PRAGMA data_version").fetchone()[0]
    while True:
        time.sleep(IMPORT_PAUSE_S)
        now = db.execute("PRAGMA data_version").fetchone()[0]
        if now == seen or time.monotonic() >= end:
            return
        seen = now


def _insert_event(
    db: sqlite_utils.Database,
    key: tuple,
    spans: list[Span],
    comment: str = "",
    provenance: dict[str, str] | None = None,
) -> bool:
    """One imported label event, unless the same one was imported before. The comment and
    the export's provenance are kept with it (an export imported into a fresh instance once
    lost every comment), outside the digest, so a second import of the same labels adds
    nothing."""
    run_id, start, end, verdict, annotator = key
    onset, offset, legs = extent(spans)
    digest = hashlib.sha256(json.dumps([run_id, start, end, verdict, annotator, spans]).encode())
    cur = db.execute(
        "INSERT OR IGNORE INTO label_events (run_id, start_ns, end_ns, verdict, "
        "onset_ns, offset_ns, legs, annotator, role, comment, provenance, idempotency_key, "
        "created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'import', ?, ?, ?, ?)",
        [
            run_id,
            start,
            end,
            verdict,
            onset,
            offset,
            json.dumps(legs),
            annotator,
            comment,
            json.dumps(provenance) if provenance else None,
            "import:" + digest.hexdigest()[:32],
            utcnow(),
        ],
    )
    if cur.rowcount:
        store_spans(db, inserted_id(cur), spans)
    return bool(cur.rowcount)


def _span_rows(lab: LabelEvent) -> list[dict[str, Any]]:
    """A label as export rows: one per slip span, with the label's id to group them again."""
    base = {k: lab.get(k) for k in COLUMNS} | {"label_id": lab["id"]}
    if not lab["spans"]:
        return [base | {"onset_ns": None, "offset_ns": None}]
    return [base | dict(span) for span in lab["spans"]]


EXPORT_PAGE = 5_000  # labels read at a time: an export of a million labels streams


def _records(db: sqlite_utils.Database) -> Iterator[list[dict[str, Any]]]:
    """The labels in force as export rows (a row per span), a page of labels at a time in
    id order."""
    after = None
    while page := current_labels(db, after=after, limit=EXPORT_PAGE):
        yield [row for lab in page for row in _span_rows(lab)]
        after = page[-1]["id"]


def export(db: sqlite_utils.Database, fmt: str, path: Path) -> dict[str, Any]:
    """Write the current labels (MCAP: the confirmed slips) to ``path``, streamed."""
    if fmt not in EXPORT_FORMATS:
        raise BadLabel(f"format {fmt!r} is not one of {', '.join(EXPORT_FORMATS)}")
    if fmt == "mcap":
        return {"format": fmt, "path": str(path), "records": _write_mcap(db, path)}
    writers = {"csv": _write_csv, "json": _write_json, "parquet": _write_parquet}
    return {"format": fmt, "path": str(path), "records": writers[fmt](_records(db), path)}


def _write_csv(pages: Iterator[list[dict[str, Any]]], path: Path) -> int:
    n = 0
    with path.open("w", newline="") as f:
        # every text cell in double quotes, beside csvcells' leading "'": split on ";"
        # (many European spreadsheets' separator) an unquoted comment could start a cell
        # with "="
        csv.writer(f).writerow(COLUMNS)  # the header as names, unquoted
        w = csv.DictWriter(f, COLUMNS, quoting=csv.QUOTE_NONNUMERIC)
        for page in pages:
            for r in page:
                w.writerow({k: safe(v) for k, v in r.items()} | {"legs": " ".join(r["legs"])})
            n += len(page)
    return n


def _write_json(pages: Iterator[list[dict[str, Any]]], path: Path) -> int:
    n = 0
    with path.open("w") as f:
        f.write("[")
        for page in pages:
            for r in page:
                f.write(("," if n else "") + "\n" + json.dumps(r))
                n += 1
        f.write("\n]\n")
    return n


def _write_parquet(pages: Iterator[list[dict[str, Any]]], path: Path) -> int:
    # here, not at the top: keeps pyarrow out of start-up
    import pyarrow as pa
    import pyarrow.parquet as pq

    n, schema = 0, _parquet_schema(pa)
    with pq.ParquetWriter(path, schema) as w:
        for page in pages:
            w.write_table(pa.Table.from_pylist(page, schema=schema))
            n += len(page)
        if n == 0:
            w.write_table(pa.Table.from_pylist([], schema=schema))
    return n


def _parquet_schema(pa):
    return pa.schema(
        [
            ("label_id", pa.int64()),
            ("run_id", pa.int64()),
            ("start_ns", pa.int64()),
            ("end_ns", pa.int64()),
            ("verdict", pa.string()),
            ("onset_ns", pa.int64()),
            ("offset_ns", pa.int64()),
            ("legs", pa.list_(pa.string())),
            ("annotator", pa.string()),
            ("role", pa.string()),
            ("comment", pa.string()),
            ("created_at", pa.string()),
        ]
    )


def _write_mcap(db: sqlite_utils.Database, path: Path) -> int:
    """The confirmed slips as MCAP messages, one per span; their number."""
    # here, not at the top: keeps mcap out of start-up
    from mcap.writer import Writer

    slips = confirmed_slips(db)
    names = {r["id"]: r["file_name"] for r in db.query("SELECT id, file_name FROM runs")}
    schema = {
        "type": "object",
        "title": "prepare.SlipEvent",
        "properties": {
            k: {"type": "integer"}
            for k in ("label_id", "run_id", "start_ns", "end_ns", "onset_ns", "offset_ns")
        }
        | {
            "legs": {"type": "array", "items": {"type": "string"}},
            "annotator": {"type": "string"},
            "file_name": {"type": "string"},
        },
    }
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="prepare-annotator")
        sid = w.register_schema("prepare.SlipEvent", "jsonschema", json.dumps(schema).encode())
        cid = w.register_channel(SLIP_TOPIC, "json", sid)
        rows = [r for s in slips for r in _span_rows(s)]
        for r in sorted(rows, key=lambda r: r["onset_ns"]):
            keep = ("label_id", "run_id", "start_ns", "end_ns", "onset_ns", "offset_ns", "legs")
            msg = {k: r[k] for k in (*keep, "annotator")} | {"file_name": names.get(r["run_id"])}
            w.add_message(
                cid,
                log_time=r["onset_ns"],
                publish_time=r["onset_ns"],
                data=json.dumps(msg).encode(),
            )
        w.finish()
    return len(rows)
