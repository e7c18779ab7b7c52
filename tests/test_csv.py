import numpy as np
import pytest

from prepare.errors import BadSamples, UnmappableJoints, UnsupportedFormat
from prepare.ingest import read_log
from prepare.robot import JOINTS


def _csv(tmp_path, header, rows):
    path = tmp_path / "log.csv"
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows))
    return path


def test_spot_names_with_kinds(tmp_path):
    header = ["time_ns"] + [f"{j}.position" for j in JOINTS] + [f"{j}_effort" for j in JOINTS]
    rows = [[1000 + i * 20_000_000] + [i * 0.1] * 12 + [i] * 12 for i in range(10)]
    log = read_log(_csv(tmp_path, header, rows))
    assert log.stamps_ns.tolist() == [1000 + i * 20_000_000 for i in range(10)]
    assert np.allclose(log.values[:, 0], np.arange(10) * 0.1)
    assert np.allclose(log.values[:, 24], np.arange(10))
    assert np.isnan(log.values[:, 12:24]).all()


def test_seconds_are_converted_exactly(tmp_path):
    header = ["Time(s)"] + list(JOINTS)
    log = read_log(_csv(tmp_path, header, [["42.5811"] + [0] * 12, ["42.5836"] + [0] * 12]))
    assert log.stamps_ns.tolist() == [42_581_100_000, 42_583_600_000]


def test_no_time_column(tmp_path):
    with pytest.raises(BadSamples, match="no time column"):
        read_log(_csv(tmp_path, ["a", "b"], [[1, 2]]))


def test_unmapped_joint_columns_are_listed(tmp_path):
    header = ["time"] + [f"JointPosLeg{k}_{p}" for k in range(4) for p in ("a", "b", "c")]
    with pytest.raises(UnmappableJoints, match="Leg0_a"):
        read_log(_csv(tmp_path, header, [[0.0] + [0] * 12]))


def test_unitree_columns_map_without_a_joint_map(tmp_path):
    legs = ("FR", "FL", "RR", "RL")
    header = ["time"] + [f"JointPos{leg}_{p}" for leg in legs for p in ("hip", "thigh", "calf")]
    log = read_log(_csv(tmp_path, header, [[0.0] + list(range(12)), [0.1] + list(range(12))]))
    assert log.joint_names["fr_hx"] == "FR_hip" and log.joint_names["hl_kn"] == "RL_calf"
    assert log.values[0, JOINTS.index("fr_hx")] == 0 and log.values[0, JOINTS.index("hl_kn")] == 11


def test_a_text_value_names_the_row(tmp_path):
    header = ["time"] + list(JOINTS)
    with pytest.raises(BadSamples, match="row 3"):
        read_log(_csv(tmp_path, header, [[0.0] + [0] * 12, [0.1, "oops"] + [0] * 11]))


def test_binary_garbage_is_not_a_log(tmp_path):
    path = tmp_path / "x.bin"
    path.write_bytes(bytes(range(256)))
    with pytest.raises(UnsupportedFormat, match="not a log this tool reads"):
        read_log(path)
