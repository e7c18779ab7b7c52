"""The `prepare` command: thin, JSON on request, one-line errors and no tracebacks."""

import json
import os
import subprocess
import sys

import pytest
from helpers import REALDATA

from prepare.cli import main


@pytest.fixture(autouse=True)
def _data_dir(settings, monkeypatch):
    monkeypatch.setenv("PREPARE_DATA_DIR", str(settings.data_dir))


def test_ingest_json(make_mcap, capsys):
    assert main(["ingest", str(make_mcap(120)), "--site", "wells", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"run_id", "samples", "duration_s", "signals"}
    assert out["samples"] == 120 and len(out["signals"]) == 36
    assert out["duration_s"] == pytest.approx(119 * 0.02)


def test_ingest_several_files_and_list(make_mcap, capsys):
    assert main(["ingest", str(make_mcap(50, seed=1)), str(make_mcap(60, seed=2))]) == 0
    assert "ingested as run 1" in capsys.readouterr().out
    assert main(["runs", "--json"]) == 0
    assert [r["samples"] for r in json.loads(capsys.readouterr().out)] == [50, 60]


def test_errors_are_one_line_on_stderr(capsys):
    assert main(["ingest", str(REALDATA / "mcap/rosbag2/talker/talker.mcap")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: no joint-state channel") and err.count("\n") == 1


def test_missing_file(capsys, tmp_path):
    assert main(["ingest", str(tmp_path / "nope.mcap")]) == 1
    assert "nope.mcap: no such file" in capsys.readouterr().err


def test_bad_joint_map_exits_1_naming_it(capsys, tmp_path, make_mcap):
    bad = tmp_path / "map.json"
    bad.write_text("{")
    assert main(["ingest", str(make_mcap(10)), "--joint-map", str(bad)]) == 1
    assert "cannot read it as JSON" in capsys.readouterr().err


def test_bad_setting_is_reported_without_traceback(monkeypatch, make_mcap):
    env = {**os.environ, "PREPARE_PORT": "x"}
    proc = subprocess.run(
        [sys.executable, "-m", "prepare", "runs"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1
    assert proc.stderr.strip() == "error: PREPARE_PORT='x' is not a valid int"


@pytest.mark.slow
def test_detect_windows_labels_and_stats(make_mcap, capsys, tmp_path):
    assert main(["ingest", str(make_mcap(1500)), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["detection"]["items"] >= 1
    assert main(["detect", "1", "--detector", "paper", "--contamination", "0.02", "--json"]) == 0
    det = json.loads(capsys.readouterr().out)
    assert det["detector"] == "paper" and 0 <= det["effort_reduction"] <= 1
    assert main(["windows", "1", "--json"]) == 0
    windows = json.loads(capsys.readouterr().out)
    assert windows and set(windows[0]) == {"start_ns", "end_ns", "score"}
    assert main(["runs", "--json"]) == 0
    (run,) = json.loads(capsys.readouterr().out)
    assert all(run["start_ns"] <= w["start_ns"] < w["end_ns"] <= run["end_ns"] for w in windows)
    csv = tmp_path / "l.csv"
    csv.write_text(
        f"run_id,start_ns,end_ns,verdict\n1,{windows[0]['start_ns']},{windows[0]['end_ns']},slip\n"
    )
    assert main(["labels", "import", str(csv)]) == 0
    assert "1 of 1 rows imported" in capsys.readouterr().out
    assert main(["labels", "export", "--format", "mcap", "-o", str(tmp_path / "s.mcap")]) == 0
    assert "wrote 1 records" in capsys.readouterr().out
    assert main(["stats", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["overall"]["confirmed_slips"] == 1
    assert main(["detect", "1", "--detector", "nope"]) == 1
    assert "unknown detector 'nope'" in capsys.readouterr().err
