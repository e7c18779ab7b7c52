"""Ingest of logs made by code: formats, repairs, refusals, idempotency, nothing left behind."""

import json

import numpy as np
import pytest
from helpers import T0_NS, joint_series
from mcap.writer import IndexType, Writer

from prepare.errors import BadSamples, CorruptLog, FileTooLarge, NoJointStates, UnmappableJoints
from prepare.ingest import ingest_file, list_runs, load_arrays, read_log
from prepare.ingest.encode import JOINT_STATE_MSG, joint_state_cdr
from prepare.robot import JOINTS, SIGNALS
from prepare.settings import Settings

SPOT_ROS_NAMES = [
    f"{leg}_{part}"
    for leg in ("front_left", "front_right", "rear_left", "rear_right")
    for part in ("hip_x", "hip_y", "knee")
]


def _nothing_left(settings: Settings, db) -> bool:
    runs = settings.data_dir / "runs"
    return not list_runs(db) and (not runs.exists() or not any(runs.iterdir()))


@pytest.mark.parametrize("encoding", ["cdr", "ros1", "json"])
def test_each_encoding_ingests_to_the_same_arrays(db, settings, make_mcap, encoding):
    path = make_mcap(300, encoding=encoding)
    run = ingest_file(db, settings, path).run
    t, pos, vel, eff = joint_series(300)
    arrays = load_arrays(settings.data_dir, run.sha256)
    assert run.samples == 300 and run.format == "mcap" and run.source_topic == "/joint_states"
    assert np.array_equal(arrays.raw_t_ns, t)
    assert np.allclose(arrays.raw_values, np.hstack([pos, vel, eff]))
    assert run.signals_present == list(SIGNALS) and run.signals_derived == []
    assert (run.start_ns, run.end_ns) == (int(t[0]), int(t[-1]) + 1)


def test_model_clock_is_uniform_and_interpolates(db, settings, make_mcap):
    run = ingest_file(db, settings, make_mcap(500)).run  # 20 ms raw, 10 s
    a = load_arrays(settings.data_dir, run.sha256)
    assert set(np.diff(a.tick_t_ns).tolist()) == {60_000_000}
    assert run.model_samples == len(a.tick_t_ns) == (499 * 20) // 60 + 1
    # every 3rd raw sample is exactly on the tick clock
    assert np.allclose(a.tick_values[:, :12], a.raw_values[::3][: run.model_samples, :12])
    assert a.tick_valid.all()


def test_spot_ros_names_map_without_configuration(db, settings, make_mcap):
    run = ingest_file(db, settings, make_mcap(50, names=SPOT_ROS_NAMES)).run
    assert len(run.signals_present) == 36


def test_missing_velocity_is_derived_and_missing_effort_absent(db, settings, make_mcap):
    run = ingest_file(db, settings, make_mcap(400, velocity=False, effort=False)).run
    assert run.signals_derived == [f"{j}.velocity" for j in JOINTS]
    assert run.signals_present == [s for s in SIGNALS if not s.endswith(".effort")]
    a = load_arrays(settings.data_dir, run.sha256)
    _, _, vel, _ = joint_series(400)
    assert np.isnan(a.raw_values[:, 24:]).all()
    # central differences of a 1.5 Hz sine at 50 Hz are within 2% of the true velocity
    assert np.abs(a.raw_values[5:-5, 12:24] - vel[5:-5]).max() < 0.02 * np.abs(vel).max()


def test_same_file_twice_is_the_same_run(db, settings, make_mcap):
    path = make_mcap(100)
    first = ingest_file(db, settings, path)
    second = ingest_file(db, settings, path)
    assert (first.existing, second.existing) == (False, True)
    assert first.run.id == second.run.id and len(list_runs(db)) == 1


