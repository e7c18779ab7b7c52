"""Open ``annotations.db`` and apply the migrations in ``schema/``.

A ``sqlite3`` connection is bound to its thread, so every request and every
worker opens its own through :func:`connect`.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import logging
import os
import re
import shutil
import sqlite3
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import sqlite_utils

from prepare._holders import alone, hold
from prepare._wal import wal_losses
from prepare.errors import BadRequest, ConfigError, Conflict
from prepare.settings import Settings

log = logging.getLogger(__name__)
_MIGRATION = re.compile(r"^(\d{4})_[a-z0-9_]+\.sql$")


def utcnow() -> str:
    """The current UTC time as ISO 8601 text, the form every ``*_at`` column stores."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


def inserted_id(cur: sqlite3.Cursor) -> int:
    """The row id an INSERT made (sqlite3 types it optional: a cursor that inserted nothing)."""
    if cur.lastrowid is None:
        raise RuntimeError("the statement inserted no row")
    return cur.lastrowid


def insert_row(db: sqlite_utils.Database, table: str, row: dict) -> int:
    """Insert ``row`` (column: value) inside the caller's transaction, which sqlite-utils'
    ``insert`` would commit; the new row's id. ``table`` and the columns are ours, never a
    request's."""
    cols = ", ".join(row)
    cur = db.execute(
        f"INSERT INTO {table} ({cols}) VALUES ({', '.join('?' * len(row))})", list(row.values())
    )
    return inserted_id(cur)


def id_chunks(ids: Sequence[int], size: int = 500) -> Iterator[tuple[list[int], str]]:
    """``ids`` in chunks under SQLite's limit of bound parameters, each with its ``?, ?``
    marks for an ``IN (...)``."""
    ids = list(ids)
    for k in range(0, len(ids), size):
        chunk = ids[k : k + size]
        yield chunk, ", ".join("?" * len(chunk))


def migrations(schema_dir: Path) -> list[tuple[int, Path]]:
    """The numbered ``NNNN_name.sql`` files of ``schema_dir``, in order."""
    if not schema_dir.is_dir():
        raise ConfigError(f"schema folder {schema_dir} does not exist", key="PREPARE_SCHEMA_DIR")
    found = []
    for path in sorted(schema_dir.iterdir()):
        match = _MIGRATION.match(path.name)
        if match:
            found.append((int(match.group(1)), path))
    numbers = [n for n, _ in found]
    if numbers != list(range(1, len(numbers) + 1)):
        raise ConfigError(
            f"migrations in {schema_dir} must be numbered 0001, 0002, ... without "
            f"gaps; found {numbers}",
            key="PREPARE_SCHEMA_DIR",
        )
    return found


def connect(settings: Settings, *, migrate: bool = False) -> sqlite_utils.Database:
    """A new connection to the settings' database, in WAL mode.

    ``migrate=True`` applies pending migrations; the app does that once at
    start-up, not per request.
    """
    if not settings.data_dir.is_dir():
        settings.data_dir.mkdir(parents=True, exist_ok=True)
    hold(settings.db_path)  # for this process's life: a restore then refuses (prepare._holders)
    damage = _keep_damaged_wal(settings) if migrate else None  # before SQLite replays it
    # One connection per request or worker, never shared at once; FastAPI may run a request's
    # dependency and its endpoint on different threads, hence check_same_thread=False.
    conn = sqlite3.connect(
        settings.db_path, timeout=30, isolation_level=None, check_same_thread=False
    )
    conn.execute("PRAGMA busy_timeout = 30000")
    conn.execute("PRAGMA foreign_keys = ON")
    db = sqlite_utils.Database(conn)
    if migrate:
        db.execute("PRAGMA journal_mode = WAL")
        apply_migrations(db, settings.schema_dir)
    if damage is not None:
        _warn_damage(db, settings, damage)
    return db


def _keep_damaged_wal(settings: Settings) -> dict | None:
    """What the WAL will lose (:func:`prepare._wal.wal_losses`), with a copy of it kept
    beside the database for whoever tries to recover the rest by hand."""
    damage = wal_losses(settings.db_path)
    if damage is not None:  # read again: a live writer's frame half read the first time
        time.sleep(0.1)
        damage = wal_losses(settings.db_path)
    if damage is not None:
        stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
        kept = settings.data_dir / f"damaged-{stamp}.db-wal"
        shutil.copy(f"{settings.db_path}-wal", kept)
        damage["kept_copy"] = str(kept)
    return damage


