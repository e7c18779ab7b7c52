"""Every real file in ../shared/realdata ends as a run or as a clear ingest error."""

from pathlib import Path

import pytest
from helpers import REALDATA

from prepare.errors import IngestError
from prepare.ingest import ingest_file, list_runs
from prepare.robot import load_joint_map
from prepare.settings import REPO_ROOT

GO1_MAP = REPO_ROOT / "examples" / "joint-maps" / "unitree-go1.json"
LOGS = sorted(p for p in REALDATA.rglob("*") if p.suffix in {".mcap", ".db3", ".csv", ".bag"})

# What each real file must become: a code of prepare.errors, or "run".
EXPECTED = {
    "go1.csv": "run",  # Unitree names pick the Go1 (tested with its joint map below too)
    "go1_odom.csv": "bad_samples",  # a pose table without a time column
}


@pytest.mark.skipif(not REALDATA.is_dir(), reason=f"the shared real data is not at {REALDATA}")
def test_the_real_data_is_there():
    assert len(LOGS) >= 25


@pytest.mark.parametrize("path", LOGS, ids=[str(p.relative_to(REALDATA)) for p in LOGS])
def test_real_file_becomes_a_run_or_a_clear_error(db, settings, path: Path):
    expected = EXPECTED.get(path.name, "no_joint_states")  # none of the MCAP/db3 files has joints
    try:
        run = ingest_file(db, settings, path).run
    except IngestError as exc:
        assert exc.code == expected, exc.message
        assert len(exc.message) > 30
        assert list_runs(db) == []
        runs = settings.data_dir / "runs"
        assert not runs.exists() or not any(runs.iterdir())
    else:
        assert expected == "run", f"{path.name} became run {run.id}"


def test_errors_name_the_channels_found(db, settings):
    with pytest.raises(IngestError) as info:
        ingest_file(db, settings, REALDATA / "mcap/rosbag2/talker/talker.mcap")
    assert "/rosout (rcl_interfaces/msg/Log, cdr)" in info.value.message
    assert "/topic (std_msgs/msg/String, cdr)" in info.value.message


def test_chatter_db3_is_read_as_a_ros2_bag(db, settings):
    with pytest.raises(IngestError, match=r"ros2db3 file; channels found: /chatter \(std_msgs"):
        ingest_file(db, settings, REALDATA / "mcap/not_mcap/chatter.db3")


def test_go1_trot_ingests_with_its_joint_map(db, settings):
    run = ingest_file(
        db,
        settings,
        REALDATA / "serow_go1_cerberus2/go1.csv",
        joint_map=load_joint_map(GO1_MAP),
        site="lab",
    ).run
    assert run.format == "csv" and run.samples == 10148 and run.site == "lab"
    assert abs(run.duration_ns / 1e9 - 25.43) < 0.01
    assert len(run.signals_present) == 24  # positions + derived velocities
    assert len(run.signals_derived) == 12
    assert not any(s.endswith(".effort") for s in run.signals_present)