def test_unsorted_and_duplicate_stamps_are_repaired_with_warnings(db, settings, make_mcap):
    t = T0_NS + np.arange(200, dtype=np.int64) * 20_000_000
    t[[50, 51]] = t[[51, 50]]
    t[120] = t[119]
    run = ingest_file(db, settings, make_mcap(200, stamps=t)).run
    a = load_arrays(settings.data_dir, run.sha256)
    assert run.samples == 199 and np.all(np.diff(a.raw_t_ns) > 0)
    assert any("sorted" in w for w in run.warnings)
    assert any("1 samples with duplicate stamps" in w for w in run.warnings)


def test_gaps_split_the_model_clock(db, settings, make_mcap):
    t = T0_NS + np.arange(200, dtype=np.int64) * 20_000_000
    t[100:] += 2_000_000_000  # a 2 s hole
    run = ingest_file(db, settings, make_mcap(200, stamps=t)).run
    a = load_arrays(settings.data_dir, run.sha256)
    inside = (a.tick_t_ns > t[99]) & (a.tick_t_ns < t[100])
    assert inside.any() and not a.tick_valid[inside].any()
    assert a.tick_valid[~inside].all()
    assert any("gaps" in w for w in run.warnings)


def _write_values(tmp_path, values):
    path = tmp_path / "nan.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start("ros2", "test")
        sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_MSG.encode())
        cid = w.register_channel("/joint_states", "cdr", sid)
        for i, row in enumerate(values):
            stamp = T0_NS + i * 20_000_000
            w.add_message(cid, stamp, joint_state_cdr(stamp, JOINTS, row), stamp)
        w.finish()
    return path


def test_nan_and_inf_samples_are_dropped_with_a_warning(db, settings, tmp_path):
    values = np.zeros((100, 12))
    values[10, 3], values[20, 0] = np.nan, np.inf
    run = ingest_file(db, settings, _write_values(tmp_path, values)).run
    assert run.samples == 98 and any("2 samples with NaN or inf" in w for w in run.warnings)


def test_mostly_nan_is_refused_and_leaves_nothing(db, settings, tmp_path):
    values = np.full((100, 12), np.nan)
    values[:10] = 0
    with pytest.raises(BadSamples, match="90 of 100 samples"):
        ingest_file(db, settings, _write_values(tmp_path, values))
    assert _nothing_left(settings, db)


def test_truncated_file_keeps_what_is_intact(db, settings, make_mcap, tmp_path):
    full = make_mcap(3000, chunk_size=16 * 1024)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    run = ingest_file(db, settings, cut).run
    assert 1000 < run.samples < 3000
    assert any("truncated" in w and "lost the last" in w for w in run.warnings)


def test_file_cut_before_any_joint_state_is_refused(db, settings, make_mcap, tmp_path):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(make_mcap(100).read_bytes()[:40])
    with pytest.raises(CorruptLog):
        ingest_file(db, settings, cut)
    assert _nothing_left(settings, db)


