"""The Spot model: Menagerie and the fallback agree; numpy kinematics match MuJoCo."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from prepare.robot import JOINTS
from prepare.robot.kinematics import LegGeometry, feet_in_world, forward, inverse
from prepare.robot.spot import FEET, foot_positions, load_spot, menagerie_dir, model_source


def test_menagerie_is_found_through_menagerie_root():
    folder, why = menagerie_dir()
    assert folder is not None, why
    assert model_source() == "menagerie"


@pytest.mark.parametrize("source", ["menagerie", "fallback"])
def test_both_models_have_spots_joints_and_actuators(source):
    import mujoco

    spot = load_spot(source)
    m = spot.model
    assert spot.source == source and (m.nq, m.nv, m.nu) == (19, 18, 12)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(1, m.njnt)]
    assert names == list(JOINTS)
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in spot.actuator] == list(
        JOINTS
    )
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) for i in spot.foot_geom] == list(FEET)


def test_fallback_has_menageries_dimensions_masses_and_ranges():
    a, b = load_spot("menagerie").model, load_spot("fallback").model
    assert np.allclose(a.jnt_range, b.jnt_range)
    assert np.isclose(a.body_subtreemass[1], b.body_subtreemass[1], rtol=1e-6)
    q = np.tile([0.1, 0.9, -1.5], 4)
    assert np.allclose(
        foot_positions(load_spot("menagerie"), q),
        foot_positions(load_spot("fallback"), q),
        atol=1e-9,
    )


joint_angles = arrays(np.float64, 12, elements=st.floats(-0.7, 0.7)).map(
    lambda d: np.tile([0.0, 1.0, -1.6], 4) + d * np.tile([0.8, 1.0, 1.0], 4)
)


@settings(max_examples=50, deadline=None)
@given(q=joint_angles)
def test_numpy_forward_kinematics_match_mujoco(q):
    spot = load_spot("menagerie")
    geo = LegGeometry.from_model(spot)
    assert np.allclose(forward(geo, q), foot_positions(spot, q)[0], atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(q=joint_angles)
def test_inverse_kinematics_reach_the_feet(q):
    geo = LegGeometry.from_model(load_spot("fallback"))
    feet = forward(geo, q)
    assert np.allclose(forward(geo, inverse(geo, feet)), feet, atol=1e-9)


def test_feet_in_world_match_mujoco_with_a_base_pose():
    spot = load_spot("menagerie")
    q = np.tile([0.05, 1.0, -1.7], 4)[None]
    angle = 0.4
    pose = np.array([[1.0, -2.0, 0.5, np.cos(angle / 2), 0.1, 0.0, np.sin(angle / 2)]])
    pose[0, 3:] /= np.linalg.norm(pose[0, 3:])
    expected = foot_positions(spot, q, base_pose=pose)
    assert np.allclose(feet_in_world(LegGeometry.from_model(spot), q, pose), expected, atol=1e-9)


def test_contact_point_velocity_matches_mujocos_point_jacobian_on_the_shin():
    """The material point of the foot sphere at the contact, with the body fixed at the
    origin: our ``rel + w_shin x (r down)`` equals MuJoCo's ``mj_jac`` of that point on the
    lower leg times the joint rates, and it differs from the centre's velocity by w x r."""
    import mujoco

    from prepare.robot.contact import FOOT_RADIUS_M, contact_points, contact_state, leg_jacobians
    from prepare.robot.spot import HOME_JOINTS

    spot = load_spot("menagerie")
    m, d = spot.model, mujoco.MjData(spot.model)
    geo = LegGeometry.from_model(spot)
    assert np.isclose(m.geom_size[spot.foot_geom[0], 0], FOOT_RADIUS_M)
    rng = np.random.default_rng(5)
    down = np.array([0.0, 0.0, -1.0])
    jacp = np.zeros((3, m.nv))
    for _ in range(5):
        q, qd = HOME_JOINTS + rng.normal(0, 0.3, 12), rng.normal(0, 3, 12)
        feet, jac = leg_jacobians(geo, q[None])
        rel, _ = contact_state(jac, qd[None], np.zeros((1, 12)))
        points, vel = contact_points(feet, rel, q[None], qd[None], down[None])
        d.qpos[:] = spot.home_qpos(height=0.0)
        d.qpos[:3], d.qpos[3:7] = 0.0, [1.0, 0.0, 0.0, 0.0]
        d.qpos[spot.qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)  # mj_jac reads the dofs' axes from it
        qvel = np.zeros(m.nv)
        qvel[spot.dof_adr] = qd
        for leg in range(4):
            mujoco.mj_jac(m, d, jacp, None, points[0, leg], spot.foot_body[leg])
            assert np.allclose(vel[0, leg], jacp @ qvel, atol=1e-9)
        assert np.abs(vel - rel).max() > 1e-3  # the shins turn: the correction is not nil
