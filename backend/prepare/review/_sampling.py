"""Blind audits of "normal" time and double labelling, added after each detection.

Audit windows are 1 s windows drawn uniformly from the time outside anomaly
items; they enter the queue like any item (annotators cannot tell), so the
detector's miss rate is measured rather than assumed. Each records the share it
was drawn with (``sample_share``). A run's audits are drawn once, at its first
detection: a re-detection keeps them and their record, so the recall estimate
stays unbiased.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sqlite_utils

from prepare.db import transaction
from prepare.detect import WINDOW_NS, Detection
from prepare.ingest import get_run


def normal_windows(
    start_ns: int, end_ns: int, items: Sequence[tuple], window_ns: int = WINDOW_NS
) -> list[tuple[int, int]]:
    """Every whole 1 s window of ``[start_ns, end_ns)`` that touches no item."""
    out, cursor = [], start_ns
    for a, b, *_ in [*sorted(items), (end_ns, end_ns)]:
        while cursor + window_ns <= a:
            out.append((cursor, cursor + window_ns))
            cursor += window_ns
        cursor = max(cursor, b)
    return out


def add_audits_and_doubles(
    db: sqlite_utils.Database,
    detection: Detection,
    *,
    audit_share: float,
    double_share: float,
    seed: int = 0,
) -> dict:
    """Add audit items and mark items for double labelling; returns what was done."""
    run = get_run(db, detection.run_id)
    rng = np.random.default_rng([seed, detection.id])
    # outside both tiers: releasing the second changes nothing the audits estimate
    held = [(i["start_ns"], i["end_ns"], i["score"]) for i in detection.held]
    normal = normal_windows(run.start_ns, run.end_ns, sorted(detection.spans + held))
    drawn = db.execute(
        "SELECT COUNT(*) FROM items WHERE run_id = ? AND kind = 'audit' AND active = 1", [run.id]
    ).fetchone()[0]
    n_audit = 0 if drawn else int(round(audit_share * len(normal)))
    chosen = sorted(rng.choice(len(normal), n_audit, replace=False).tolist()) if n_audit else []
    with transaction(db):
        db.conn.executemany(
            "INSERT INTO items (detection_id, run_id, start_ns, end_ns, score, kind, rank_random, "
            "sample_share) VALUES (?, ?, ?, ?, 0, 'audit', ?, ?)",
            [(detection.id, run.id, *normal[i], float(rng.random()), audit_share) for i in chosen],
        )
        ids = [
            r[0]
            for r in db.execute(
                "SELECT id FROM items WHERE detection_id = ? ORDER BY id", [detection.id]
            ).fetchall()
        ]
        doubles = [i for i in ids if rng.random() < double_share]
        db.conn.executemany(
            "UPDATE items SET needs_labels = 2 WHERE id = ?", [(i,) for i in doubles]
        )
    return {
        "normal_windows": len(normal),
        "audits": n_audit,
        "audits_kept": drawn,
        "doubles": len(doubles),
    }
