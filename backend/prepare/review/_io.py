"""Bulk import of labels from CSV, and export as CSV, JSON, Parquet or MCAP.

The MCAP export writes each confirmed slip as a JSON message on ``/prepare/slips``
(log time = onset) so it opens beside the original log in Foxglove or Lichtblick.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
from pathlib import Path
from typing import Any, Literal

import sqlite_utils

from prepare.db import transaction, utcnow
from prepare.errors import BadLabel
from prepare.review._labels import VERDICTS, current_labels
from prepare.review._records import ImportResult, LabelEvent
from prepare.robot import LEGS

Format = Literal["csv", "json", "parquet", "mcap"]
FORMATS = ("csv", "json", "parquet", "mcap")
COLUMNS = (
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


def _row(n: int, rec: dict[str, str], runs: set[int]) -> tuple:
    def integer(key: str) -> int:
        try:
            return int(rec[key])
        except (KeyError, ValueError, TypeError):
            raise BadLabel(f"row {n}: {key}={rec.get(key)!r} is not an integer", row=n) from None

    run_id, start, end = integer("run_id"), integer("start_ns"), integer("end_ns")
    if run_id not in runs:
        raise BadLabel(f"row {n}: run_id {run_id} does not exist", row=n)
    if end <= start:
        raise BadLabel(f"row {n}: end_ns must be after start_ns", row=n)
    verdict = (rec.get("verdict") or "").strip()
    if verdict not in VERDICTS:
        raise BadLabel(f"row {n}: verdict {verdict!r} is not one of {', '.join(VERDICTS)}", row=n)
    legs = [x for x in (rec.get("legs") or "").replace(";", " ").replace(",", " ").split() if x]
    if any(leg not in LEGS for leg in legs):
        raise BadLabel(f"row {n}: legs {legs} must be among {', '.join(LEGS)}", row=n)
    annotator = (rec.get("annotator") or "import").strip() or "import"
    key = hashlib.sha256(json.dumps([run_id, start, end, verdict, legs, annotator]).encode())
    onset, offset = (start, end) if verdict == "slip" else (None, None)
    return (
        run_id,
        start,
        end,
        verdict,
        onset,
        offset,
        json.dumps(sorted(legs)),
        annotator,
        "import:" + key.hexdigest()[:32],
        utcnow(),
    )


def import_csv(db: sqlite_utils.Database, text: str) -> ImportResult:
    """Import labels (all rows or none); importing the same file again adds nothing."""
    reader = csv.DictReader(io.StringIO(text))
    missing = {"run_id", "start_ns", "end_ns", "verdict"} - set(reader.fieldnames or [])
    if missing:
        raise BadLabel(
            f"the CSV lacks the columns {sorted(missing)}; expected run_id, start_ns, "
            "end_ns, verdict[, legs, annotator]"
        )
    runs = {r[0] for r in db.execute("SELECT id FROM runs").fetchall()}
    rows = [_row(n, rec, runs) for n, rec in enumerate(reader, start=2)]
    with transaction(db):
        before = db.execute("SELECT COUNT(*) FROM label_events").fetchone()[0]
        db.conn.executemany(
            "INSERT OR IGNORE INTO label_events (run_id, start_ns, end_ns, verdict, onset_ns, "
            "offset_ns, legs, annotator, role, idempotency_key, created_at) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'import', ?, ?)",
            rows,
        )
        after = db.execute("SELECT COUNT(*) FROM label_events").fetchone()[0]
    return ImportResult(rows=len(rows), imported=after - before)


def _records(db: sqlite_utils.Database) -> list[dict[str, Any]]:
    return [{k: lab.get(k) for k in COLUMNS} for lab in current_labels(db)]


def export(db: sqlite_utils.Database, fmt: str, path: Path) -> dict[str, Any]:
    """Write the current labels (MCAP: the confirmed slips) to ``path``."""
    if fmt not in FORMATS:
        raise BadLabel(f"format {fmt!r} is not one of {', '.join(FORMATS)}")
    records = _records(db)
    if fmt == "csv":
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, COLUMNS)
            w.writeheader()
            for r in records:
                w.writerow({**r, "legs": " ".join(r["legs"])})
    elif fmt == "json":
        path.write_text(json.dumps(records, indent=1))
    elif fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist(records, schema=_parquet_schema(pa))
        pq.write_table(table, path)
    else:
        return {"format": fmt, "path": str(path), "records": len(_write_mcap(db, path))}
    return {"format": fmt, "path": str(path), "records": len(records)}


def _onset(slip: LabelEvent) -> int:
    # a slip label without an onset is a slip over its whole range
    return slip["start_ns"] if slip["onset_ns"] is None else slip["onset_ns"]


def _parquet_schema(pa):
    return pa.schema(
        [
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


def confirmed_slips(db: sqlite_utils.Database) -> list[LabelEvent]:
    """Slip labels that are final: a lead's or an import, or agreed by every annotator."""
    from prepare.review._queue import item_states

    seen, out = set(), []
    items = item_states(db)
    for lab in current_labels(db):
        if lab["verdict"] != "slip" or lab["id"] in seen:
            continue
        covering = [
            i
            for i in items
            if i["run_id"] == lab["run_id"]
            and i["start_ns"] < lab["end_ns"]
            and i["end_ns"] > lab["start_ns"]
        ]
        if (
            lab["role"] in ("lead", "import")
            or any(i["verdict"] == "slip" for i in covering)
            or not covering
        ):
            seen.add(lab["id"])
            out.append(lab)
    return out


def _write_mcap(db: sqlite_utils.Database, path: Path) -> list[LabelEvent]:
    from mcap.writer import Writer

    slips = confirmed_slips(db)
    names = {r["id"]: r["file_name"] for r in db.query("SELECT id, file_name FROM runs")}
    schema = {
        "type": "object",
        "title": "prepare.SlipEvent",
        "properties": {
            k: {"type": "integer"}
            for k in ("run_id", "start_ns", "end_ns", "onset_ns", "offset_ns")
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
        for s in sorted(slips, key=_onset):
            msg = {
                k: s[k]
                for k in (
                    "run_id",
                    "start_ns",
                    "end_ns",
                    "onset_ns",
                    "offset_ns",
                    "legs",
                    "annotator",
                )
            } | {"file_name": names.get(s["run_id"])}
            w.add_message(
                cid,
                log_time=_onset(s),
                publish_time=_onset(s),
                data=json.dumps(msg).encode(),
            )
        w.finish()
    return slips
