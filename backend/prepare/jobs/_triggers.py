"""What queues jobs by itself: the demo on a first start, and a retrain once enough labels
have arrived since the last one."""

from __future__ import annotations

import sqlite_utils

from prepare.db import transaction
from prepare.jobs._params import DemoParams, TrainParams
from prepare.jobs._queue import enqueue
from prepare.jobs._training import label_mark, train_params
from prepare.settings import Settings

DEMO_PARTS = ((0.5, 0), (4.5, 1))
"""(minutes, seed) of the demo's runs on mixed ground: the first is one piece of walk (a
process; 16 s to simulate here) and appears about 20 s after the start on two cores, the rest
streams in as a second run (pieces in parallel); together 78 slips, enough to train."""
DEMO_MINUTES = sum(m for m, _ in DEMO_PARTS)


def queue_demo_if_empty(db: sqlite_utils.Database) -> int | None:
    """On first start (no run, no demo job yet) queue the demo's first part; its id, or
    None. Each part's job queues the next (:func:`demo_part`)."""
    if (
        db.execute("SELECT count(*) FROM runs").fetchone()[0]
        or db.execute("SELECT 1 FROM jobs WHERE kind = 'demo'").fetchone()
    ):
        return None
    return enqueue(db, demo_part(0))


def demo_part(k: int) -> DemoParams:
    """The demo job's params for part ``k`` (0-based)."""
    minutes, seed = DEMO_PARTS[k]
    return DemoParams(minutes=minutes, seed=seed, part=k, parts=len(DEMO_PARTS))


def maybe_retrain(db: sqlite_utils.Database, settings: Settings) -> int | None:
    """Queue a retraining job when ``retrain_after_labels`` labels arrived since the last
    one; while one is queued, more labels join it (a burst makes one job). Its id or None."""
    if settings.retrain_after_labels <= 0:
        return None
    with transaction(db):
        if db.execute("SELECT 1 FROM jobs WHERE kind = 'train' AND status = 'queued'").fetchone():
            return None
        last = db.execute(
            "SELECT params FROM jobs WHERE kind = 'train' AND "
            "json_extract(params, '$.reason') = 'labels' ORDER BY id DESC "
            "LIMIT 1"
        ).fetchone()
        since = (TrainParams.model_validate_json(last[0]).label_mark or 0) if last else 0
        mark = label_mark(db)
        if (
            db.execute("SELECT COUNT(*) FROM label_events WHERE id > ?", [since]).fetchone()[0]
            < settings.retrain_after_labels
        ):
            return None
        params = train_params(preset=settings.train_preset, reason="labels", label_mark=mark)
        return enqueue(db, params)
