"""The public surface is pinned: a change to it is a deliberate change to this test."""

import prepare
import prepare.ingest
import prepare.robot


def test_public_names():
    assert prepare.__all__ == ["PrepareError", "Settings", "__version__"]
    assert prepare.robot.__all__ == ["JOINTS", "KINDS", "LEGS", "SIGNALS", "canonical_joint",
                                     "load_joint_map", "parse_joint_map", "signal_index"]
    assert sorted(prepare.ingest.__all__) == sorted([
        "FORMATS", "IngestResult", "LogData", "Run", "RunArrays", "get_run", "ingest_file",
        "list_runs", "load_arrays", "model_clock", "read_log", "sha256_file", "sniff_format",
        "sweep_orphans"])
    for module in (prepare, prepare.ingest, prepare.robot):
        for name in module.__all__:
            assert getattr(module, name) is not None


def test_doctests_run():
    import doctest

    import prepare.ingest as ingest
    import prepare.robot.joints as joints
    for module in (joints, ingest):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0
