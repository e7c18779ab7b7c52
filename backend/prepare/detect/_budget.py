"""The review budget: a queue that never floods.

An operating point in m/s (or a share of ticks) says which ticks are candidates; on a log the
cue reads badly (no odometry, a robot whose legs the model gets wrong) it can hand a person
most of the log. The budget, ``PREPARE_MIN_EFFORT_REDUCTION``, caps the share of ticks in
review items: candidates go in by their peak score, highest first, while the items' ticks stay
within ``1 - min_effort_reduction`` of the run's; the rest wait as a second tier, stored with
the detection, which a lead can release from the run page (or ``prepare release RUN_ID``).

The budget wins over the operating point, whatever chose it (the setting, a site's recall
rule): the run says how many candidates wait. Audits are drawn outside both tiers, so
releasing the second tier changes nothing they estimate; until it is released, the audited
recall is that of the first tier over the time outside both.
"""

from __future__ import annotations

import numpy as np
import sqlite_utils

from prepare.db import transaction

Item = tuple[int, int, float]


def within_budget(
    t_ns: np.ndarray, items: list[Item], min_effort_reduction: float
) -> tuple[list[Item], list[Item]]:
    """(first tier, second tier), each sorted by start: the items taken by score, highest
    first, while their ticks stay within ``1 - min_effort_reduction`` of all ``t_ns``; the
    first that would pass the budget and every lower one wait. A budget of 0 takes all."""
    if min_effort_reduction <= 0 or not items:
        return sorted(items), []
    room = (1.0 - min_effort_reduction) * len(t_ns)
    ticks = [int(np.searchsorted(t_ns, b) - np.searchsorted(t_ns, a)) for a, b, _ in items]
    order = sorted(range(len(items)), key=lambda k: (-items[k][2], items[k][0]))
    used = 0
    first: list[Item] = []
    held: list[Item] = []
    for k in order:
        if held or used + ticks[k] > room:
            held.append(items[k])
        else:
            used += ticks[k]
            first.append(items[k])
    return sorted(first), sorted(held)


def store_held(db: sqlite_utils.Database, detection_id: int, run_id: int, held: list[Item]):
    """Keep the second tier with its detection (inside the caller's transaction)."""
    db.conn.executemany(
        "INSERT INTO held_items (detection_id, run_id, start_ns, end_ns, score) "
        "VALUES (?, ?, ?, ?, ?)",
        [(detection_id, run_id, a, b, s) for a, b, s in held],
    )


def held_items(db: sqlite_utils.Database, detection_id: int) -> list[Item]:
    """The second tier of a detection, by start."""
    return [
        (r[0], r[1], r[2])
        for r in db.execute(
            "SELECT start_ns, end_ns, score FROM held_items WHERE detection_id = ? "
            "ORDER BY start_ns",
            [detection_id],
        )
    ]


def release(db: sqlite_utils.Database, run_id: int, ticks_in: int) -> int:
    """Move the active detection's second tier into the queue: anomaly items like the rest,
    with the detection's ticks in items set to ``ticks_in`` (the caller counts both tiers).
    Returns the items released (0 when none wait)."""
    row = db.execute(
        "SELECT id FROM detections WHERE run_id = ? AND active = 1", [run_id]
    ).fetchone()
    if row is None:
        return 0
    held = held_items(db, row[0])
    rng = np.random.default_rng([run_id, row[0], 2])
    with transaction(db):
        db.conn.executemany(
            "INSERT INTO items (detection_id, run_id, start_ns, end_ns, score, kind, "
            "rank_random, sample_share) VALUES (?, ?, ?, ?, ?, 'anomaly', ?, 1.0)",
            [(row[0], run_id, a, b, s, float(rng.random())) for a, b, s in held],
        )
        db.execute("DELETE FROM held_items WHERE detection_id = ?", [row[0]])
        db.execute(
            "UPDATE detections SET frames_in_items = ?, params = json_set(params, "
            "'$.budget.released', json('true')) WHERE id = ?",
            [ticks_in, row[0]],
        )
    return len(held)
