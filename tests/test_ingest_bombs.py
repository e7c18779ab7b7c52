"""A decompression bomb is refused before it is expanded."""

import pytest
from mcap.writer import CompressionType, Writer

from prepare.errors import CorruptLog
from prepare.ingest import read_log
from prepare.robot import JOINTS


def _bomb(path, size):
    """An MCAP whose one JSON JointState channel sits in a zstd chunk of ``size`` zero bytes
    (plus the real message), written by the mcap library with that chunk size."""
    import json

    with path.open("wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, chunk_size=size + 1_000_000)
        w.start()
        sid = w.register_schema("sensor_msgs/msg/JointState", "jsonschema", b"{}")
        cid = w.register_channel("/joint_states", "json", sid)
        pad = w.register_channel("/pad", "json", sid)
        w.add_message(pad, log_time=0, publish_time=0, data=b"0" * size)
        msg = {
            "header": {"stamp": {"sec": 1, "nanosec": 0}},
            "name": list(JOINTS),
            "position": [0.0] * 12,
            "velocity": [0.0] * 12,
            "effort": [0.0] * 12,
        }
        w.add_message(cid, log_time=1, publish_time=1, data=json.dumps(msg).encode())
        w.finish()
    return path


def test_a_chunk_that_expands_a_thousandfold_is_refused(tmp_path):
    path = _bomb(tmp_path / "bomb.mcap", 40_000_000)
    assert path.stat().st_size < 100_000  # 40 MB of zeros in a few kB
    with pytest.raises(CorruptLog, match="decompression bomb"):
        read_log(path)


def test_a_log_with_too_many_messages_is_refused(make_mcap, monkeypatch):
    from prepare.ingest import _mcap

    monkeypatch.setattr(_mcap, "MAX_MESSAGES", 300)
    with pytest.raises(CorruptLog, match="over 300 joint-state messages"):
        read_log(make_mcap(400))
    read_log(make_mcap(200))


# -- one bomb per container, ingested in a subprocess whose peak memory is measured --------
# Each inflates to 1 GiB (2x the 512 MB ceiling); each is refused by name, early.

GIB = 1 << 30


def _zeros_stream(compress, total: int, piece: int = 64 << 20) -> bytes:
    """``total`` zero bytes compressed piecewise (never holding them): one stream."""
    out, zero = [], bytes(piece)
    for _ in range(total // piece):
        out.append(compress(zero))
    return b"".join(out)


def _mcap_record(op: int, body: bytes) -> bytes:
    import struct

    return struct.pack("<BQ", op, len(body)) + body


def _s(text: str) -> bytes:
    import struct

    return struct.pack("<I", len(text)) + text.encode()


def mcap_lying_header(path):
    """An MCAP whose chunk header states the size of its one real message, while its zstd
    frame goes on with 1 GiB of zeros and says so in its own header (a decoder that trusts
    the frame's content size allocates all of it)."""
    import json
    import struct

    import zstandard

    msg = {
        "header": {"stamp": {"sec": 1, "nanosec": 0}},
        "name": list(JOINTS),
        "position": [0.0] * 12,
        "velocity": [0.0] * 12,
        "effort": [0.0] * 12,
    }
    message = _mcap_record(0x05, struct.pack("<HIQQ", 1, 0, 1, 1) + json.dumps(msg).encode())
    c = zstandard.ZstdCompressor(level=1).compressobj(size=len(message) + GIB)
    frame = c.compress(message) + _zeros_stream(c.compress, GIB) + c.flush()
    chunk = (
        struct.pack("<QQQI", 1, 1, len(message), 0)
        + _s("zstd")
        + struct.pack("<Q", len(frame))
        + frame
    )
    magic = b"\x89MCAP0\r\n"
    path.write_bytes(
        magic
        + _mcap_record(0x01, _s("") + _s("bomb"))
        + _mcap_record(
            0x03,
            struct.pack("<H", 1)
            + _s("sensor_msgs/msg/JointState")
            + _s("jsonschema")
            + struct.pack("<I", 2)
            + b"{}",
        )
        + _mcap_record(
            0x04, struct.pack("<HH", 1, 1) + _s("/joint_states") + _s("json") + struct.pack("<I", 0)
        )
        + _mcap_record(0x06, chunk)
        + _mcap_record(0x0F, struct.pack("<I", 0))
        + _mcap_record(0x02, struct.pack("<QQI", 0, 0, 0))
        + magic
    )
    return path


def ros1_bz2_streams(path):
    """A real ROS 1 bag (rosbags, bz2 chunks) whose chunk gets extra bz2 streams of 1 GiB of
    zeros; the bag header's index position is moved by what was added."""
    import bz2
    import struct

    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    from prepare.ingest.encode import joint_state_ros1

    store = get_typestore(Stores.ROS1_NOETIC)
    w = Writer(path)
    w.set_compression(Writer.CompressionFormat.BZ2)
    with w:
        msgdef, md5 = store.generate_msgdef("sensor_msgs/msg/JointState")
        conn = w.add_connection(
            "/joint_states", "sensor_msgs/msg/JointState", msgdef=msgdef, md5sum=md5
        )
        for i in range(20):
            w.write(
                conn,
                10**9 + i * 20_000_000,
                joint_state_ros1(
                    10**9 + i * 20_000_000, JOINTS, [0.0] * 12, [0.0] * 12, [0.0] * 12, seq=i
                ),
            )
    raw = bytearray(path.read_bytes())
    fields, pos = _ros1_header(raw, 13)  # the bag header record
    index_field = fields["index_pos"]
    pos = 13 + 4 + struct.unpack_from("<I", raw, 13)[0]
    pos += 4 + struct.unpack_from("<I", raw, pos)[0]  # past the bag header's padding
    chunk_fields, data_at = _ros1_header(raw, pos)
    assert chunk_fields["op"][0] == 5 and chunk_fields["compression"] == b"bz2"
    size = struct.unpack_from("<I", raw, data_at)[0]
    one = bz2.compress(bytes(64 << 20))
    extra = one * (GIB // (64 << 20))
    struct.pack_into("<I", raw, data_at, size + len(extra))
    end = data_at + 4 + size
    raw[end:end] = extra
    (index_pos,) = struct.unpack_from("<Q", raw, index_field)
    struct.pack_into("<Q", raw, index_field, index_pos + len(extra))
    path.write_bytes(bytes(raw))
    return path


def _ros1_header(raw, at):
    """({name: value or the value's offset for index_pos}, offset after the header)."""
    import struct

    (n,) = struct.unpack_from("<I", raw, at)
    pos, fields = at + 4, {}
    while pos < at + 4 + n:
        (flen,) = struct.unpack_from("<I", raw, pos)
        name, _, value = bytes(raw[pos + 4 : pos + 4 + flen]).partition(b"=")
        start = pos + 4 + len(name) + 1
        fields[name.decode()] = start if name == b"index_pos" else value
        pos += 4 + flen
    return fields, pos


def db3_recursive_view(path):
    """A .db3 whose ``messages`` is a recursive view of megabyte blobs, without end."""
    import sqlite3

    conn = sqlite3.connect(path)
    conn.executescript(
        "CREATE TABLE topics (id INTEGER PRIMARY KEY, name TEXT, type TEXT, "
        "serialization_format TEXT, offered_qos_profiles TEXT);"
        "INSERT INTO topics VALUES (1, '/joint_states', 'sensor_msgs/msg/JointState', 'cdr', '');"
        "CREATE VIEW messages AS WITH RECURSIVE r(id) AS (SELECT 1 UNION ALL SELECT id + 1 FROM "
        "r) SELECT id, 1 AS topic_id, id AS timestamp, zeroblob(1000000) AS data FROM r;"
    )
    conn.close()
    return path


def _db3_generated(path, column: str, expression: str):
    """A .db3 of a few KB whose ``topics`` or ``messages`` is a plain table with a virtual
    generated column that computes ``expression`` (the outside probe's 12 KB file drove the
    worker to 21 GB with an 800 MB name)."""
    import sqlite3

    conn = sqlite3.connect(path)
    if column == "name":
        conn.executescript(
            "CREATE TABLE topics (id INTEGER PRIMARY KEY, type TEXT, serialization_format "
            f"TEXT, offered_qos_profiles TEXT, name TEXT GENERATED ALWAYS AS ({expression}) "
            "VIRTUAL);"
            "INSERT INTO topics (id, type, serialization_format, offered_qos_profiles) VALUES "
            "(1, 'sensor_msgs/msg/JointState', 'cdr', '');"
            "CREATE TABLE messages (id INTEGER PRIMARY KEY, topic_id INTEGER, timestamp INTEGER, "
            "data BLOB);"
        )
    else:
        conn.executescript(
            "CREATE TABLE topics (id INTEGER PRIMARY KEY, name TEXT, type TEXT, "
            "serialization_format TEXT, offered_qos_profiles TEXT);"
            "INSERT INTO topics VALUES (1, '/joint_states', 'sensor_msgs/msg/JointState', "
            "'cdr', '');"
            "CREATE TABLE messages (id INTEGER PRIMARY KEY, topic_id INTEGER, timestamp "
            f"INTEGER, data BLOB GENERATED ALWAYS AS ({expression}) VIRTUAL);"
            "INSERT INTO messages (id, topic_id, timestamp) VALUES (1, 1, 1);"
        )
    conn.close()
    return path


def db3_generated_name(path):
    return _db3_generated(path, "name", "'/joint_states' || CAST(zeroblob(800000000) AS TEXT)")


def db3_generated_data(path):
    return _db3_generated(path, "data", "zeroblob(900000000)")


PROBE = """
import json, sys
from prepare.db import connect
from prepare.errors import PrepareError
from prepare.ingest import ingest_file
from prepare.settings import Settings
s = Settings(data_dir=sys.argv[2])
try:
    ingest_file(connect(s, migrate=True), s, sys.argv[1])
    out = {"accepted": True}
except PrepareError as exc:
    out = {"code": exc.code, "status": exc.http_status, "message": exc.message}
# VmHWM: this process image's peak resident memory (ru_maxrss would also count the forking
# parent's, which Linux carries across exec)
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM:")][0]
out["peak_mb"] = int(hwm.split()[1]) / 1024
print(json.dumps(out))
"""


@pytest.mark.parametrize(
    "make, name, code, says",
    [
        (mcap_lying_header, "lying.mcap", "decompression_bomb", "the chunk at byte"),
        (ros1_bz2_streams, "streams.bag", "decompression_bomb", "the bag chunk at byte"),
        (db3_recursive_view, "view.db3", "corrupt_log", "'messages' is a view"),
        (db3_generated_name, "name.db3", "corrupt_log", "'topics' has a generated or hidden"),
        (db3_generated_data, "data.db3", "corrupt_log", "'messages' has a generated or hidden"),
    ],
)
@pytest.mark.slow
def test_every_containers_bomb_is_refused_by_name_under_512_mb(tmp_path, make, name, code, says):
    import json
    import subprocess
    import sys

    path = make(tmp_path / name)
    assert path.stat().st_size < 2_000_000
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, str(path), str(tmp_path / "data")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out.get("code") == code and 400 <= out["status"] < 500, out
    assert says in out["message"] and ("bomb" in out["message"] or code != "decompression_bomb")
    assert out["peak_mb"] < 512, out


def test_a_db3_with_a_trigger_or_a_view_for_topics_is_refused(tmp_path):
    import sqlite3

    from test_bags import _db3

    trig = _db3(tmp_path / "trig.db3", [])
    conn = sqlite3.connect(trig)
    conn.execute("CREATE TRIGGER t AFTER INSERT ON topics BEGIN SELECT 1; END")
    conn.commit()
    conn.close()
    with pytest.raises(CorruptLog, match="no triggers; this one has 't'"):
        read_log(trig)
    view = tmp_path / "view.db3"
    conn = sqlite3.connect(view)
    conn.executescript(
        "CREATE TABLE messages (id INTEGER PRIMARY KEY, topic_id INTEGER, "
        "timestamp INTEGER, data BLOB); CREATE VIEW topics AS SELECT 1 AS id, "
        "'/joint_states' AS name, 'x' AS type, 'cdr' AS serialization_format;"
    )
    conn.close()
    with pytest.raises(CorruptLog, match="'topics' is a view, expected a table"):
        read_log(view)


def test_the_file_cap_holds_for_a_chunk_that_tells_the_truth(tmp_path):
    """A chunk whose header is honest but inflates past the file's ratio: refused; with a
    ratio above its own, read."""
    from prepare.errors import DecompressionBomb

    path = _bomb(tmp_path / "honest.mcap", 5_000_000)
    ratio = 5_000_000 / path.stat().st_size
    with pytest.raises(DecompressionBomb, match="PREPARE_MAX_INFLATE_RATIO"):
        read_log(path, inflate_ratio=ratio / 2)
    read_log(path, inflate_ratio=ratio * 2)


def test_a_db3_topic_text_is_measured_before_it_is_read(tmp_path):
    """A stored topic name of 5,000 characters: refused by its length, read by SQL only as
    far as the cap."""
    import sqlite3

    from test_bags import _db3

    from prepare.errors import CorruptLog
    from prepare.ingest._bags import read_db3

    path = _db3(tmp_path / "long.db3", [])
    conn = sqlite3.connect(path)
    conn.execute("UPDATE topics SET name = ?", ["/joint_states" + "x" * 5000])
    conn.commit()
    conn.close()
    with pytest.raises(CorruptLog, match="topic 1 of this .db3 has a name, type or format of 5013"):
        read_db3(path)


def test_a_virtual_table_is_refused(tmp_path):
    import sqlite3

    from prepare.errors import CorruptLog
    from prepare.ingest._bags import read_db3

    path = tmp_path / "fts.db3"
    conn = sqlite3.connect(path)
    conn.executescript(
        "CREATE VIRTUAL TABLE topics USING fts5(name, type, serialization_format);"
        "CREATE TABLE messages (id INTEGER PRIMARY KEY, topic_id INTEGER, timestamp INTEGER, "
        "data BLOB);"
    )
    conn.close()
    with pytest.raises(CorruptLog, match="'topics' is a virtual table, expected a table"):
        read_db3(path)


def test_a_failed_jobs_stored_message_is_bounded(db):
    import json

    from prepare.errors import MAX_CHARS as MAX_ERROR_CHARS
    from prepare.jobs import DetectParams, enqueue
    from prepare.jobs._queue import finish

    job = enqueue(db, DetectParams(run_id=1))
    finish(db, job, "failed", error={"code": "corrupt_log", "message": "x" * 10**6})
    stored = json.loads(db.execute("SELECT error FROM jobs WHERE id = ?", [job]).fetchone()[0])
    assert len(stored["message"]) <= MAX_ERROR_CHARS
    assert stored["message"].endswith("(1000000 characters, cut)")
