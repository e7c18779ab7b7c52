"""Robots are their model files: geometry read off each model, the robot picked from the
log's names or asked for, and part of a run's identity."""

import mujoco
import numpy as np
import pytest
from helpers import database_at, legacy_run

from prepare.db import apply_migrations, connect
from prepare.errors import UnknownRobot
from prepare.ingest import ingest_file, load_arrays
from prepare.robot import JOINTS
from prepare.robot.kinematics import LOAD_N, STANCE_HEIGHT_M, LegGeometry, forward
from prepare.robot.robots import ROBOTS, model_sha256, pick_robot
from prepare.robot.spot import foot_positions, load_robot, robot_geometry
from prepare.settings import REPO_ROOT, ROBOT_NAMES

UNITREE = [
    f"{leg}_{part}_joint" for leg in ("FR", "FL", "RR", "RL") for part in ("hip", "thigh", "calf")
]


def test_every_robot_name_has_a_description():
    assert tuple(ROBOTS) == ROBOT_NAMES


def test_spots_geometry_and_stance_scales_are_todays():
    geo = robot_geometry("boston_dynamics_spot")
    assert np.allclose(geo.knee, [[0.025, 0, -0.32]] * 4) and np.allclose(geo.foot[:, 2], -0.3365)
    assert (geo.foot_radius, geo.load_n, geo.stance_height_m) == (0.036, LOAD_N, STANCE_HEIGHT_M)
    assert robot_geometry("boston_dynamics_spot", "fallback").to_dict() == geo.to_dict()


@pytest.mark.parametrize("source", ["menagerie", "fallback"])
def test_the_reference_spot_figures_are_the_models(source):
    from prepare.robot.robots import SPOT_LEG_M, SPOT_MASS_KG

    spot = load_robot("boston_dynamics_spot", source)
    assert abs(spot.mass_kg - SPOT_MASS_KG) < 1e-6
    assert abs(robot_geometry("boston_dynamics_spot", source).leg_length_m - SPOT_LEG_M) < 1e-5


def test_go1s_geometry_comes_from_its_model_scaled_by_mass_and_leg():
    geo, go1 = robot_geometry("unitree_go1"), load_robot("unitree_go1")
    assert np.allclose(geo.knee[:, 2], -0.213) and np.allclose(geo.foot[:, 2], -0.213)
    assert np.allclose(geo.hip[0], [0.1881, 0.04675, 0]) and geo.foot_radius == 0.023
    assert 12 < go1.mass_kg < 13.5 and 9.5 < geo.load_n < 10.5  # 40 N scaled by 12.7 / 50.3 kg
    assert 0.015 < geo.stance_height_m < 0.017  # 25 mm scaled by 0.426 / 0.657 m
    assert np.allclose(go1.home_joints, [0, 0.9, -1.8] * 4)  # the model's own "home" key


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_numpy_kinematics_match_mujoco_for_every_robot(robot):
    model, geo = load_robot(robot), robot_geometry(robot)
    q = np.random.default_rng(3).uniform([-0.3, 0.4, -2.2] * 4, [0.3, 1.2, -1.0] * 4, (20, 12))
    assert np.allclose(forward(geo, q), foot_positions(model, q), atol=1e-9)


def test_a_card_without_the_scales_gets_spots():
    old = {k: v for k, v in robot_geometry("unitree_go1").to_dict().items() if isinstance(v, list)}
    geo = LegGeometry.from_dict(old)
    assert (geo.load_n, geo.stance_height_m, geo.foot_radius) == (LOAD_N, STANCE_HEIGHT_M, 0.036)
    assert LegGeometry.from_dict(robot_geometry("unitree_go1").to_dict()).load_n < 11


def test_every_robot_has_an_imu_site():
    for robot in ROBOT_NAMES:
        m = load_robot(robot)
        assert mujoco.mj_id2name(m.model, mujoco.mjtObj.mjOBJ_SITE, m.imu_site) == "imu"


@pytest.mark.parametrize(
    "names, robot",
    [
        (list(JOINTS), "boston_dynamics_spot"),
        (["front_left_hip_x", "rear_right_knee"], "boston_dynamics_spot"),
        (UNITREE, "unitree_go1"),
        (["FR_hip", "RL_calf"], "unitree_go1"),
    ],
)
def test_the_log_names_pick_the_robot(names, robot):
    assert pick_robot(names) == robot


