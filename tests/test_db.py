import sqlite3

import pytest

from prepare.db import apply_migrations, connect, migrations, transaction
from prepare.errors import ConfigError
from prepare.settings import REPO_ROOT


def test_migrations_apply_once_in_wal_mode(settings):
    db = connect(settings, migrate=True)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    versions = [r[0] for r in db.execute("SELECT version FROM schema_migrations")]
    assert versions == [n for n, _ in migrations(REPO_ROOT / "schema")]
    assert apply_migrations(db, settings.schema_dir) == []
    assert {"runs", "jobs"} <= set(db.table_names())


def test_migration_numbers_must_not_have_gaps(tmp_path):
    (tmp_path / "0001_a.sql").write_text("CREATE TABLE a (x);")
    (tmp_path / "0003_c.sql").write_text("CREATE TABLE c (x);")
    with pytest.raises(ConfigError, match="without gaps"):
        migrations(tmp_path)


def test_a_failing_migration_leaves_nothing(tmp_path, settings):
    schema = tmp_path / "schema"
    schema.mkdir()
    (schema / "0001_ok.sql").write_text("CREATE TABLE a (x);\nCREATE TABLE b (y);")
    (schema / "0002_bad.sql").write_text("CREATE TABLE c (x);\nTHIS IS NOT SQL;")
    db = connect(settings)
    with pytest.raises(sqlite3.OperationalError):
        apply_migrations(db, schema)
    assert set(db.table_names()) == {"schema_migrations", "a", "b"}
    assert [r[0] for r in db.execute("SELECT version FROM schema_migrations")] == [1]


def test_a_nested_transaction_rolls_back_alone_and_commits_with_the_outer(settings):
    db = connect(settings, migrate=True)
    db.execute("CREATE TABLE t (x INTEGER)")
    with transaction(db):
        db.execute("INSERT INTO t VALUES (1)")
        with pytest.raises(ZeroDivisionError):
            with transaction(db):
                db.execute("INSERT INTO t VALUES (2)")
                raise ZeroDivisionError
        with transaction(db):
            db.execute("INSERT INTO t VALUES (3)")
        other = connect(settings)
        assert other.execute("SELECT COUNT(*) FROM t").fetchone()[0] == 0  # not yet committed
    assert [r[0] for r in other.execute("SELECT x FROM t ORDER BY x")] == [1, 3]
    assert not db.conn.in_transaction
