"""The body IMU and the foot-contact sensors are ingested beside the joints, kept at their own
rate and on the tick clock; bad sensor data costs a warning, never the log."""

import time

import numpy as np
import pytest
from helpers import REALDATA, T0_NS

from prepare.errors import BadSamples
from prepare.ingest import ingest_file, load_arrays, read_log
from prepare.ingest._sensors import parse_imu
from prepare.ingest.encode import IMU_MSG, imu_cdr
from prepare.robot import JOINTS

MS = 1_000_000


def _imu(n: int, t0: int = 0, every_ns: int = 5 * MS):
    rng = np.random.default_rng(1)
    return [
        (t0 + k * every_ns, rng.normal(0, 0.1, 3), [0.0, 0.0, 9.81] + rng.normal(0, 0.2, 3))
        for k in range(n)
    ]


def test_our_imu_messages_read_as_mcap_ros2_reads_them():
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    decode = DecoderFactory().decoder_for(
        "cdr", Schema(id=0, data=IMU_MSG.encode(), encoding="ros2msg", name="sensor_msgs/msg/Imu")
    )
    data = imu_cdr(1_500_000_123, [0.1, 0.2, 0.3], [1.0, 2.0, 9.8], (0.9, 0.1, 0.2, 0.3))
    theirs = decode(data)
    t, ours = parse_imu(data, "cdr")
    assert t == 1_500_000_123
    w, a, q = theirs.angular_velocity, theirs.linear_acceleration, theirs.orientation
    assert ours.tolist() == [w.x, w.y, w.z, a.x, a.y, a.z, q.w, q.x, q.y, q.z]
    # no orientation estimate (covariance[0] = -1): NaN, not a made-up attitude
    assert np.isnan(parse_imu(imu_cdr(5, [1, 2, 3], [4, 5, 6]), "cdr")[1][6:]).all()


def test_an_mcap_imu_is_kept_at_its_rate_and_on_the_tick_clock(db, settings, make_mcap):
    imu = _imu(400, T0_NS)  # 200 Hz over the joint states' 2 s
    run = ingest_file(db, settings, make_mcap(100, imu=imu)).run
    a = load_arrays(settings.data_dir, run)
    assert (
        len(a.imu_t_ns) == 400
        and a.imu.shape == (400, 10)
        and a.imu_t_ns.tolist()[:2] == [T0_NS, T0_NS + 5 * MS]
    )
    assert np.allclose(a.imu[:, :3], [g for _, g, _ in imu])
    assert a.tick_imu.shape == (len(a.tick_t_ns), 6)
    k = 3  # a tick on an IMU sample: its value exactly
    assert np.allclose(a.tick_imu[k], a.imu[np.searchsorted(a.imu_t_ns, a.tick_t_ns[k]), :6])
    assert a.contact_t_ns.shape == (0,) and a.contact.shape == (0, 4)


def test_undecodable_imu_messages_cost_a_warning_not_the_log(db, settings, make_mcap, tmp_path):
    from prepare.ingest._sensors import imu_samples
    from prepare.ingest._sources import Channel, Contents

    good = imu_cdr(5 * MS, [1, 2, 3], [4, 5, 6])
    ch = Channel("/imu", "sensor_msgs/msg/Imu", "cdr", datas=[good, good[:30]], log_times=[1, 2])
    warnings: list[str] = []
    t, x = imu_samples(Contents("mcap", [ch], []), warnings)
    assert t.tolist() == [5 * MS] and x.shape == (1, 10)
    assert warnings == ["IMU /imu: 1 of 2 messages could not be decoded"]


def _csv(tmp_path, header, rows, name="log.csv"):
    path = tmp_path / name
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows))
    return path


def test_csv_imu_and_force_columns_are_read_and_bad_imu_samples_dropped_with_a_warning(
    db, settings, tmp_path
):
    header = ["time"] + list(JOINTS) + ["imu_wx", "imu_wy", "imu_wz", "imu_ax", "imu_ay"]
    header += ["imu_az", "FR_Force", "fl_contact", "RR_Force", "hl_force"]
    rows = [
        [k * 0.02] + [0.1 * k] * 12 + [0.01, 0.02, 0.03, 0, 0, 9.8, 5, 6, 7, 8] for k in range(50)
    ]
    rows[10][14] = "nan"  # one IMU sample broken: it goes, the joints stay
    run = ingest_file(db, settings, _csv(tmp_path, header, rows)).run
    a = load_arrays(settings.data_dir, run)
    assert run.samples == 50 and a.imu.shape == (49, 10)
    assert any("IMU: dropped 1 of 50 samples" in w for w in run.warnings)
    assert a.contact.shape == (50, 4)
    assert a.contact[0].tolist() == [6, 5, 8, 7]  # in LEGS order: fl fr hl hr


