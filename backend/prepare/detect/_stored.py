"""A run's detection in ``annotations.db``: stored (its items and its held tier), read back,
and its held tier released."""

from __future__ import annotations

import json

import numpy as np
import sqlite_utils

from prepare.db import inserted_id, transaction, utcnow
from prepare.detect._budget import held_items, release, store_held
from prepare.detect._records import Detection, ScoredItem
from prepare.errors import NotFound
from prepare.ingest import get_run


def _store(db, run_id, detector, params, ticks, ticks_in, items, held=()) -> Detection:
    rng = np.random.default_rng(run_id)
    with transaction(db):
        db.execute("UPDATE detections SET active = 0 WHERE run_id = ?", [run_id])
        gone = "SELECT id FROM items WHERE run_id = ? AND active = 1 AND kind = 'anomaly'"
        db.execute(f"DELETE FROM leases WHERE item_id IN ({gone})", [run_id])
        db.execute("UPDATE items SET active = 0 WHERE run_id = ? AND kind = 'anomaly'", [run_id])
        cur = db.execute(
            "INSERT INTO detections (run_id, detector, params, frames, "
            "frames_in_items, active, created_at) VALUES (?, ?, ?, ?, ?, 1, ?)",
            [run_id, detector, json.dumps(params), ticks, ticks_in, utcnow()],
        )
        det_id = inserted_id(cur)
        db.conn.executemany(
            "INSERT INTO items (detection_id, run_id, start_ns, end_ns, score, kind, rank_random, "
            "sample_share) VALUES (?, ?, ?, ?, ?, 'anomaly', ?, 1.0)",
            [(det_id, run_id, a, b, s, float(rng.random())) for a, b, s in items],
        )
        store_held(db, det_id, run_id, held)
    return Detection(
        id=det_id,
        run_id=run_id,
        detector=detector,
        params=params,
        frames=ticks,
        frames_in_items=ticks_in,
        items=[ScoredItem(start_ns=a, end_ns=b, score=s) for a, b, s in items],
        held=[ScoredItem(start_ns=a, end_ns=b, score=s) for a, b, s in held],
    )


def get_detection(db: sqlite_utils.Database, run_id: int) -> Detection:
    """The active detection of a run, with its anomaly items."""
    rows = list(db.query("SELECT * FROM detections WHERE run_id = ? AND active = 1", [run_id]))
    if not rows:
        get_run(db, run_id)
        raise NotFound(f"run {run_id} has not been through detection yet", run_id=run_id)
    d = rows[0]
    items = [
        ScoredItem(start_ns=r["start_ns"], end_ns=r["end_ns"], score=r["score"])
        for r in db.query(
            "SELECT start_ns, end_ns, score FROM items WHERE detection_id = ? AND kind = 'anomaly' "
            "ORDER BY start_ns",
            [d["id"]],
        )
    ]
    return Detection(
        id=d["id"],
        run_id=run_id,
        detector=d["detector"],
        params=json.loads(d["params"]),
        frames=d["frames"],
        frames_in_items=d["frames_in_items"],
        items=items,
        held=[ScoredItem(start_ns=a, end_ns=b, score=s) for a, b, s in held_items(db, d["id"])],
    )


def release_held(db: sqlite_utils.Database, run_id: int) -> Detection:
    """Release the active detection's second tier into the queue (:mod:`._budget`)."""
    det = get_detection(db, run_id)
    if det.held:
        release(db, run_id, det.frames_in_items + int(det.params["budget"]["held_ticks"]))
    return get_detection(db, run_id)
