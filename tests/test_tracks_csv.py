"""`prepare tracks` and GET /api/runs/{id}/tracks.csv: detection's foot tracks as data, the
ticks and values detection used."""

import csv
import io

import numpy as np
from helpers import local_client, token

from prepare.api import create_app
from prepare.cli import main
from prepare.detect import get_detection, score_arrays
from prepare.ingest import get_run, load_arrays
from prepare.robot import LEGS

HEADER = ["stamp_ns", *(f"{leg}_{k}" for leg in LEGS for k in ("stance", "speed")), "reference"]


def _rows(text: str) -> list[dict]:
    return list(csv.DictReader(io.StringIO(text)))


def test_the_tracks_are_the_ticks_and_speeds_detection_scored(
    labelled, tmp_path, capsys, monkeypatch
):
    settings, db = labelled
    monkeypatch.setenv("PREPARE_DATA_DIR", str(settings.data_dir))
    out = tmp_path / "tracks.csv"
    assert main(["tracks", "1", "-o", str(out)]) == 0
    assert "ticks ->" in capsys.readouterr().out
    text = out.read_text()
    assert text.splitlines()[0].split(",") == HEADER
    rows = _rows(text)
    run = get_run(db, 1)
    a = load_arrays(settings.data_dir, run)
    assert [int(r["stamp_ns"]) for r in rows] == np.asarray(a.tick_t_ns).tolist()
    assert {r["reference"] for r in rows} == {"odometry"}  # the fixture's log has its twist
    speed = np.array([[float(r[f"{leg}_speed"] or 0) for leg in LEGS] for r in rows])
    for r in rows:  # empty in swing, a number in stance
        assert all((r[f"{leg}_speed"] == "") == (r[f"{leg}_stance"] == "0") for leg in LEGS)
    signals, scores = score_arrays(a, "stance", run.model_clock_ns)
    floor = get_detection(db, 1).params["cue"]["noise_floor_mps"]
    expected = np.where(signals.valid, np.maximum(speed.max(axis=1) - floor, 0), 0)
    assert np.allclose(scores, expected, atol=1e-4)  # the CSV's 4 decimals
    assert (speed > 0.15).any()  # the ice log's slides are in it


def test_the_api_serves_the_same_csv(labelled, capsys, monkeypatch):
    settings, _db = labelled
    monkeypatch.setenv("PREPARE_DATA_DIR", str(settings.data_dir))
    assert main(["tracks", "1"]) == 0
    printed = capsys.readouterr().out
    client = local_client(
        create_app(settings), headers={"Authorization": f"Bearer {token(settings, 'annotator')}"}
    )
    r = client.get("/api/runs/1/tracks.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert "run-1-tracks.csv" in r.headers["content-disposition"]
    assert r.text == printed
    missing = client.get("/api/runs/99/tracks.csv")
    assert missing.status_code == 404 and "run 99" in missing.json()["error"]["message"]
