"""The vectorised decoder must give exactly what the per-message parser gives."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from prepare.errors import CorruptLog, UndecodableEncoding
from prepare.ingest._decode import decode_joint_states, parse_joint_state, parse_odometry
from prepare.ingest.encode import (
    JOINT_STATE_MSG,
    joint_state_cdr,
    joint_state_json,
    joint_state_ros1,
    odometry_cdr,
)
from prepare.robot import JOINTS

ENCODERS = {"cdr": joint_state_cdr, "ros1": joint_state_ros1, "json": joint_state_json}
finite = st.floats(-1e6, 1e6, allow_nan=False)


def test_our_cdr_matches_the_mcap_ros2_library():
    data = joint_state_cdr(
        1_234_567_890_123, ["a", "bb", "ccc"], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [], frame_id="base"
    )
    schema = Schema(
        id=1, data=JOINT_STATE_MSG.encode(), encoding="ros2msg", name="sensor_msgs/msg/JointState"
    )
    msg = DecoderFactory().decoder_for("cdr", schema)(data)
    assert list(msg.name) == ["a", "bb", "ccc"] and list(msg.position) == [1.0, 2.0, 3.0]
    assert list(msg.velocity) == [4.0, 5.0, 6.0] and list(msg.effort) == []
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1234, 567_890_123)
    layout = parse_joint_state(data, "cdr")
    assert layout.names == ("a", "bb", "ccc")
    assert layout.values[0].tolist() == [1.0, 2.0, 3.0]


@st.composite
def messages(draw):
    """A batch of JointState messages whose layouts vary: names, order, frame ids, empty arrays."""
    pool = list(JOINTS) + ["arm0.sh0", "x"]
    n = draw(st.integers(1, 30))
    out = []
    for _ in range(n):
        names = draw(st.lists(st.sampled_from(pool), min_size=1, max_size=6, unique=True))
        k = len(names)
        pos = draw(st.lists(finite, min_size=k, max_size=k))
        vel = draw(st.one_of(st.just([]), st.lists(finite, min_size=k, max_size=k)))
        frame = draw(st.sampled_from(["", "b", "body"]))
        stamp = draw(st.integers(1, 2**31 - 1)) * 1_000_000_000 + draw(st.integers(0, 999_999_999))
        out.append((stamp, names, pos, vel, frame))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("encoding", ["cdr", "ros1", "json"])
@settings(max_examples=60, deadline=None)
@given(batch=messages())
def test_batch_decode_equals_one_by_one(encoding, batch):
    datas = [
        ENCODERS[encoding](s, names, pos, vel, frame_id=frame)
        for s, names, pos, vel, frame in batch
    ]
    states = decode_joint_states(datas, np.zeros(len(datas), np.int64), encoding)
    assert states.stamps_ns.tolist() == [m[0] for m in batch]
    seen = set()
    for names, index, arrays in states.groups:
        for row, i in enumerate(index.tolist()):
            seen.add(i)
            stamp, m_names, pos, vel, _ = batch[i]
            assert list(names) == m_names
            assert arrays[0][row].tolist() == pos
            if vel:
                assert arrays[1][row].tolist() == vel
            else:
                assert arrays[1] is None or np.isnan(arrays[1][row]).all()
    assert seen == set(range(len(batch)))


def test_many_identical_layouts_take_the_vectorised_path_and_stay_exact():
    rng = np.random.default_rng(1)
    pos = rng.normal(size=(1000, 12))
    stamps = np.arange(1000) * 20_000_000 + 5
    datas = [joint_state_cdr(int(s), JOINTS, p, p * 2, p * 3) for s, p in zip(stamps, pos)]
    states = decode_joint_states(datas, np.zeros(1000, np.int64), "cdr")
    ((names, index, (p, v, e)),) = states.groups
    assert names == JOINTS and index.tolist() == list(range(1000))
    assert np.array_equal(p, pos) and np.array_equal(e, pos * 3)
    assert np.array_equal(states.stamps_ns, stamps)


def test_zero_header_stamp_falls_back_to_log_time():
    datas = [joint_state_cdr(0, ["a"], [1.0])]
    assert decode_joint_states(datas, np.array([77]), "cdr").stamps_ns.tolist() == [77]


def test_truncated_message_is_a_corrupt_log():
    data = joint_state_cdr(1, JOINTS, np.zeros(12))
    with pytest.raises(CorruptLog, match="cannot be decoded as cdr"):
        parse_joint_state(data[:60], "cdr")


def test_unknown_encoding_is_named():
    with pytest.raises(UndecodableEncoding, match="'protobuf'"):
        decode_joint_states([b"x"], np.zeros(1, np.int64), "protobuf")


def test_odometry_round_trip():
    stamp, pose, twist = parse_odometry(
        odometry_cdr(3_000_000_007, [1, 2, 3], [0.5, 0.5, 0.5, 0.5]), "cdr"
    )
    assert stamp == 3_000_000_007
    assert pose.tolist() == [1, 2, 3, 0.5, 0.5, 0.5, 0.5]
    assert twist.tolist() == [0.0] * 6


def test_odometry_twist_round_trip_and_is_checked_against_mcap_ros2():
    from mcap_ros2._dynamic import generate_dynamic

    from prepare.ingest.encode import ODOMETRY_MSG

    buf = odometry_cdr(
        5,
        [1, 2, 3],
        [1, 0, 0, 0],
        child_frame_id="base_link",
        twist=[0.1, -0.2, 0.3, 0.01, 0.02, -0.03],
    )
    assert parse_odometry(buf, "cdr")[2].tolist() == [0.1, -0.2, 0.3, 0.01, 0.02, -0.03]
    msg = generate_dynamic("nav_msgs/msg/Odometry", ODOMETRY_MSG)["nav_msgs/msg/Odometry"](buf)
    assert [msg.twist.twist.linear.x, msg.twist.twist.angular.z] == [0.1, -0.03]
