"""ROS 1 .bag and ROS 2 .db3 containers."""

import sqlite3

import numpy as np
import pytest
from helpers import joint_series

from prepare.errors import CorruptLog, NoJointStates
from prepare.ingest import ingest_file, load_arrays, read_log
from prepare.ingest.encode import joint_state_cdr, joint_state_ros1
from prepare.robot import JOINTS


def _db3(path, messages):
    conn = sqlite3.connect(path)
    conn.executescript(
        "CREATE TABLE topics (id INTEGER PRIMARY KEY, name TEXT, type TEXT, "
        "serialization_format TEXT, offered_qos_profiles TEXT);"
        "CREATE TABLE messages (id INTEGER PRIMARY KEY, topic_id INTEGER, timestamp INTEGER, "
        "data BLOB);"
    )
    conn.execute(
        "INSERT INTO topics VALUES (1, '/joint_states', 'sensor_msgs/msg/JointState', 'cdr', '')"
    )
    conn.executemany("INSERT INTO messages (topic_id, timestamp, data) VALUES (1, ?, ?)", messages)
    conn.commit()
    conn.close()
    return path


def test_ros2_db3_with_joint_states(db, settings, tmp_path):
    t, pos, vel, eff = joint_series(200)
    msgs = [
        (int(s), joint_state_cdr(int(s), JOINTS, p, v, e)) for s, p, v, e in zip(t, pos, vel, eff)
    ]
    run = ingest_file(db, settings, _db3(tmp_path / "js.db3", msgs)).run
    assert run.format == "ros2db3" and run.samples == 200
    a = load_arrays(settings.data_dir, run.sha256)
    assert np.allclose(a.raw_values[:, :12], pos)


def test_ros2_db3_without_joints(tmp_path):
    with pytest.raises(NoJointStates):
        read_log(_db3(tmp_path / "empty.db3", []))


def test_ros1_bag_with_joint_states(db, settings, tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    t, pos, vel, eff = joint_series(150)
    path = tmp_path / "js.bag"
    with Writer(path) as w:
        msgdef, md5 = store.generate_msgdef("sensor_msgs/msg/JointState")
        conn = w.add_connection(
            "/joint_states", "sensor_msgs/msg/JointState", msgdef=msgdef, md5sum=md5
        )
        for i, s in enumerate(t):
            w.write(conn, int(s), joint_state_ros1(int(s), JOINTS, pos[i], vel[i], eff[i], seq=i))
    run = ingest_file(db, settings, path).run
    assert run.format == "ros1bag" and run.samples == 150
    a = load_arrays(settings.data_dir, run.sha256)
    assert np.allclose(a.raw_values[:, 24:], eff)


def test_not_a_bag_but_bag_magic(tmp_path):
    path = tmp_path / "x.bag"
    path.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 20)
    with pytest.raises(CorruptLog, match="ROS 1 bag"):
        read_log(path)
