import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from prepare.robot import JOINTS, KINDS, SIGNALS, canonical_joint, load_joint_map, signal_index


def test_36_signals_kind_major():
    assert len(JOINTS) == 12 and len(SIGNALS) == 36
    assert SIGNALS[0] == "fl_hx.position" and SIGNALS[12] == "fl_hx.velocity"
    assert SIGNALS[35] == "hr_kn.effort"


@given(st.sampled_from(JOINTS), st.sampled_from(KINDS))
def test_signal_index_is_the_signal_position(joint, kind):
    assert SIGNALS[signal_index(joint, kind)] == f"{joint}.{kind}"


@pytest.mark.parametrize(
    "name, joint",
    [
        ("fl.hx", "fl_hx"),
        ("hr.kn", "hr_kn"),  # Spot SDK
        ("front_left_hip_x", "fl_hx"),
        ("rear_right_knee", "hr_kn"),  # spot_ros
        ("spot/front_right_hip_y", "fr_hy"),
        ("rear_left_hip_y_joint", "hl_hy"),
        ("fl_hx", "fl_hx"),
        ("HL_KN", "hl_kn"),  # Menagerie
        ("arm0.sh0", None),
        ("FR_calf", "fr_kn"),  # Unitree
        ("RL_thigh_joint", "hl_hy"),
        ("FR_foot", None),
        ("", None),
    ],
)
def test_known_spellings_map_without_configuration(name, joint):
    assert canonical_joint(name) == joint


def test_joint_map_file(tmp_path):
    path = tmp_path / "map.json"
    path.write_text(json.dumps({"FR_calf": "front_right_knee", "FL_hip": "fl.hx"}))
    assert load_joint_map(path) == {"FR_calf": "fr_kn", "FL_hip": "fl_hx"}


@pytest.mark.parametrize(
    "content, message",
    [
        ("not json", "cannot read it as JSON"),
        ('["fl_hx"]', "expected a JSON object"),
        ('{"FR_calf": "fr_elbow"}', "'fr_elbow' is not a Spot joint"),
    ],
)
def test_bad_joint_maps_say_what_is_wrong(tmp_path, content, message):
    path = tmp_path / "map.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        load_joint_map(path)