def test_bad_crc_is_refused(db, settings, make_mcap, tmp_path):
    path = make_mcap(500, compression="none")
    data = bytearray(path.read_bytes())
    at = data.find(b"fl_hx", len(data) // 2)
    data[at + 40] ^= 0xFF  # flip a byte inside a chunk's messages
    bad = tmp_path / "crc.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(CorruptLog, match="bad CRC"):
        ingest_file(db, settings, bad)
    assert _nothing_left(settings, db)


def test_unmappable_names_are_listed_with_how_to_fix(db, settings, make_mcap):
    names = [f"leg{i}" for i in range(12)]
    with pytest.raises(UnmappableJoints) as info:
        ingest_file(db, settings, make_mcap(20, names=names))
    assert "leg0" in info.value.message and "--joint-map" in info.value.message
    joint_map = {f"leg{i}": j for i, j in enumerate(JOINTS)}
    run = ingest_file(
        db, settings, make_mcap(20, names=names), joint_map=joint_map, robot="boston_dynamics_spot"
    ).run
    assert len(run.signals_present) == 36


def test_too_few_joints_names_the_missing_ones(db, settings, make_mcap):
    with pytest.raises(UnmappableJoints, match="missing \\['hr_hx'"):
        ingest_file(db, settings, make_mcap(20, names=JOINTS[:9] + ("a", "b", "c")))


def test_file_over_the_cap_is_refused(db, tmp_path, make_mcap):
    small = Settings(data_dir=tmp_path / "d", max_upload_bytes=1000)
    with pytest.raises(FileTooLarge, match="PREPARE_MAX_UPLOAD_BYTES"):
        ingest_file(db, small, make_mcap(100))


def test_no_summary_streams_the_file(db, settings, make_mcap, tmp_path):
    t, pos, vel, eff = joint_series(100)
    path = tmp_path / "nosum.mcap"
    with path.open("wb") as f:
        w = Writer(
            f,
            use_summary_offsets=False,
            use_statistics=False,
            use_chunking=False,
            index_types=IndexType.NONE,
            repeat_channels=False,
            repeat_schemas=False,
        )
        w.start("ros2", "t")
        sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_MSG.encode())
        cid = w.register_channel("/js", "cdr", sid)
        for i in range(100):
            w.add_message(cid, int(t[i]), joint_state_cdr(int(t[i]), JOINTS, pos[i]), int(t[i]))
        w.finish()
    assert read_log(path).values.shape == (100, 36)


def test_odometry_gives_a_base_pose(db, settings, make_mcap):
    t, *_ = joint_series(100)
    odom = [(int(s), (0.01 * i, 0.0, 0.5), (1.0, 0.0, 0.0, 0.0)) for i, s in enumerate(t[::2])]
    run = ingest_file(db, settings, make_mcap(100, odometry=odom)).run
    a = load_arrays(settings.data_dir, run.sha256)
    assert run.has_base_pose and a.base_pose.shape == (50, 7)
    assert a.tick_base_pose.shape == (run.model_samples, 7)
    assert np.allclose(a.tick_base_pose[:, 2], 0.5)


def test_no_joint_state_channel_lists_the_channels(db, settings, tmp_path):
    path = tmp_path / "other.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start("", "t")
        cid = w.register_channel("/camera", "json", 0)
        w.add_message(cid, 1, json.dumps({"a": 1}).encode(), 1)
        w.finish()
    with pytest.raises(NoJointStates, match="/camera"):
        ingest_file(db, settings, path)


def test_any_schema_with_name_and_position_is_read(db, settings, tmp_path):
    from mcap_ros2.writer import Writer as Ros2Writer

    path = tmp_path / "custom.mcap"
    with path.open("wb") as f:
        w = Ros2Writer(f)
        schema = w.register_msgdef(
            "legs_msgs/msg/Legs",
            "builtin_interfaces/Time stamp\nstring[] name\n"
            "float64[] position\n================================"
            "================================================\n"
            "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n",
        )
        for i in range(30):
            w.write_message(
                "/legs",
                schema,
                {
                    "stamp": {"sec": 5, "nanosec": i * 1000},
                    "name": list(JOINTS),
                    "position": [i * 1.0] * 12,
                },
                log_time=i,
                publish_time=i,
            )
        w.finish()
    run = ingest_file(db, settings, path).run
    assert run.source_topic == "/legs" and run.samples == 30
    assert run.signals_derived == [f"{j}.velocity" for j in JOINTS]


def test_a_joint_state_channel_in_an_unknown_encoding_is_named(db, settings, tmp_path):
    from prepare.errors import UndecodableEncoding

    path = tmp_path / "proto.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start("", "t")
        sid = w.register_schema("sensor_msgs/msg/JointState", "protobuf", b"")
        cid = w.register_channel("/joint_states", "protobuf", sid)
        w.add_message(cid, 1, b"\x08\x01", 1)
        w.finish()
    with pytest.raises(UndecodableEncoding, match="'protobuf'.*expected cdr"):
        ingest_file(db, settings, path)
    assert _nothing_left(settings, db)
