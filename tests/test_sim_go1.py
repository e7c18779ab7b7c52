"""The simulator walks the Unitree Go1: Menagerie's model, its torque motors under a PD loop,
the walk scaled to its legs, its joints named as Unitree's driver names them, a truth at its
own loads."""

import mujoco
import numpy as np
import pytest

from prepare.cli import main
from prepare.errors import UnknownRobot
from prepare.ingest import ingest_file, read_log
from prepare.robot import describe
from prepare.robot.spot import load_robot, robot_geometry
from prepare.simulate import load_truth, simulate
from prepare.simulate._controller import Servo
from prepare.simulate._params import Scale, WalkParams

GO1 = "unitree_go1"


@pytest.fixture(scope="module")
def go1_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("go1")
    return simulate(minutes=0.25, seed=3, out_dir=out, jobs=1, robot=GO1, odometry="exact")


@pytest.mark.slow
def test_the_go1_walks_without_falling_at_its_own_height(go1_log):
    truth = load_truth(go1_log.truth)
    assert go1_log.falls == 0 and go1_log.samples > 600
    pose = truth["base_pose"]
    assert pose[-1, 0] - pose[0, 0] > 2.0  # it walks forward
    assert 0.18 < np.median(pose[:, 2]) < 0.34  # Go1 stands at 0.27 m, Spot at 0.46 m
    share = truth["foot_contact"].mean(axis=0)
    assert ((share > 0.4) & (share < 0.9)).all()  # every foot steps


@pytest.mark.slow
def test_the_go1_truth_uses_its_loads_and_its_log_unitrees_names(go1_log, db, settings):
    meta = load_truth(go1_log.truth)["meta"]
    assert meta["robot"] == GO1
    assert meta["slip_definition"]["load_n"] == pytest.approx(robot_geometry(GO1).load_n)
    assert meta["slip_definition"]["load_n"] < 15  # Spot's 40 N scaled by mass
    log = read_log(go1_log.mcap)
    assert set(log.joint_names.values()) == set(describe(GO1).joints)
    limit = load_robot(GO1).model.actuator_ctrlrange[:, 1].max()
    effort = log.values[:, 24:]  # SIGNALS: positions, velocities, efforts
    assert np.nanmax(np.abs(effort)) < limit + 3  # motor torques, plus the sensor's noise
    run = ingest_file(db, settings, go1_log.mcap).run  # no robot given: the names pick it
    assert run.robot == GO1


def test_a_go1_walk_is_spots_scaled_by_leg_and_froude():
    scale = Scale.of(GO1)
    walk = WalkParams(speed_mps=(0.4, 0.9))
    go1 = walk.for_robot(scale.length)
    assert 0.55 < scale.length < 0.75 and 0.2 < scale.mass < 0.3
    assert go1.swing_height_m == pytest.approx(walk.swing_height_m * scale.length, abs=1e-4)
    assert go1.period_s == pytest.approx(walk.period_s * np.sqrt(scale.length), abs=1e-4)
    assert go1.speed_mps[1] == pytest.approx(0.9 * np.sqrt(scale.length), abs=1e-4)
    assert walk.for_robot(Scale.of("boston_dynamics_spot").length) is walk


def test_the_go1_servo_is_a_clipped_pd_loop_and_spots_sets_its_actuators():
    robot = load_robot(GO1)
    servo = Servo(robot)
    data = mujoco.MjData(robot.model)
    data.qpos[robot.qpos_adr] = robot.home_joints
    data.qvel[robot.dof_adr] = 0.5
    servo.target = robot.home_joints + 0.1
    servo.apply(data)
    kp, kd = describe(GO1).servo
    assert np.allclose(data.ctrl[robot.actuator], kp * 0.1 - kd * 0.5)
    servo.target = robot.home_joints + 10.0  # far off: the motors' range holds it
    servo.apply(data)
    assert np.allclose(data.ctrl[robot.actuator], servo.high)
    spot = load_robot("boston_dynamics_spot")
    spot_servo, spot_data = Servo(spot), mujoco.MjData(spot.model)
    spot_servo.target = spot.home_joints + 0.2
    spot_servo.apply(spot_data)  # position actuators: the target itself
    assert np.allclose(spot_data.ctrl[spot.actuator], spot.home_joints + 0.2)


def test_an_unknown_robot_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(UnknownRobot, match="unitree_go1"):
        simulate(minutes=0.1, seed=1, out_dir=tmp_path / "x", robot="anymal_c")
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_prepare_simulate_robot_writes_a_go1_log(tmp_path, capsys):
    argv = ["simulate", "--minutes", "0.05", "--seed", "2", "--robot", GO1, "-o", str(tmp_path)]
    assert main([*argv, "--jobs", "1", "--json"]) == 0
    assert '"robot": "unitree_go1"' in capsys.readouterr().out
    assert (tmp_path / "go1_sim_mixed_seed2.mcap").exists()
