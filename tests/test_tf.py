"""Base pose from a TF chain (tf2_msgs/TFMessage) when the log has no odometry."""

import struct

import numpy as np
from helpers import T0_NS
from mcap.writer import Writer

from prepare.ingest import ingest_file, load_arrays
from prepare.ingest.encode import JOINT_STATE_MSG, joint_state_cdr
from prepare.robot import JOINTS


def _string(out: bytearray, text: str) -> None:
    out += b"\x00" * (-(len(out) - 4) % 4)
    raw = text.encode() + b"\x00"
    out += struct.pack("<I", len(raw)) + raw


def tf_cdr(transforms) -> bytes:
    out = bytearray(b"\x00\x01\x00\x00") + struct.pack("<I", len(transforms))
    for stamp, parent, child, xyz, wxyz in transforms:
        out += b"\x00" * (-(len(out) - 4) % 4)
        out += struct.pack("<iI", stamp // 10**9, stamp % 10**9)
        _string(out, parent)
        _string(out, child)
        out += b"\x00" * (-(len(out) - 4) % 8)
        w, x, y, z = wxyz
        out += struct.pack("<7d", *xyz, x, y, z, w)
    return bytes(out)


def test_tf_chain_is_composed_to_the_body(db, settings, tmp_path):
    path = tmp_path / "tf.mcap"
    yaw90 = (np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))
    with path.open("wb") as f:
        w = Writer(f)
        w.start("ros2", "t")
        js = w.register_channel(
            "/joint_states",
            "cdr",
            w.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_MSG.encode()),
        )
        tf = w.register_channel(
            "/tf", "cdr", w.register_schema("tf2_msgs/msg/TFMessage", "ros2msg", b"")
        )
        for i in range(100):
            t = T0_NS + i * 20_000_000
            w.add_message(js, t, joint_state_cdr(t, JOINTS, np.zeros(12)), t)
            w.add_message(
                tf,
                t,
                tf_cdr(
                    [
                        (t, "/world", "odom", (1.0, 0.0, 0.0), yaw90),
                        (t, "odom", "body", (0.01 * i, 0.0, 0.5), (1.0, 0.0, 0.0, 0.0)),
                    ]
                ),
                t,
            )
        w.finish()
    run = ingest_file(db, settings, path).run
    assert run.has_base_pose
    assert any("world -> odom -> body" in w for w in run.warnings)
    pose = load_arrays(settings.data_dir, run.sha256).base_pose
    # odom is world turned 90 degrees about z and moved 1 m along x: body x in odom is world y
    assert np.allclose(pose[50, :3], [1.0, 0.5, 0.5])
    assert np.allclose(np.abs(pose[50, 3:]), np.abs(yaw90))
