"""Issue 30 item 10: a write-ahead log that SQLite will not wholly replay is reported, loudly,
before the first connection replays it; a whole log or one with an earlier generation's
leftovers is not."""

import dataclasses
import logging
import sqlite3

import pytest
from helpers import crashed_wal, damage_wal

from prepare import auth
from prepare._wal import wal_losses
from prepare.db import connect


def _crashed_copy(settings, tmp_path, rows: int, *, restart_after: int | None = None):
    out = tmp_path / "crashed"
    crashed_wal(settings, out, rows, restart_after=restart_after)
    return dataclasses.replace(settings, data_dir=out)


def _rows(s):
    conn = sqlite3.connect(s.db_path)
    try:
        return conn.execute("SELECT COUNT(*) FROM audit_log WHERE action = 'label'").fetchone()[0]
    finally:
        conn.close()


def test_a_whole_wal_is_not_reported(settings, tmp_path):
    s = _crashed_copy(settings, tmp_path, 60)
    assert wal_losses(s.db_path) is None
    assert _rows(s) == 60


def test_an_earlier_generations_leftovers_are_not_reported(settings, tmp_path):
    s = _crashed_copy(settings, tmp_path, 60, restart_after=50)
    assert wal_losses(s.db_path) is None
    assert _rows(s) == 60


@pytest.mark.parametrize("where", ["middle", "header"])
def test_a_damaged_wal_is_reported_in_the_log_and_the_audit_log(settings, tmp_path, caplog, where):
    s = _crashed_copy(settings, tmp_path, 60)
    data = damage_wal(s.data_dir, where)
    found = wal_losses(s.db_path)
    assert found is not None and found["lost_commits"] >= 1
    with caplog.at_level(logging.ERROR, logger="prepare.db"):
        db = connect(s, migrate=True)
    kept = _rows(s)
    assert kept < 60
    if where == "header":
        assert kept == 0
    assert "write-ahead log is damaged" in caplog.text and "prepare restore" in caplog.text
    assert (s.data_dir / entry_copy(db)).read_bytes() == bytes(data)  # the evidence kept
    entry = next(e for e in auth.audit_entries(db) if e["action"] == "database damaged")
    assert entry["actor"] == "system" and entry["detail"]["lost_commits"] == found["lost_commits"]
    assert wal_losses(s.db_path) is None  # reported once: the WAL was emptied
    connect(s, migrate=True).close()
    assert [e["action"] for e in auth.audit_entries(db)].count("database damaged") == 1
    db.close()


def entry_copy(db):
    from pathlib import Path

    e = next(e for e in auth.audit_entries(db) if e["action"] == "database damaged")
    return Path(e["detail"]["kept_copy"]).name
