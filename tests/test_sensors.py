"""The realistic sensor model: drawn per log within real robots' ranges, recorded, honoured."""

import dataclasses
import json

import numpy as np
import pytest

from prepare.ingest import read_log
from prepare.simulate import LOAD_N, SLIP_MIN_S, SLIP_SPEED_MPS, STANCE_MIN_S, load_truth, simulate
from prepare.simulate._sensors import LEGACY, draw


def test_the_slip_definition_is_pinned():
    # The ground truth every benchmark is measured against: changing one of these makes
    # slips easier or harder to find, so it must be a visible decision, not a side effect.
    assert (LOAD_N, STANCE_MIN_S, SLIP_SPEED_MPS, SLIP_MIN_S) == (40.0, 0.04, 0.15, 0.03)


def test_draws_stay_in_the_ranges_real_robots_show():
    rng = np.random.default_rng(0)
    draws = [draw(rng) for _ in range(400)]
    for s in draws:
        assert 0.5e-3 <= s.encoder_noise <= 2e-3 and max(map(abs, s.encoder_bias)) <= 5e-3
        assert 0.02 <= s.velocity_noise <= 0.06 and 0.2 <= s.effort_noise <= 0.6
        assert max(abs(g - 1) for g in s.effort_gain) <= 0.02
        assert 1e-3 <= s.odom_jitter <= 5e-3 and s.stamp_jitter_ns <= 5_000_000
        assert 1_000_000 <= s.odom_latency_ns <= 6_000_000
        assert 0.001 <= s.joint_drop <= 0.01 and 0.001 <= s.odom_drop <= 0.01
    none = sum(s.odometry == "none" for s in draws) / len(draws)
    assert 0.18 < none < 0.32  # one log in four
    assert {s.odometry for s in draws} == {"none", "noisy"}


def test_forcing_the_odometry_changes_nothing_else():
    a = draw(np.random.default_rng(7), odometry="exact")
    b = draw(np.random.default_rng(7), odometry="none")
    assert dataclasses.replace(a, odometry="none") == b


def test_unknown_models_are_named():
    with pytest.raises(ValueError, match="unknown sensor model 'perfect'"):
        draw(np.random.default_rng(0), "perfect")
    with pytest.raises(ValueError, match="unknown odometry condition 'gps'"):
        draw(np.random.default_rng(0), odometry="gps")


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    return simulate(
        minutes=0.3, seed=11, out_dir=tmp_path_factory.mktemp("noisy"), jobs=1, odometry="noisy"
    )


@pytest.mark.slow
def test_the_log_carries_the_drawn_imperfections(noisy):
    truth = load_truth(noisy.truth)
    meta = truth["meta"]
    assert meta["sensors"] == json.loads(json.dumps(noisy.sensors.to_dict()))
    assert meta["sensors"]["model"] == "realistic"
    assert {"period_s", "duty", "swing_height_m", "relief"} <= set(meta["walk"])
    assert meta["pieces"][0]["patches"]  # the ground walked on
    log = read_log(noisy.mcap)
    err = log.values[:, :12] - truth["position"]
    bias = np.asarray(noisy.sensors.encoder_bias)
    assert (
        np.abs(err.mean(axis=0) - bias).max()
        < 4 * noisy.sensors.encoder_noise / np.sqrt(len(err)) + 1e-4
    )
    assert abs(err.std(axis=0).mean() - noisy.sensors.encoder_noise) < 0.2e-3
    # odometry: its own topic, late, noisy, with a twist in the body frame
    assert len(log.base_stamps_ns) and len(log.base_twist) == len(log.base_stamps_ns)
    true = np.column_stack(
        [
            np.interp(
                log.base_stamps_ns - noisy.sensors.odom_latency_ns,
                truth["stamp_ns"],
                truth["base_pose"][:, c],
            )
            for c in range(3)
        ]
    )
    jitter = np.linalg.norm(np.diff(log.base_pose[:, :3] - true, axis=0), axis=1)
    assert np.median(jitter) > 0.5 * noisy.sensors.odom_jitter  # noise, not the truth


@pytest.mark.slow
def test_a_log_without_odometry_has_no_odometry(tmp_path):
    res = simulate(minutes=0.1, seed=12, out_dir=tmp_path, jobs=1, odometry="none")
    log = read_log(res.mcap)
    assert len(log.base_stamps_ns) == 0 and res.sensors.odometry == "none"


@pytest.mark.slow
def test_exact_odometry_is_the_truth(tmp_path):
    res = simulate(minutes=0.1, seed=12, out_dir=tmp_path, jobs=1, odometry="exact")
    log, truth = read_log(res.mcap), load_truth(res.truth)
    assert np.array_equal(log.base_stamps_ns, truth["stamp_ns"])
    assert np.allclose(log.base_pose, truth["base_pose"])
    speed = np.linalg.norm(log.base_twist[:, :3], axis=1)
    assert np.allclose(speed, np.linalg.norm(truth["base_vel"][:, :3], axis=1))


def test_legacy_is_the_earlier_model():
    assert LEGACY.odometry == "exact" and LEGACY.encoder_noise == 5e-4
    assert draw(np.random.default_rng(0), "legacy") == LEGACY


def test_the_stance_cue_s_jacobian_and_force_match_slow_references():
    from prepare.detect._contact import contact_state, leg_jacobians
    from prepare.robot.kinematics import LegGeometry, forward
    from prepare.robot.spot import HOME_JOINTS, load_spot

    geo = LegGeometry.from_model(load_spot())
    rng = np.random.default_rng(3)
    q = HOME_JOINTS + rng.normal(0, 0.3, (50, 12))
    feet, jac = leg_jacobians(geo, q)
    assert np.allclose(feet, forward(geo, q))
    for j in range(3):
        step = np.zeros(12)
        step[j::3] = 1e-6
        numeric = (forward(geo, q + step) - forward(geo, q - step)) / 2e-6
        assert np.abs(jac[..., j] - numeric).max() < 1e-6
    tau, qd = rng.normal(0, 20, (50, 12)), rng.normal(0, 2, (50, 12))
    rel, force = contact_state(jac, qd, tau)
    jt = np.swapaxes(jac, -1, -2)
    assert np.allclose(force, -np.linalg.solve(jt, tau.reshape(50, 4, 3, 1))[..., 0])
    assert np.allclose(rel, (jac @ qd.reshape(50, 4, 3, 1))[..., 0])
