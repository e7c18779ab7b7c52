"""Backup with SQLite's online backup API while labels are written, and restore."""

import os
import sqlite3
import threading

import pytest

from prepare import cli
from prepare.db import backup, connect, integrity, restore
from prepare.errors import PrepareError


def _labels(db):
    return db.execute("SELECT COUNT(*) FROM label_events").fetchone()[0]


@pytest.mark.slow
def test_backup_during_writes_then_restore(labelled, tmp_path, monkeypatch, capsys):
    s, db = labelled
    before = _labels(db)
    stop = threading.Event()

    def write():
        w = connect(s)
        while not stop.is_set():
            w.execute(
                "INSERT INTO label_events (run_id, start_ns, end_ns, verdict, annotator, "
                "created_at) VALUES (1, 0, 1, 'unsure', 'w', 'now')"
            )
        w.close()

    t = threading.Thread(target=write)
    t.start()
    try:
        out = backup(s, tmp_path / "b.db")
    finally:
        stop.set()
        t.join()
    assert out["integrity"] == "ok"
    copy = sqlite3.connect(tmp_path / "b.db")
    n = copy.execute("SELECT COUNT(*) FROM label_events").fetchone()[0]
    copy.close()
    assert n >= before and _labels(db) >= n
    db.execute("DELETE FROM label_events WHERE annotator = 'w'")
    db.execute("DELETE FROM leases")
    monkeypatch.setenv("PREPARE_DATA_DIR", str(s.data_dir))
    assert cli.main(["restore", str(tmp_path / "b.db")]) == 0
    assert "restored" in capsys.readouterr().out
    fresh = connect(s)
    assert _labels(fresh) == n and integrity(fresh) == "ok"
    assert (s.data_dir / "annotations.db.before-restore").is_file()
    assert cli.main(["backup", "-o", str(tmp_path / "c.db")]) == 0
    assert (tmp_path / "c.db").is_file() and not (tmp_path / "c.db.tmp").exists()


def test_restore_refuses_what_is_not_a_backup(settings, tmp_path):
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"not a database at all" * 100)
    with pytest.raises(PrepareError, match="not a PrePARE backup"):
        restore(settings, junk)
    empty = tmp_path / "empty.db"
    sqlite3.connect(empty).execute("CREATE TABLE t (x)").connection.commit()
    with pytest.raises(PrepareError, match="not a PrePARE backup"):
        restore(settings, empty)


def test_the_worker_backs_up_on_schedule_and_keeps_the_newest(settings, db):
    """PREPARE_BACKUP_EVERY_H: a backup when none is newer than the period, the oldest
    dropped past PREPARE_BACKUP_KEEP; each is an intact copy that restore takes."""
    import dataclasses
    import os
    import time

    from prepare.db import restore, scheduled_backup

    s = dataclasses.replace(settings, backup_every_h=24.0, backup_keep=2)
    assert scheduled_backup(dataclasses.replace(s, backup_every_h=0)) is None  # off
    first = scheduled_backup(s)
    assert first is not None and first.parent == s.data_dir / "backups"
    assert scheduled_backup(s) is None  # not due yet
    made = [first]
    for k in range(1, 4):  # as if 25 hours passed each time
        os.utime(made[-1], (time.time() - 25 * 3600,) * 2)
        made.append(scheduled_backup(s, now=time.time() + k))
    kept = sorted(p.name for p in (s.data_dir / "backups").glob("annotations-*.db"))
    assert kept == sorted(p.name for p in made[-2:])  # the two newest
    assert restore(s, made[-1])["integrity"] == "ok"


def test_restore_refuses_a_backup_of_a_newer_schema(settings, db, tmp_path):
    import sqlite3

    from prepare.db import backup, restore

    copy = tmp_path / "newer.db"
    backup(settings, copy)
    con = sqlite3.connect(copy)
    con.execute("INSERT INTO schema_migrations VALUES (99, '0099_future.sql', 'now')")
    con.commit()
    con.close()
    with pytest.raises(PrepareError, match="schema version 99, newer than this version.s"):
        restore(settings, copy)


def test_restore_refuses_while_a_worker_has_the_database_open_not_after_it_died(
    settings, db, tmp_path, monkeypatch, capsys
):
    """Issue 43 item 12: a restore under a live app switched its databases. A live holder
    refuses it; a killed one (its lock file left behind) does not."""
    import signal
    import subprocess
    import sys
    import time

    from prepare import cli
    from prepare.db import backup

    backup(settings, tmp_path / "b.db")
    env = {**os.environ, "PREPARE_DATA_DIR": str(settings.data_dir), "PREPARE_BACKUP_EVERY_H": "0"}
    worker = subprocess.Popen([sys.executable, "-m", "prepare", "worker"], env=env)
    try:
        holders = settings.db_path.with_name("annotations.db.holders")
        deadline = time.monotonic() + 30
        while not _held_by(holders, worker.pid):
            assert time.monotonic() < deadline and worker.poll() is None, (
                "the worker never opened it"
            )
            time.sleep(0.1)
        monkeypatch.setenv("PREPARE_DATA_DIR", str(settings.data_dir))
        assert cli.main(["restore", str(tmp_path / "b.db")]) == 1
        said = capsys.readouterr().err
        assert "is open in another process" in said and "stop the app and its worker first" in said
        assert not (settings.data_dir / "annotations.db.before-restore").exists()  # untouched
    finally:
        os.kill(worker.pid, signal.SIGKILL)  # as a crash leaves it: the lock file stays
        worker.wait()
    assert holders.exists() and cli.main(["restore", str(tmp_path / "b.db")]) == 0


def _held_by(path, pid: int) -> bool:
    """Whether process ``pid`` holds a flock on ``path`` (Linux's /proc/locks)."""
    if not path.exists():
        return False
    inode = os.stat(path).st_ino
    for line in open("/proc/locks").read().splitlines():
        parts = line.split()
        if "FLOCK" in parts and parts[4] == str(pid) and parts[5].endswith(f":{inode}"):
            return True
    return False