def _warn_damage(db: sqlite_utils.Database, settings: Settings, damage: dict) -> None:
    """Say loudly that committed work was lost: in the log and in the audit log, which the
    admin page shows at its top. Then the WAL is checkpointed and emptied, so it is said
    once (its damaged tail is in the kept copy)."""
    log.error(
        "%s: %s (%d committed transactions, %d pages, will not be replayed; the log is kept "
        "as %s). To get them back, stop the app and its worker, then restore the latest "
        "backup (prepare restore FILE; scheduled ones are in %s).",
        settings.db_path,
        damage["why"],
        damage["lost_commits"],
        damage["lost_frames"],
        damage["kept_copy"],
        settings.data_dir / "backups",
    )
    db.execute(
        "INSERT INTO audit_log (at, actor, action, target, detail) VALUES (?, ?, ?, ?, ?)",
        [utcnow(), "system", "database damaged", str(settings.db_path), json.dumps(damage)],
    )
    db.execute("PRAGMA wal_checkpoint(TRUNCATE)")


def apply_migrations(db: sqlite_utils.Database, schema_dir: Path) -> list[int]:
    """Apply every migration not yet recorded in ``schema_migrations``; return their numbers."""
    db.execute(
        "CREATE TABLE IF NOT EXISTS schema_migrations "
        "(version INTEGER PRIMARY KEY, name TEXT NOT NULL, applied_at TEXT NOT NULL)"
    )
    done = {row[0] for row in db.execute("SELECT version FROM schema_migrations").fetchall()}
    applied = []
    for number, path in migrations(schema_dir):
        if number in done:
            continue
        _apply(db, number, path)
        applied.append(number)
    return applied


FK_OFF = "-- foreign_keys: off"


def _apply(db: sqlite_utils.Database, number: int, path: Path) -> None:
    """One transaction per migration: a failing one leaves the database as it was. A
    migration that rebuilds a table says so on its first line (:data:`FK_OFF`): it runs with
    foreign keys off, as SQLite's rebuild procedure asks (a DROP would otherwise delete the
    rows other tables point to), and commits only if every reference still holds."""
    sql = path.read_text()
    fk_off = sql.startswith(FK_OFF)
    if fk_off:
        db.conn.execute("PRAGMA foreign_keys = OFF")
    db.conn.execute("BEGIN IMMEDIATE")
    try:
        for statement in _statements(sql):
            db.conn.execute(statement)
        broken = db.conn.execute("PRAGMA foreign_key_check").fetchall() if fk_off else []
        if broken:
            raise sqlite3.IntegrityError(f"migration {path.name} broke references: {broken[:5]}")
        db.conn.execute(
            "INSERT INTO schema_migrations VALUES (?, ?, ?)", (number, path.name, utcnow())
        )
    except Exception:
        db.conn.execute("ROLLBACK")
        raise
    else:
        db.conn.execute("COMMIT")
    finally:
        if fk_off:  # after the transaction: inside one the pragma does nothing
            db.conn.execute("PRAGMA foreign_keys = ON")


def _statements(sql: str) -> list[str]:
    """Split a migration into statements (``executescript`` would commit on its own)."""
    statements, current = [], ""
    for line in sql.splitlines(keepends=True):
        current += line
        if sqlite3.complete_statement(current):
            if current.strip():
                statements.append(current)
            current = ""
    if current.strip() and not current.strip().startswith("--"):
        statements.append(current)
    return statements


