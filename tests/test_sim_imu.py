"""The simulator logs a body IMU: /imu at 250 Hz from the base's rotation and proper
acceleration, with a drawn noise, bias, drift and latency, and nothing else changed."""

import numpy as np
import pytest

from prepare.ingest import read_log
from prepare.simulate import load_truth, simulate


@pytest.fixture(scope="module")
def with_and_without(tmp_path_factory):
    root = tmp_path_factory.mktemp("imu")
    on = simulate(minutes=0.3, seed=11, out_dir=root, stem="on", jobs=1, odometry="none")
    off = simulate(
        minutes=0.3, seed=11, out_dir=root, stem="off", jobs=1, odometry="none", imu=False
    )
    return on, off


def test_the_imu_reads_the_bases_rotation_and_gravity(with_and_without):
    on, _ = with_and_without
    log, truth = read_log(on.mcap), load_truth(on.truth)
    seconds = (log.imu_stamps_ns[-1] - log.imu_stamps_ns[0]) / 1e9
    assert 230 < len(log.imu_stamps_ns) / seconds < 260  # 250 Hz, a few dropped
    assert np.isnan(log.imu[:, 6:]).all()  # a raw IMU: no orientation
    assert 9.3 < np.median(log.imu[:, 5]) < 10.3  # gravity along the body's z
    rate = np.column_stack(
        [np.interp(truth["stamp_ns"], log.imu_stamps_ns, log.imu[:, c]) for c in range(3)]
    )
    for c in range(3):
        assert np.corrcoef(rate[:, c], truth["base_vel"][:, 3 + c])[0, 1] > 0.9
    drawn = truth["meta"]["imu"]
    assert 0.002 <= drawn["gyro_noise"] <= 0.01 and len(drawn["gyro_bias"]) == 3


def test_the_imu_changes_no_other_topic(with_and_without):
    on, off = with_and_without
    a, b = read_log(on.mcap), read_log(off.mcap)
    assert np.array_equal(a.stamps_ns, b.stamps_ns)
    assert np.array_equal(a.values, b.values, equal_nan=True)
    assert len(b.imu_stamps_ns) == 0 and load_truth(off.truth)["meta"]["imu"] is None


def test_the_legacy_sensors_log_no_imu(tmp_path):
    r = simulate(minutes=0.1, seed=3, out_dir=tmp_path, jobs=1, sensors="legacy")
    assert len(read_log(r.mcap).imu_stamps_ns) == 0
