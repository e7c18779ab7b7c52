"""ROS 1 ``.bag`` (through rosbags) and ROS 2 ``.db3`` (its SQLite tables, read directly)."""

from __future__ import annotations

import functools
import sqlite3
from pathlib import Path

from prepare.errors import CorruptLog
from prepare.ingest._bounded import DEFAULT_RATIO, Budget, decompress
from prepare.ingest._mcap import MAX_MESSAGES
from prepare.ingest._sources import Channel, Contents


def read_db3(path: Path, *, inflate_ratio: float = DEFAULT_RATIO) -> Contents:
    """A rosbag2 SQLite file: the ``topics`` and ``messages`` tables, opened read-only. Both
    must be plain tables (no view, no virtual table, no generated or hidden column) and the
    file may hold no trigger: each of those computes values instead of storing them (a
    recursive view returns megabyte blobs forever, a generated column of 12 bytes of SQL
    makes 800 MB), while the file's size bounds what a plain table stores. Every text and
    blob is measured in SQL before Python reads it; rows are read with a LIMIT and their
    bytes counted against the same cap."""
    budget = Budget(path.stat().st_size, inflate_ratio)
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            _check_db3_schema(conn)
            topics = _topics(conn)
            channels = {
                tid: Channel(topic=name, type=typ, encoding=fmt, schema_encoding="ros2msg")
                for tid, name, typ, fmt in topics
            }
            wanted = [tid for tid, ch in channels.items() if ch.role]
            if wanted:
                marks = ",".join("?" * len(wanted))
                rows = conn.execute(
                    f"SELECT topic_id, timestamp, CASE WHEN length(data) <= ? THEN data END, "
                    f"length(data) FROM messages WHERE topic_id IN ({marks}) ORDER BY id LIMIT ?",
                    [budget.total, *wanted, MAX_MESSAGES + 1],
                )
                for n, (tid, stamp, data, size) in enumerate(rows):
                    if n == MAX_MESSAGES:
                        raise CorruptLog(f"over {MAX_MESSAGES} messages: refused; split the log")
                    budget.take(int(size or 0), "the messages table")
                    channels[tid].datas.append(bytes(data))
                    channels[tid].log_times.append(int(stamp))
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        raise CorruptLog(f"not a readable ROS 2 .db3 bag: {exc}") from None
    return Contents("ros2db3", list(channels.values()))


MAX_TEXT = 1024  # a topic's name, type or serialization format


def _topics(conn: sqlite3.Connection) -> list[tuple]:
    """The topics, each text measured before it is read."""
    rows = conn.execute(
        "SELECT id, substr(name, 1, ?), substr(type, 1, ?), substr(serialization_format, 1, ?), "
        "max(length(name), length(type), length(serialization_format)) FROM topics LIMIT 100000",
        [MAX_TEXT, MAX_TEXT, MAX_TEXT],
    ).fetchall()
    for tid, *_, longest in rows:
        if (longest or 0) > MAX_TEXT:
            raise CorruptLog(
                f"topic {tid} of this .db3 has a name, type or format of {longest} characters, "
                f"over the {MAX_TEXT} a ROS 2 topic takes: refused",
                topic_id=tid,
            )
    return [row[:4] for row in rows]


def _check_db3_schema(conn: sqlite3.Connection) -> None:
    kinds = dict(
        conn.execute(
            "SELECT name, CASE WHEN type = 'table' AND upper(substr(ltrim(sql), 1, 20)) = "
            "'CREATE VIRTUAL TABLE' THEN 'virtual table' ELSE type END FROM sqlite_master "
            "WHERE name IN ('topics', 'messages')"
        ).fetchall()
    )
    for name in ("topics", "messages"):
        if kinds.get(name) != "table":
            what = f"a {kinds[name]}" if name in kinds else "missing"
            raise CorruptLog(
                f"not a ROS 2 .db3 bag: {name!r} is {what}, expected a table",
                table=name,
                kind=kinds.get(name),
            )
        computed = [
            r[1] for r in conn.execute(f"PRAGMA table_xinfo({name})").fetchall() if r[6] != 0
        ]
        if computed:
            raise CorruptLog(
                f"not a ROS 2 .db3 bag: {name!r} has a generated or hidden column "
                f"({str(computed[0])[:64]!r}), expected stored columns only: refused",
                table=name,
            )
    triggers = [
        r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'trigger' LIMIT 5")
    ]
    if triggers:
        raise CorruptLog(
            f"a ROS 2 .db3 bag holds no triggers; this one has {triggers[0]!r}: refused",
            trigger=triggers[0],
        )


def read_ros1_bag(path: Path, *, inflate_ratio: float = DEFAULT_RATIO) -> Contents:
    """A ROS 1 bag; messages keep their ROS 1 serialisation for the fast decoder."""
    # here, not at the top: keeps rosbags out of start-up
    from rosbags.rosbag1 import Reader
    from rosbags.rosbag1.reader import ReaderError

    try:
        with Reader(path) as reader:
            channels: dict[int, Channel] = {}
            for conn in reader.connections:
                channels[conn.id] = Channel(
                    topic=conn.topic,
                    type=conn.msgtype,
                    encoding="ros1",
                    schema_encoding="ros1msg",
                    schema=conn.msgdef.data.encode() if hasattr(conn.msgdef, "data") else b"",
                )
            wanted = [c for c in reader.connections if channels[c.id].role]
            _bound_chunks(reader, Budget(path.stat().st_size, inflate_ratio))
            for conn, stamp, raw in reader.messages(connections=wanted):
                channels[conn.id].datas.append(bytes(raw))
                channels[conn.id].log_times.append(int(stamp))
    except ReaderError as exc:
        raise CorruptLog(f"not a readable ROS 1 bag: {exc}") from None
    return Contents("ros1bag", list(channels.values()))


def _bound_chunks(reader, budget: Budget) -> None:
    """Give each chunk of an open rosbags Reader the bounded decompressor, with the size its
    header states (rosbags calls ``bz2.decompress``, which reads every extra stream)."""
    # here, not at the top: keeps rosbags out of start-up
    from rosbags.rosbag1.reader import Header, RecordType

    for pos, chunk in list(reader.chunks.items()):
        reader.bio.seek(pos)
        header = Header.read(reader.bio, RecordType.CHUNK)
        codec = header.get_string("compression")
        stated = header.get_uint32("size")
        codec = "" if codec == "none" else codec
        reader.chunks[pos] = chunk._replace(
            decompressor=functools.partial(
                decompress, codec, budget=budget, stated=stated, what=f"the bag chunk at byte {pos}"
            )
        )