def test_names_that_fit_none_or_several_robots_are_refused_with_the_candidates():
    with pytest.raises(UnknownRobot, match="--robot NAME") as none:
        pick_robot(["j0", "j1"])
    assert none.value.detail["robots"] == list(ROBOT_NAMES) and none.value.http_status == 422
    with pytest.raises(UnknownRobot, match="several robots"):
        pick_robot(["fl_hx", "FR_hip"])
    with pytest.raises(UnknownRobot, match="anymal_c.*boston_dynamics_spot, unitree_go1"):
        pick_robot(list(JOINTS), "anymal_c")


def test_a_unitree_log_becomes_a_go1_run_and_records_its_model(db, settings, make_mcap):
    run = ingest_file(db, settings, make_mcap(50, names=UNITREE)).run
    assert run.robot == "unitree_go1" and run.robot_model == "menagerie"
    assert run.robot_sha256 == model_sha256("unitree_go1") and len(run.robot_sha256) == 64
    assert run.joint_names["fr_hx"] == "FR_hip_joint"
    assert run.arrays_key.endswith(".unitree_go1")
    assert load_arrays(settings.data_dir, run).raw_values.shape[1] == 36


def test_the_same_file_for_another_robot_is_another_run(db, settings, make_mcap):
    path = make_mcap(50)
    spot = ingest_file(db, settings, path).run
    again = ingest_file(db, settings, path)
    assert again.existing and again.run.id == spot.id  # no robot asked: the file's one run
    go1 = ingest_file(db, settings, path, robot="unitree_go1")
    assert not go1.existing and go1.run.id != spot.id and go1.run.robot == "unitree_go1"
    assert ingest_file(db, settings, path, robot="unitree_go1").run.id == go1.run.id
    assert load_arrays(settings.data_dir, spot).raw_t_ns.shape == (50,)
    assert load_arrays(settings.data_dir, go1.run).raw_t_ns.shape == (50,)


def test_an_unknown_robot_writes_nothing(db, settings, make_mcap):
    with pytest.raises(UnknownRobot, match="'spot2' is not one this tool knows"):
        ingest_file(db, settings, make_mcap(50), robot="spot2")
    assert db.execute("SELECT count(*) FROM runs").fetchone()[0] == 0


def test_the_migration_makes_every_run_spots_and_keeps_references(settings, tmp_path):
    db = database_at(settings, tmp_path, 14)
    run_id = legacy_run(db, robot_model="fallback")
    db.execute(
        "INSERT INTO label_events (run_id, start_ns, end_ns, verdict, annotator, created_at) "
        "VALUES (?, 0, 10, 'no_slip', 'a', 'x')",
        [run_id],
    )
    assert 15 in apply_migrations(db, REPO_ROOT / "schema")
    row = db.execute("SELECT robot, robot_model, robot_sha256 FROM runs").fetchone()
    assert row == ("boston_dynamics_spot", "fallback", None)
    assert db.execute("PRAGMA foreign_key_check").fetchall() == []
    assert db.execute("PRAGMA foreign_keys").fetchone()[0] == 1  # back on after the rebuild
    with pytest.raises(Exception, match="FOREIGN KEY"):
        db.execute(
            "INSERT INTO label_events (run_id, start_ns, end_ns, verdict, annotator, "
            "created_at) VALUES (99, 0, 10, 'no_slip', 'a', 'x')"
        )
    db.close()
    db = connect(settings, migrate=True)  # the stats triggers came back with the table
    before = db.execute("SELECT n FROM stats_version").fetchone()[0]
    db.execute("UPDATE runs SET site = 'x'")
    assert db.execute("SELECT n FROM stats_version").fetchone()[0] == before + 1


def test_a_model_is_trained_for_the_robot_with_the_most_labels(db, settings, make_mcap):
    from prepare.jobs import detect_and_queue
    from prepare.train import one_robot

    spot = ingest_file(db, settings, make_mcap(200)).run
    go1 = ingest_file(db, settings, make_mcap(200, names=UNITREE, seed=1)).run
    for run in (spot, go1):
        detect_and_queue(db, settings, run.id)
    assert one_robot(db, None, None) == ("boston_dynamics_spot", [spot.id])  # no label: Spot's
    for k in range(3):  # three labels on the Go1's run, none on Spot's
        db.execute(
            "INSERT INTO label_events (run_id, start_ns, end_ns, verdict, annotator, created_at) "
            "VALUES (?, ?, ?, 'no_slip', 'a', 'x')",
            [go1.id, go1.start_ns + k, go1.start_ns + k + 10],
        )
    assert one_robot(db, None, None) == ("unitree_go1", [go1.id])
    assert one_robot(db, "boston_dynamics_spot", None) == ("boston_dynamics_spot", [spot.id])
    assert one_robot(db, None, [go1.id]) == ("unitree_go1", [go1.id])  # the runs asked for
