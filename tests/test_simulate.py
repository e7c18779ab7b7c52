"""The simulator: it walks, it slips where the ground is slippery, its truth matches its log."""

import hashlib

import numpy as np
import pytest

from prepare.ingest import ingest_file, load_arrays, read_log
from prepare.robot.kinematics import LegGeometry, feet_in_world
from prepare.robot.spot import load_spot
from prepare.simulate import load_truth, simulate
from prepare.simulate._physics import run_walk


@pytest.fixture(scope="module")
def mixed_log(tmp_path_factory):
    """Three minutes on the default mixed ground, seed 0 (two pieces walked in parallel)."""
    return simulate(minutes=3, seed=0, out_dir=tmp_path_factory.mktemp("sim"), jobs=2)


@pytest.fixture(scope="module")
def ice_log(tmp_path_factory):
    """One minute on ice: plenty of slips to compare with the log's own kinematics (legacy
    sensors: the check below differentiates world foot positions over the stamps, which
    realistic stamp jitter and odometry noise would swamp; it tests the truth, not them)."""
    return simulate(
        minutes=1,
        seed=2,
        out_dir=tmp_path_factory.mktemp("ice"),
        terrain="ice",
        jobs=1,
        sensors="legacy",
    )


@pytest.mark.slow
def test_walks_on_rock_without_falling_or_slipping():
    seg = run_walk(seconds=20, seed=1, terrain="flat_rock", pushes_per_minute=0)
    assert seg.fall.sum() == 0
    assert seg.base_pose[-1, 0] > 5.0  # it got somewhere
    assert seg.slip.any(axis=1)[seg.logged].mean() < 0.01
    assert 0.4 < seg.contact[seg.logged].mean() < 0.7  # a trot: about half the feet down


@pytest.mark.slow
def test_slips_on_ice():
    seg = run_walk(seconds=30, seed=1, terrain="ice", pushes_per_minute=0)
    slip = seg.slip.any(axis=1)[seg.logged]
    events = np.count_nonzero(np.diff(slip.astype(int)) == 1)
    assert slip.mean() > 0.005 and events >= 3
    assert set(np.unique(seg.friction)) == {0.1, 0.9}  # ice after the firm start
    assert (seg.friction[seg.slip] == 0.1).mean() > 0.9  # and the slips are on the ice
    assert seg.fall.sum() == 0


@pytest.mark.slow
def test_the_fallback_model_walks_too():
    seg = run_walk(seconds=6, seed=2, terrain="flat_rock", source="fallback", pushes_per_minute=0)
    assert seg.source == "fallback" and seg.fall.sum() == 0 and seg.base_pose[-1, 0] > 1.0


@pytest.mark.slow
def test_slips_are_rare_but_present_on_mixed_ground(mixed_log):
    # Seeds differ in how much ice and slope they meet: bench/simulate.py reports the spread
    # (mean about 2.6% over seeds 0-4); one seed is only held to "rare but present".
    assert 0.001 <= mixed_log.slip_share <= 0.06, mixed_log.slip_share
    truth = load_truth(mixed_log.truth)
    events = np.count_nonzero(np.diff(truth["slip"].astype(int)) == 1)
    assert events >= 5
    assert truth["meta"]["slip_definition"]["speed_mps"] == 0.15
    assert truth["slip"].shape == (mixed_log.samples,)


def test_the_log_ingests_through_our_own_ingest(db, settings, mixed_log):
    run = ingest_file(db, settings, mixed_log.mcap).run
    truth = load_truth(mixed_log.truth)
    arrays = load_arrays(settings.data_dir, run.sha256)
    assert run.samples == mixed_log.samples and run.has_base_pose
    assert np.array_equal(arrays.raw_t_ns, truth["stamp_ns"])
    assert len(run.signals_present) == 36 and run.signals_derived == []
    assert any("gaps" in w for w in run.warnings)  # the 1 s seam between the pieces


@pytest.mark.slow
def test_truth_agrees_with_foot_velocities_from_the_logged_data(ice_log):
    """Forward kinematics of the logged joints and odometry: slipping feet move, planted don't."""
    log = read_log(ice_log.mcap)
    truth = load_truth(ice_log.truth)
    pose = np.column_stack(
        [np.interp(log.stamps_ns, log.base_stamps_ns, log.base_pose[:, c]) for c in range(7)]
    )
    feet = feet_in_world(LegGeometry.from_model(load_spot()), log.values[:, :12], pose)
    dt = np.diff(log.stamps_ns)[:, None] / 1e9
    speed = np.linalg.norm(np.diff(feet[:, :, :2], axis=0), axis=2) / dt  # (N-1, 4)
    slip = truth["foot_slip"][1:] & (dt[:, 0] < 0.03)[:, None]
    planted = (
        truth["foot_contact"][1:]
        & truth["foot_contact"][:-1]
        & ~truth["foot_slip"][1:]
        & ~truth["foot_slip"][:-1]
    )
    assert slip.sum() > 30
    assert np.median(speed[slip]) > 4 * np.median(speed[planted])
    # ranking: a random slipping foot is faster than a random planted one most of the time
    rng = np.random.default_rng(0)
    a = rng.choice(speed[slip], 2000)
    b = rng.choice(speed[planted], 2000)
    assert (a > b).mean() > 0.8


