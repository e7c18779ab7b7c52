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
        msg = {"header": {"stamp": {"sec": 1, "nanosec": 0}}, "name": list(JOINTS),
               "position": [0.0] * 12, "velocity": [0.0] * 12, "effort": [0.0] * 12}
        w.add_message(cid, log_time=1, publish_time=1, data=json.dumps(msg).encode())
        w.finish()
    return path


def test_a_chunk_that_expands_a_thousandfold_is_refused(tmp_path):
    path = _bomb(tmp_path / "bomb.mcap", 40_000_000)
    assert path.stat().st_size < 100_000                  # 40 MB of zeros in a few kB
    with pytest.raises(CorruptLog, match="decompression bomb"):
        read_log(path)


def test_a_log_with_too_many_messages_is_refused(make_mcap, monkeypatch):
    from prepare.ingest import _mcap
    monkeypatch.setattr(_mcap, "MAX_MESSAGES", 300)
    with pytest.raises(CorruptLog, match="over 300 joint-state messages"):
        read_log(make_mcap(400))
    read_log(make_mcap(200))
