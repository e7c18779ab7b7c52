"""ROS 1 ``.bag`` (through rosbags) and ROS 2 ``.db3`` (its SQLite tables, read directly)."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from prepare.errors import CorruptLog
from prepare.ingest._sources import Channel, Contents


def read_db3(path: Path) -> Contents:
    """A rosbag2 SQLite file: the ``topics`` and ``messages`` tables, opened read-only."""
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            topics = conn.execute(
                "SELECT id, name, type, serialization_format FROM topics").fetchall()
            channels = {tid: Channel(topic=name, type=typ, encoding=fmt, schema_encoding="ros2msg")
                        for tid, name, typ, fmt in topics}
            wanted = [tid for tid, ch in channels.items() if ch.role]
            if wanted:
                marks = ",".join("?" * len(wanted))
                rows = conn.execute(f"SELECT topic_id, timestamp, data FROM messages "
                                    f"WHERE topic_id IN ({marks}) ORDER BY id", wanted)
                for tid, stamp, data in rows:
                    channels[tid].datas.append(bytes(data))
                    channels[tid].log_times.append(int(stamp))
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        raise CorruptLog(f"not a readable ROS 2 .db3 bag: {exc}") from None
    return Contents("ros2db3", list(channels.values()))


def read_ros1_bag(path: Path) -> Contents:
    """A ROS 1 bag; messages keep their ROS 1 serialisation for the fast decoder."""
    from rosbags.rosbag1 import Reader
    from rosbags.rosbag1.reader import ReaderError

    try:
        with Reader(path) as reader:
            channels: dict[int, Channel] = {}
            for conn in reader.connections:
                channels[conn.id] = Channel(topic=conn.topic, type=conn.msgtype, encoding="ros1",
                                            schema_encoding="ros1msg",
                                            schema=conn.msgdef.data.encode()
                                            if hasattr(conn.msgdef, "data") else b"")
            wanted = [c for c in reader.connections if channels[c.id].role]
            for conn, stamp, raw in reader.messages(connections=wanted):
                channels[conn.id].datas.append(bytes(raw))
                channels[conn.id].log_times.append(int(stamp))
    except ReaderError as exc:
        raise CorruptLog(f"not a readable ROS 1 bag: {exc}") from None
    return Contents("ros1bag", list(channels.values()))