@pytest.mark.slow
def test_same_seed_same_files(tmp_path):
    one = simulate(minutes=0.1, seed=5, out_dir=tmp_path / "a", jobs=1)
    two = simulate(minutes=0.1, seed=5, out_dir=tmp_path / "b", jobs=1)
    digest = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()  # noqa: E731
    assert digest(one.mcap) == digest(two.mcap)
    assert digest(one.truth) == digest(two.truth)


def test_bad_arguments_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown terrain 'lava'"):
        simulate(minutes=1, seed=0, out_dir=tmp_path, terrain="lava")
    with pytest.raises(ValueError, match="minutes must be > 0"):
        simulate(minutes=0, seed=0, out_dir=tmp_path)


@pytest.mark.slow
def test_falls_are_detected_and_the_robot_reset(monkeypatch):
    import prepare.simulate._physics as physics

    class Shove(physics._Pushes):
        def __init__(self, rng, seconds, per_minute, newtons=None):
            self.start, self.length = np.array([4.0]), np.array([0.4])
            self.force = np.array([[0.0, 1500.0]])  # a kick no trot survives

    monkeypatch.setattr(physics, "_Pushes", Shove)
    seg = physics.run_walk(seconds=12, seed=3, terrain="flat_rock")
    assert seg.fall.sum() >= 1
    after = np.flatnonzero(seg.fall)[0]
    assert not seg.logged[after : after + 50].any()  # standing up again is not logged
    assert seg.logged[-50:].all()  # then it walks on
    assert np.all(np.diff(seg.t_ns) > 0)  # one clock through the reset


def test_truth_stamps_are_the_log_stamps_in_order(mixed_log):
    truth = load_truth(mixed_log.truth)
    assert np.all(np.diff(truth["stamp_ns"]) > 0)


def test_the_walk_controller_is_drawn_after_every_other_draw(tmp_path):
    """The same seed under either controller has the same sensors, world and pushes; the
    walk's own parameters are recorded in the truth's meta; a seed's trot is the trot it
    was before the walk existed (its draws come first: the trot log's digest was checked
    against the commit before the walk, f5f47b9, when it was added)."""
    from prepare.simulate import WalkParams

    rng = np.random.default_rng([5, 16])
    trot = WalkParams.draw(rng)
    assert trot.with_controller("trot", rng) is trot
    trot_log = simulate(minutes=0.1, seed=5, out_dir=tmp_path / "t", jobs=1)
    walk_log = simulate(minutes=0.1, seed=5, out_dir=tmp_path / "w", jobs=1, controller="walk")
    meta = {k: load_truth(p.truth)["meta"] for k, p in (("trot", trot_log), ("walk", walk_log))}
    assert meta["trot"]["sensors"] == meta["walk"]["sensors"]
    assert meta["trot"]["walk"]["controller"] == "trot"
    walk = meta["walk"]["walk"]
    assert walk["controller"] == "walk" and walk["duty"] >= 0.65 and walk["crouch_m"] > 0
    same = ("pushes_per_minute", "push_n", "relief")
    assert all(walk[k] == meta["trot"]["walk"][k] for k in same)
    with pytest.raises(ValueError, match="unknown controller 'gallop'"):
        simulate(minutes=0.1, seed=5, out_dir=tmp_path, controller="gallop")


@pytest.mark.slow
def test_the_walk_keeps_more_feet_down_and_walks_on_rock_without_slipping():
    from prepare.simulate import WalkParams

    rng = np.random.default_rng([1, 16])
    walk = WalkParams.draw(rng).with_controller("walk", rng)
    seg = run_walk(seconds=20, seed=1, terrain="flat_rock", pushes_per_minute=0, walk=walk)
    assert seg.fall.sum() == 0 and seg.base_pose[-1, 0] > 2.0
    assert seg.slip.any(axis=1)[seg.logged].mean() < 0.02
    assert seg.contact[seg.logged].mean() > 0.65  # three feet or four down, mostly
