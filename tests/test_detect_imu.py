"""Detection uses what the log has: the IMU's rotation rate and vertical, the contact sensors'
stance, and says which it used."""

import csv
import dataclasses

import numpy as np
import pytest
from helpers import REALDATA
from hypothesis import given, settings
from hypothesis import strategies as st

from prepare.detect import detect_run
from prepare.detect._contact import stance_ground_speed
from prepare.detect._imu import (
    BodySensors,
    contact_stance,
    gyro_bias,
    inertial_velocity,
    rotation_residual,
    vertical,
)
from prepare.ingest import ingest_file, load_arrays
from prepare.robot.contact import rigid_residual
from prepare.robot.kinematics import quat_to_matrix
from prepare.robot.spot import robot_geometry

FEET = np.array(
    [[0.3, 0.15, -0.45], [0.3, -0.15, -0.45], [-0.3, 0.15, -0.45], [-0.3, -0.15, -0.45]]
)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.floats(0.2, 1.0),
)
def test_a_slide_across_the_diagonal_shows_with_the_gyro_and_hides_from_the_feet(v, w, slide):
    """Two planted feet (a trot's diagonal) slide apart sideways: the feet alone fit a rotation
    about the line between them that swallows part of it; the gyro's rate leaves it whole."""
    v, w = np.asarray(v), np.asarray(w)
    rel = -(v + np.cross(w, FEET))[None]  # planted feet: still in the world
    rel[0, 0] += [0.0, slide, 0.0]  # front left slides sideways
    planted = np.array([[True, False, False, True]])  # the diagonal fl-hr
    with_gyro = rotation_residual(rel, FEET[None], planted, w[None])
    # the slide is split between the two feet of the fit: half each, exactly
    assert np.allclose(with_gyro[0, 0], [0, slide / 2, 0]) and np.allclose(
        with_gyro[0, 3], [0, -slide / 2, 0]
    )
    feet_only = rigid_residual(rel, FEET[None], planted)
    assert np.linalg.norm(feet_only[0, 0]) < np.linalg.norm(with_gyro[0, 0]) - 0.1 * slide


def test_the_vertical_is_the_imus_orientation_or_its_filtered_gravity():
    t = np.arange(2000, dtype=np.int64) * 5_000_000  # 10 s at 200 Hz
    tilt = 0.2  # rolled by 0.2 rad, standing still
    up = np.array([0.0, np.sin(tilt), np.cos(tilt)])
    imu = np.zeros((len(t), 10))
    imu[:, 3:6] = 9.81 * up
    imu[:, 6:] = np.nan
    assert np.allclose(vertical(t, imu)[-1], up, atol=1e-3)
    q = np.array([np.cos(tilt / 2), np.sin(tilt / 2), 0, 0])  # the same roll, as a quaternion
    imu[:, 6:] = q
    assert np.allclose(vertical(t, imu), quat_to_matrix(q)[2], atol=1e-9)


def test_contact_sensors_give_stance_from_counts_or_flags():
    t = np.arange(6, dtype=np.int64)
    counts = np.array([[0, 0, 1, 0], [300, 2, 1, 1], [700, 500, 0, 1]] * 2, float)
    on = contact_stance(t, t, counts)
    assert on[:, 0].tolist() == [False, True, True] * 2  # over a fifth of its 95th percentile
    assert on[:, 3].tolist() == [False, True, True] * 2  # a 0/1 flag


def test_the_gyro_bias_is_its_reading_while_standing():
    gyro = np.tile([0.01, -0.02, 0.03], (100, 1))
    planted = np.ones((100, 4), bool)
    assert np.allclose(gyro_bias(gyro, planted, np.zeros((100, 12))), [0.01, -0.02, 0.03])
    assert gyro_bias(gyro, planted, np.ones((100, 12))) is None  # walking: no estimate