@contextlib.contextmanager
def transaction(db: sqlite_utils.Database) -> Iterator[sqlite_utils.Database]:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (or ``ROLLBACK`` on error): one writer at a time.

    Nested inside another, it is a savepoint: an error rolls back the inner part only, and
    the whole commits once with the outer one (a label and its audit row: one disk sync)."""
    if db.conn.in_transaction:
        db.conn.execute("SAVEPOINT nested")
        try:
            yield db
        except BaseException:
            db.conn.execute("ROLLBACK TO nested")
            db.conn.execute("RELEASE nested")
            raise
        db.conn.execute("RELEASE nested")
        return
    with _WRITERS:
        db.conn.execute("BEGIN IMMEDIATE")
        try:
            yield db
        except BaseException:
            db.conn.execute("ROLLBACK")
            raise
        db.conn.execute("COMMIT")


# Writers in this process queue on a lock, not on SQLite's busy handler: that one polls in
# sleeps of 1 ms growing to 100 ms, and under 20 clients it turned a 5 ms write into hundreds.
# Other processes (the worker) still meet busy_timeout. Re-entrant, so a thread that opens a
# second connection inside a transaction waits on SQLite as before instead of on itself.
_WRITERS = threading.RLock()


def json_default(o):
    """``json.dumps(..., default=json_default)``: numpy scalars and arrays become plain JSON
    (job results, model records and cards hold them); anything else is an error."""
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"a {type(o).__name__} is not JSON")


def integrity(db: sqlite_utils.Database) -> str:
    """``PRAGMA integrity_check``: "ok" or the first problem."""
    return db.execute("PRAGMA integrity_check").fetchone()[0]


def backup(settings: Settings, out: Path) -> dict[str, int | str]:
    """Copy annotations.db to ``out`` with SQLite's online backup API (the app may keep
    writing meanwhile); the copy is checked and written beside ``out``, then renamed."""
    out = Path(out)
    if out.exists() and out.is_dir():
        raise BadRequest(f"{out} is a folder; give the backup's file name")
    tmp = out.with_name(out.name + ".tmp")
    src = sqlite3.connect(settings.db_path)
    dst = sqlite3.connect(tmp)
    try:
        src.backup(dst)
        check = dst.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        dst.close()
        src.close()
    if check != "ok":
        tmp.unlink(missing_ok=True)
        raise Conflict(f"the backup failed its integrity check: {check}")
    os.replace(tmp, out)
    return {"path": str(out), "bytes": out.stat().st_size, "integrity": check}


def scheduled_backup(settings: Settings, now: float | None = None) -> Path | None:
    """The worker's backup: when the newest of ``$PREPARE_DATA_DIR/backups/`` is older than
    ``PREPARE_BACKUP_EVERY_H`` (or there is none), a new one through :func:`backup`, and the
    oldest dropped past ``PREPARE_BACKUP_KEEP``. Its path, or None when none was due."""
    if settings.backup_every_h <= 0 or not settings.db_path.exists():
        return None
    folder = settings.data_dir / "backups"
    folder.mkdir(parents=True, exist_ok=True)
    now = time.time() if now is None else now
    kept = sorted(folder.glob("annotations-*.db"), key=lambda p: p.stat().st_mtime)
    if kept and now - kept[-1].stat().st_mtime < settings.backup_every_h * 3600:
        return None
    stamp = _dt.datetime.fromtimestamp(now, _dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    out = folder / f"annotations-{stamp}.db"
    backup(settings, out)
    for old in [*kept, out][: max(0, len(kept) + 1 - settings.backup_keep)]:
        old.unlink(missing_ok=True)
    return out


def restore(settings: Settings, source: Path) -> dict[str, int | str]:
    """Replace annotations.db with a backup. The backup must be an intact PrePARE database;
    the current one is kept as annotations.db.before-restore. Refused (Conflict) while
    another process has the database open: stop the app and its worker first."""
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    with alone(settings.db_path):
        return _restore(settings, source)


def _restore(settings: Settings, source: Path) -> dict[str, int | str]:
    source = Path(source)
    try:
        src = sqlite3.connect(f"file:{source}?mode=ro", uri=True)
        check = src.execute("PRAGMA integrity_check").fetchone()[0]
        versions = [r[0] for r in src.execute("SELECT version FROM schema_migrations")]
    except sqlite3.DatabaseError as exc:
        raise BadRequest(f"{source} is not a PrePARE backup: {exc}") from None
    if check != "ok" or not versions:
        src.close()
        raise BadRequest(f"{source} is not an intact PrePARE backup ({check})")
    known = max(int(p.name[:4]) for p in settings.schema_dir.glob("[0-9][0-9][0-9][0-9]_*.sql"))
    if max(versions) > known:
        src.close()
        raise BadRequest(
            f"{source} is at schema version {max(versions)}, newer than this version's "
            f"{known}: restore it with the version that wrote it"
        )
    if settings.db_path.exists():
        keep = sqlite3.connect(settings.data_dir / "annotations.db.before-restore")
        live = sqlite3.connect(settings.db_path)
        live.backup(keep)
        keep.close()
    else:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        live = sqlite3.connect(settings.db_path)
    try:
        src.backup(live)
    finally:
        live.close()
        src.close()
    return {"path": str(settings.db_path), "migrations": max(versions), "integrity": check}
