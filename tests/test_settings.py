import re
from pathlib import Path

import pytest

from prepare.errors import ConfigError
from prepare.settings import SETTINGS, Settings, settings_help


def test_defaults_are_the_embedded_ones():
    s = Settings.from_env({})
    assert s.data_dir == Path("data")
    assert s.db_path == Path("data/annotations.db")
    assert (s.host, s.port, s.model_clock_ms) == ("127.0.0.1", 8000, 60)
    assert s.tick_ns == 60_000_000


def test_environment_values_are_parsed():
    s = Settings.from_env(
        {
            "PREPARE_PORT": "9001",
            "PREPARE_DEMO": "off",
            "PREPARE_DATA_DIR": "/tmp/x",
            "PREPARE_MAX_BAD_FRACTION": "0.25",
        }
    )
    assert (s.port, s.demo, s.data_dir, s.max_bad_fraction) == (9001, False, Path("/tmp/x"), 0.25)


@pytest.mark.parametrize(
    "env, key",
    [
        ({"PREPARE_PORT": "eighty"}, "PREPARE_PORT"),
        ({"PREPARE_PORT": "70000"}, "PREPARE_PORT"),
        ({"PREPARE_DEMO": "maybe"}, "PREPARE_DEMO"),
        ({"PREPARE_MODEL_CLOCK_MS": "0"}, "PREPARE_MODEL_CLOCK_MS"),
        ({"PREPARE_MAX_GAP_MS": "10"}, "PREPARE_MAX_GAP_MS"),
        ({"PREPARE_DATADIR": "x"}, "PREPARE_DATADIR"),
        ({"PREPARE_DETECTOR": "stanse"}, "PREPARE_DETECTOR"),
        ({"PREPARE_MAX_INFLATE_RATIO": "0.5"}, "PREPARE_MAX_INFLATE_RATIO"),
        ({"PREPARE_MAX_UPLOAD_BYTES": "0"}, "PREPARE_MAX_UPLOAD_BYTES"),
        ({"PREPARE_MAX_BAD_FRACTION": "2"}, "PREPARE_MAX_BAD_FRACTION"),
        ({"PREPARE_CONTAMINATION": "0.7"}, "PREPARE_CONTAMINATION"),
        ({"PREPARE_AUDIT_SHARE": "-0.1"}, "PREPARE_AUDIT_SHARE"),
        ({"PREPARE_DOUBLE_SHARE": "0.9"}, "PREPARE_DOUBLE_SHARE"),
        ({"PREPARE_SLIP_CUE_MPS": "0"}, "PREPARE_SLIP_CUE_MPS"),
        ({"PREPARE_MAX_ITEM_S": "0.5"}, "PREPARE_MAX_ITEM_S"),
        ({"PREPARE_MIN_ACTIVE_F": "1.5"}, "PREPARE_MIN_ACTIVE_F"),
        ({"PREPARE_TARGET_RECALL": "0.3"}, "PREPARE_TARGET_RECALL"),
        ({"PREPARE_RECALL_MIN_AUDITS": "0"}, "PREPARE_RECALL_MIN_AUDITS"),
        ({"PREPARE_REPLAY_IDLE_S": "0"}, "PREPARE_REPLAY_IDLE_S"),
        ({"PREPARE_BACKUP_EVERY_H": "-1"}, "PREPARE_BACKUP_EVERY_H"),
        ({"PREPARE_LEASE_MINUTES": "0"}, "PREPARE_LEASE_MINUTES"),
        ({"PREPARE_TRAIN_JOBS": "0"}, "PREPARE_TRAIN_JOBS"),
        ({"PREPARE_TRAIN_PRESET": "fastest"}, "PREPARE_TRAIN_PRESET"),
    ],
)
def test_bad_settings_name_the_variable(env, key):
    with pytest.raises(ConfigError) as info:
        Settings.from_env(env)
    assert key in info.value.message
    assert info.value.detail["key"] == key
    if key in {s.env for s in SETTINGS}:  # a known setting's error names its bad value too,
        # as KEY=value (the value parsed: 2 -> 2.0, a text quoted)
        shown = rf"{key}='?{re.escape(env[key])}(\.0)?'?(?![\d.])"
        assert re.search(shown, info.value.message), info.value.message


def test_every_setting_has_help_and_is_in_the_table():
    table = settings_help()
    for s in SETTINGS:
        assert s.help.strip()
        assert f"`{s.env}`" in table


def test_each_twin_is_declared_once():
    """The preset names, the tf message types: one declaration each, the rest derived."""
    import ast
    import typing

    import prepare
    from prepare.api.models import SweepIn, TrainIn
    from prepare.models._records import Experiment
    from prepare.settings import PRESET_NAMES
    from prepare.train import PRESETS

    assert set(PRESETS) == set(PRESET_NAMES)
    from prepare.detect import DEFAULT_DETECTOR, DETECTORS
    from prepare.settings import DETECTOR_NAMES, Settings

    assert sorted(DETECTORS) == list(DETECTOR_NAMES) and Settings().detector == DEFAULT_DETECTOR
    for hint in (
        TrainIn.model_fields["preset"].annotation,
        SweepIn.model_fields["preset"].annotation,
        typing.get_type_hints(Experiment)["preset"],
    ):
        assert typing.get_args(hint) == PRESET_NAMES, hint
    root = Path(prepare.__file__).parent
    assigned = [
        path.relative_to(root).as_posix()
        for path in root.rglob("*.py")
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.Assign)
        and any(isinstance(t, ast.Name) and t.id == "TF_TYPES" for t in node.targets)
    ]
    assert assigned == ["ingest/_sources.py"], assigned