def _still_imu(seconds: float, tilt: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A body at rest (tilted ``tilt`` rad about x) seen by a 250 Hz IMU: stamps, readings
    (K, 10), the vertical in the body frame (K, 3)."""
    t = np.arange(int(seconds * 250)) * 4_000_000
    up = np.tile([0.0, np.sin(tilt), np.cos(tilt)], (len(t), 1))
    imu = np.full((len(t), 10), np.nan)
    imu[:, :3], imu[:, 3:6] = 0.0, 9.81 * up  # the proper acceleration of a body at rest
    return t, imu, up


def test_the_accelerometer_holds_the_velocity_when_every_planted_foot_slides():
    """Every planted foot slides 0.4 m/s at once for 100 ms, the body still: the feet's own
    velocity says the body moved, the accelerometer says it did not, so the feet show the
    slide; and at rest, tilted or not, the velocity stays at zero."""
    t_imu, imu, up = _still_imu(4.0, tilt=0.2)
    t = np.arange(200) * 20_000_000  # the joints at 50 Hz
    v_feet = np.zeros((len(t), 3))
    slide = (t >= 2_000_000_000) & (t < 2_100_000_000)
    v_feet[slide, 0] = -0.4  # the feet move +0.4 m/s: the body seems to move -0.4 m/s
    v = inertial_velocity(t, t_imu, imu, up, np.zeros(3), v_feet)
    assert np.abs(v[~slide & (t < 2_000_000_000)]).max() < 1e-9  # at rest, tilted: zero
    shown = 0.4 + v[slide, 0]  # a sliding foot's speed against the estimate
    # over the slip line for the whole 100 ms; the feet alone (v = v_feet) would show 0
    assert shown.min() > 0.15 and shown[0] > 0.3
    assert np.abs(v[-1]).max() < 0.01  # pulled back to the feet once the slide is over


def test_the_velocity_follows_the_feet_where_the_body_moves_steadily():
    t_imu, imu, up = _still_imu(4.0)
    t = np.arange(200) * 20_000_000
    v_feet = np.tile([0.5, 0.0, 0.0], (len(t), 1))  # walking at 0.5 m/s, no acceleration
    v_feet[::7] = np.nan  # rows with fewer than two planted feet
    v = inertial_velocity(t, t_imu, imu, up, np.zeros(3), v_feet)
    assert np.allclose(v, [0.5, 0.0, 0.0], atol=1e-6)


def test_detection_says_it_used_the_imu_and_the_contact_sensors(db, settings, make_mcap):
    from helpers import T0_NS

    imu = [(T0_NS + k * 5_000_000, [0.0, 0.0, 0.1], [0.0, 0.0, 9.81]) for k in range(600)]
    run = ingest_file(db, settings, make_mcap(150, imu=imu)).run
    det = detect_run(db, settings, run.id)
    cue = det.params["cue"]
    assert (cue["vertical"], cue["reference"], cue["stance"]) == (
        "imu",
        "imu gyro and accelerometer (bias not estimated: no standing)",
        "low and loaded",
    )
    assert "gyro's rotation" in cue["meaning"] and "low and loaded" in cue["meaning"]
    a = load_arrays(settings.data_dir, run)
    no_imu = np.zeros(0, np.int64)
    sensors = BodySensors(no_imu, np.zeros((0, 10)), a.raw_t_ns, np.ones((len(a.raw_t_ns), 4)))
    geo = robot_geometry()
    _, down, how = stance_ground_speed(
        geo, a.raw_t_ns, np.asarray(a.raw_values), a.base_t_ns, a.base_pose, a.base_twist, sensors
    )
    assert how["stance"] == "contact sensors" and down.all()
    assert how["reference"] == "planted feet"


def _go1_without_forces(tmp_path):
    rows = list(csv.reader((REALDATA / "serow_go1_cerberus2/go1.csv").open()))
    keep = [i for i, h in enumerate(rows[0]) if not h.endswith("_Force")]
    path = tmp_path / "go1-no-force.csv"
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([[r[i] for i in keep] for r in rows])
    head = rows[0]
    force = np.array(
        [
            [float(r[head.index(f"{leg}_Force")]) for leg in ("FL", "FR", "RL", "RR")]
            for r in rows[1:]
        ]
    )
    return path, force


def _go1_figures(db, settings, tmp_path):
    path, force = _go1_without_forces(tmp_path)
    run = ingest_file(db, settings, path, robot="unitree_go1").run
    a = load_arrays(settings.data_dir, run)
    t = np.asarray(a.raw_t_ns)
    speed, down, how = stance_ground_speed(
        robot_geometry("unitree_go1"),
        t,
        np.asarray(a.raw_values),
        a.base_t_ns,
        a.base_pose,
        a.base_twist,
        BodySensors.of(a),
    )
    truth, s = force > 100, (t - t[0]) / 1e9
    agree = []
    for k in range(4):
        near = np.zeros(len(t), bool)  # within 20 ms of a sensor's change: left out
        for i in np.flatnonzero(np.diff(truth[:, k].astype(int))):
            near |= np.abs(s - s[i]) <= 0.02
        agree.append(float((down[:, k] == truth[:, k])[~near].mean()))
    no_budget = dataclasses.replace(settings, min_effort_reduction=0.0)  # the issue's "off"
    er = detect_run(db, no_budget, run.id).effort_reduction
    return how, agree, float((speed[down] < 0.15).mean()), er


needs_realdata = pytest.mark.skipif(
    not REALDATA.is_dir(), reason=f"the shared real data is not at {REALDATA}"
)


@needs_realdata
def test_the_real_go1_trot_is_read_with_its_geometry_imu_and_kinematic_stance(
    db, settings, tmp_path
):
    """What holds on the real Go1 log today (measured 2026-12-24; the issue's targets are the
    xfails below): FL's stance agrees with its sensor on 0.90 of ticks, the others 0.74-0.79;
    88.5% of the planted samples stay under the slip line (94% against the gyro alone, 75%
    with the whole of the accelerometer's velocity: its common mode beyond the run's 75th
    percentile is what counts)."""
    how, agree, under, er = _go1_figures(db, settings, tmp_path)
    assert (how["vertical"], how["stance"]) == ("imu", "low and still (no efforts)")
    assert how["reference"] == "imu gyro and accelerometer"
    assert agree[0] >= 0.88 and min(agree) >= 0.70, agree
    assert under >= 0.87, under


@needs_realdata
@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="issue 41 targets not met: stance 0.90 on every foot (FR 0.74: its sensor marks 46% "
    "of samples at 100 counts against 58% on its diagonal partner RL), 95% of planted samples "
    "under 0.15 m/s (88.5%; 94% against the gyro alone), ER 0.80 on a normal trot (0.23; "
    "0.26 against the gyro alone: without efforts the stance rule is low and still, and the "
    "feet's speeds exceed the operating point around touch-down; bench/README)",
)
def test_the_issues_targets_on_the_real_go1_trot(db, settings, tmp_path):
    _how, agree, under, er = _go1_figures(db, settings, tmp_path)
    assert min(agree) >= 0.90 and under >= 0.95 and er >= 0.80, (agree, under, er)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.floats(-3.1, 3.1),
)
def test_the_level_frame_is_a_rotation_that_takes_the_vertical_to_z(up, v, yaw):
    from prepare.detect._imu import _level

    up = np.array([up]) + [[0.0, 0.0, 1.5]]  # within 90 degrees of upright
    up /= np.linalg.norm(up)
    v, yaw = np.array([v]), np.array([yaw])
    level = _level(v, up, yaw)
    assert np.allclose(np.linalg.norm(level), np.linalg.norm(v))
    assert np.allclose(_level(level, up, yaw, back=True), v)
    assert np.allclose(_level(up, up, yaw), [[0.0, 0.0, 1.0]])
