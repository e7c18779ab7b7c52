"""A damaged database said loudly: ``PRAGMA quick_check`` at start-up and on the worker's
schedule, and a state file the API reads.

After a SIGKILL, a page of ``annotations.db`` once held 16 bytes of 0xFF: start-up printed
nothing, health said "ok", and every claim of an item was a 500. Now a failed check writes
``$PREPARE_DATA_DIR/damaged.json`` (a file: the damaged database may not take a write),
logs it, adds an audit entry when the database still takes one, and ``/api/health`` says
"damaged" with what to do, which every page shows as a banner. A check that passes again (a
restored database) removes the file.
"""

from __future__ import annotations

import json
import logging
import sqlite3
from pathlib import Path
from typing import Any

import sqlite_utils

from prepare.db import utcnow
from prepare.settings import Settings

log = logging.getLogger("prepare.db")
CHECK_EVERY_S = 3600.0  # the worker's quick_check: a few seconds on a database of 1M labels
WHAT_TO_DO = (
    "stop the app and its worker, then run `prepare restore BACKUP` with the newest backup "
    "(the worker's are in $PREPARE_DATA_DIR/backups/)"
)


def _path(settings: Settings) -> Path:
    return settings.data_dir / "damaged.json"


def damage(settings: Settings) -> dict[str, Any] | None:
    """The damage found last (``found_at``, ``by``, ``problem``, ``what_to_do``), or None."""
    try:
        return json.loads(_path(settings).read_text())
    except (OSError, ValueError):
        return None


def check_database(db: sqlite_utils.Database, settings: Settings, *, by: str) -> str:
    """Run ``PRAGMA quick_check``; "ok", or the problem, said as the module says."""
    try:
        rows = db.execute("PRAGMA quick_check(20)").fetchall()
        problem = "ok" if [r[0] for r in rows] == ["ok"] else "; ".join(r[0] for r in rows)
    except sqlite3.DatabaseError as exc:
        problem = f"{type(exc).__name__}: {exc}"
    if problem == "ok":
        _path(settings).unlink(missing_ok=True)
        return problem
    report_damage(db, settings, problem, by=by)
    return problem


def report_damage(db: sqlite_utils.Database | None, settings: Settings, problem: str, *, by: str):
    """Record damage found by ``by`` (start-up, the worker, a request): the state file, the
    log, and an audit entry when the database takes one."""
    log.error("%s is damaged (%s, found by %s): %s", settings.db_path, problem, by, WHAT_TO_DO)
    if damage(settings) is not None:
        return  # said already: the first finding stands until a check passes
    state = {"found_at": utcnow(), "by": by, "problem": problem[:2000], "what_to_do": WHAT_TO_DO}
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    tmp = _path(settings).with_suffix(".json.tmp")
    tmp.write_text(json.dumps(state))
    tmp.replace(_path(settings))
    if db is None:
        return
    try:
        db.execute(
            "INSERT INTO audit_log (at, actor, action, target, detail) VALUES (?, ?, ?, ?, ?)",
            [
                state["found_at"],
                "system",
                "database check failed",
                str(settings.db_path),
                json.dumps(state),
            ],
        )
    except sqlite3.DatabaseError:
        log.error("the damage could not be written to the audit log either")