@pytest.mark.skipif(not REALDATA.is_dir(), reason=f"the shared real data is not at {REALDATA}")
def test_the_real_go1_log_keeps_its_imu_and_foot_sensors(db, settings):
    run = ingest_file(db, settings, REALDATA / "serow_go1_cerberus2/go1.csv").run
    a = load_arrays(settings.data_dir, run)
    assert run.robot == "unitree_go1" and run.joint_names["fr_hx"] == "FR_hip"
    assert a.imu.shape == (10148, 10) and np.isnan(a.imu[:, 6:]).all()  # no orientation
    assert 9.0 < np.median(a.imu[:, 5]) < 10.5  # gravity on the body's z
    assert a.contact.shape == (10148, 4)
    assert a.contact[0].tolist() == [71, 1, 169, 150]  # FL FR RL RR of its first row


def _wide(tmp_path, extra: int):
    header = ["time"] + [f"{j}.position" for j in JOINTS] + [f"j{k}.q" for k in range(extra)]
    zeros = ",".join(["0"] * (12 + extra))
    path = tmp_path / f"wide{extra}.csv"
    path.write_text(",".join(header) + "\n" + "\n".join(f"{0.02 * k},{zeros}" for k in range(3)))
    return path


def _parse_s(path) -> float:
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        read_log(path)
        best = min(best, time.perf_counter() - t0)
    return best


def test_matching_a_wide_header_is_linear_in_its_columns(tmp_path):
    """The issue's file: 12 joints, then thousands of joint-like names no robot uses. Quarter
    the columns, quarter the time (quadratic matching took 11x here); the bound is loose."""
    small, large = _parse_s(_wide(tmp_path, 5_000)), _parse_s(_wide(tmp_path, 19_000))
    assert large / small < 7, (small, large)


def test_a_header_past_the_bound_is_refused_naming_it(tmp_path):
    with pytest.raises(BadSamples, match="20013 columns; at most 20000") as info:
        read_log(_wide(tmp_path, 20_000))
    assert info.value.http_status == 422 and info.value.detail["max_columns"] == 20_000


def test_unmapped_names_are_listed_within_a_bound(db, settings, tmp_path):
    run = ingest_file(db, settings, _wide(tmp_path, 5_000)).run
    warning = next(w for w in run.warnings if "ignored joints" in w)
    assert len(warning) < 1_000 and "5000 names" in warning


FOOT_STATE_ARRAY = """spot_msgs/FootState[] states
================================================================================
MSG: spot_msgs/FootState
geometry_msgs/Point foot_position_rt_body
uint8 contact
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
"""
LOW_STATE = "uint8 level_flag\nint16[4] foot_force\n"  # the fields read, of Unitree's LowState


def _with_contact(path, kind: str, names, n: int = 60):
    """A ROS 2 MCAP of joint states and a foot-contact topic, written by mcap_ros2's writer
    from the message definitions (as a robot's own driver would)."""
    from mcap_ros2.writer import Writer

    from prepare.ingest.encode import JOINT_STATE_MSG

    with path.open("wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSG)
        if kind == "spot":
            contact = w.register_msgdef("spot_msgs/msg/FootStateArray", FOOT_STATE_ARRAY)
        else:
            contact = w.register_msgdef("unitree_legged_msgs/msg/LowState", LOW_STATE)
        for k in range(n):
            t = T0_NS + k * 20 * MS
            stamp = {"sec": t // 10**9, "nanosec": t % 10**9}
            w.write_message(
                "/joint_states",
                js,
                {
                    "header": {"stamp": stamp, "frame_id": ""},
                    "name": list(names),
                    "position": [0.01 * k] * 12,
                    "velocity": [0.0] * 12,
                    "effort": [1.0] * 12,
                },
                log_time=t,
                publish_time=t,
            )
            if kind == "spot":  # fl and hr down on even samples, fr and hl on odd ones
                made = [k % 2 == 0, k % 2 == 1, k % 2 == 1, k % 2 == 0]
                msg = {
                    "states": [
                        {
                            "foot_position_rt_body": {"x": 0, "y": 0, "z": 0},
                            "contact": 1 if m else 2,
                        }
                        for m in made
                    ]
                }
            else:  # Unitree's order: FR FL RR RL
                msg = {"level_flag": 0, "foot_force": [10, 20, 30, 40]}
            w.write_message("/contact", contact, msg, log_time=t + MS, publish_time=t + MS)
        w.finish()
    return path


def test_spots_foot_state_gives_stance_to_detection(db, settings, tmp_path):
    path = _with_contact(tmp_path / "spot.mcap", "spot", JOINTS)
    run = ingest_file(db, settings, path).run
    a = load_arrays(settings.data_dir, run)
    assert a.contact.shape == (60, 4)
    assert a.contact[0].tolist() == [1, 0, 0, 1] and a.contact[1].tolist() == [0, 1, 1, 0]
    from prepare.detect import detect_run

    assert detect_run(db, settings, run.id).params["cue"]["stance"] == "contact sensors"


def test_unitrees_low_state_foot_force_is_read_in_legs_order(db, settings, tmp_path):
    unitree = [
        f"{leg}_{p}_joint" for leg in ("FL", "FR", "RL", "RR") for p in ("hip", "thigh", "calf")
    ]
    run = ingest_file(db, settings, _with_contact(tmp_path / "go1.mcap", "unitree", unitree)).run
    a = load_arrays(settings.data_dir, run)
    assert run.robot == "unitree_go1"
    assert a.contact[0].tolist() == [20, 10, 40, 30]  # fl fr hl hr of FR FL RR RL
