"""What the review page reads per item, and the shortcuts that make it fast: arrays mapped
once per run, the foot cues over the range's own odometry, the scores read once per
detection. Each shortcut must give what the long way gives."""

import dataclasses

import numpy as np
import pytest

from prepare.detect import detect_run, range_tracks, score_trace
from prepare.detect._contact import stance_ground_speed
from prepare.ingest import RunArrays, get_run, load_arrays
from prepare.ingest._store import runs_dir, write_arrays
from prepare.robot.contact import LOW_WINDOW_S
from prepare.robot.spot import spot_geometry


def _whole_run_cues(a, start_ns: int, end_ns: int):
    """The foot cues the long way: every odometry sample of the run, no slicing."""
    t = np.asarray(a.raw_t_ns)
    lo = int(np.searchsorted(t, start_ns - int(LOW_WINDOW_S * 1e9)))
    first, hi = (int(v) for v in np.searchsorted(t, [start_ns, end_ns]))
    speed, planted, how = stance_ground_speed(
        spot_geometry(),
        t[lo:hi],
        np.asarray(a.raw_values[lo:hi], float),
        np.asarray(a.base_t_ns),
        np.asarray(a.base_pose),
        np.asarray(a.base_twist),
    )
    return t[first:hi], speed[first - lo :], planted[first - lo :], how


@pytest.mark.slow
def test_range_cues_equal_the_whole_run_computation(labelled):
    settings, db = labelled
    a = load_arrays(settings.data_dir, get_run(db, 1).sha256)
    t = np.asarray(a.raw_t_ns)
    rng = np.random.default_rng(7)
    starts = [int(t[0]), int(t[-1]) - 2_000_000_000] + [
        int(v) for v in rng.integers(t[0], t[-1], 4)
    ]
    for start in starts:
        end = start + int(rng.integers(500_000_000, 6_000_000_000))
        c = range_tracks(a, start, end)
        t_ns, speed, planted, how = _whole_run_cues(a, start, end)
        assert np.array_equal(c.t_ns, t_ns) and np.array_equal(c.t_ns, t[c.index])
        np.testing.assert_allclose(c.speed, speed, rtol=0, atol=1e-12)
        assert np.array_equal(c.stance, planted) and c.cue == how
    empty = range_tracks(a, int(t[-1]) + 1, int(t[-1]) + 10)
    assert empty.speed.shape == (0, 4) and empty.cue == {}


@pytest.mark.slow
def test_the_replay_colours_the_feet_by_the_foot_cues(labelled):
    from prepare.replay._session import ReplayData

    settings, db = labelled
    a = load_arrays(settings.data_dir, get_run(db, 1).sha256)
    start = int(a.raw_t_ns[0]) + 20_000_000_000
    data = ReplayData(a, start, start + 4_000_000_000)
    c = range_tracks(a, start, start + 4_000_000_000)
    assert np.array_equal(data.t_ns, c.t_ns)
    assert np.array_equal(data.foot_speed, np.nan_to_num(c.speed))
    assert data.base is not None and data.base.shape == (len(data.t_ns), 7)


def test_arrays_are_mapped_once_and_a_reingest_is_seen(settings):
    rng = np.random.default_rng(3)
    n = 50
    arrays = RunArrays(
        raw_t_ns=np.arange(n, dtype=np.int64) * 20_000_000,
        raw_values=rng.normal(size=(n, 36)),
        tick_t_ns=np.arange(n, dtype=np.int64) * 20_000_000,
        tick_values=rng.normal(size=(n, 36)),
        tick_valid=np.ones(n, bool),
        base_t_ns=np.zeros(0, np.int64),
        base_pose=np.zeros((0, 7)),
        tick_base_pose=np.zeros((0, 7)),
        base_twist=np.zeros((0, 6)),
        imu_t_ns=np.zeros(0, np.int64),
        imu=np.zeros((0, 10)),
        tick_imu=np.zeros((0, 6)),
        contact_t_ns=np.zeros(0, np.int64),
        contact=np.zeros((0, 4)),
        signals_present=[],
        signals_derived=[],
        warnings=[],
    )
    write_arrays(settings.data_dir, "abc123", arrays)
    first = load_arrays(settings.data_dir, "abc123")
    assert load_arrays(settings.data_dir, "abc123") is first
    assert not first.raw_values.flags.writeable
    np.testing.assert_array_equal(first.raw_values, arrays.raw_values)
    # the same hash written again (a run deleted, then uploaded again) is read afresh
    import shutil

    shutil.rmtree(runs_dir(settings.data_dir) / "abc123")
    changed = dataclasses.replace(arrays, raw_values=arrays.raw_values + 1.0)
    write_arrays(settings.data_dir, "abc123", changed)
    again = load_arrays(settings.data_dir, "abc123")
    np.testing.assert_array_equal(again.raw_values, changed.raw_values)
    unmapped = load_arrays(settings.data_dir, "abc123", mmap=False)
    assert unmapped is not again and unmapped.raw_values.flags.writeable


@pytest.mark.slow
def test_the_score_trace_follows_a_new_detection(labelled):
    settings, db = labelled
    a = load_arrays(settings.data_dir, get_run(db, 1).sha256)
    lo = int(a.tick_t_ns[0])
    hi = lo + 30_000_000_000
    before = score_trace(db, settings, 1, lo, hi)
    assert before is not None and before["cutoff"] is not None
    detect_run(db, settings, 1, contamination=0.3)
    after = score_trace(db, settings, 1, lo, hi)
    assert after is not None and after["cutoff"] is not None
    # a larger share flagged lowers the lowest flagged score
    assert after["cutoff"] < before["cutoff"]


def test_the_odometry_window_interpolates_exactly_and_keeps_two_samples(labelled):
    settings, db = labelled
    a = load_arrays(settings.data_dir, get_run(db, 1).sha256)
    bt, pose = np.asarray(a.base_t_ns), np.asarray(a.base_pose)
    t = np.asarray(a.raw_t_ns)
    for first, last in [(int(t[100]), int(t[400])), (int(t[0]), int(t[5]))]:
        near = a.odometry_near(first, last)
        x = t[(t >= first) & (t <= last)]
        for c in range(7):
            assert np.array_equal(
                np.interp(x, bt[near], pose[near, c]), np.interp(x, bt, pose[:, c])
            )
    # past the odometry's end (or before its start) there are still two samples to hold
    for edge in (int(bt[-1]) + 10**9, int(bt[0]) - 10**9):
        near = a.odometry_near(edge, edge + 10**9)
        assert len(bt[near]) == 2
