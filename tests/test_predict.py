"""The online predictor: the very features of training, safe mode, bad input, the outputs."""

import csv
import json
import subprocess
import sys
import time

import numpy as np
import pytest

from prepare import models
from prepare.features import embed
from prepare.ingest import get_run, load_arrays
from prepare.predict import PredictorError, SafeMode, SlipPredictor


@pytest.fixture
def exported(with_model, tmp_path):
    s, db = with_model
    models.export(db, s, "active", "onnx", tmp_path / "model")
    return s, db, tmp_path / "model"


def test_safe_mode_enters_extends_and_leaves():
    sm = SafeMode(threshold=0.5, safe_gait="amble", hold_ns=10)
    assert sm.update(0, 0.2) == [] and sm.mode == "normal"
    [e] = sm.update(1, 0.7)
    assert (e.mode, e.t_ns, sm.mode) == ("amble", 1, "amble") and "0.70 > 0.5" in e.cause
    assert sm.update(8, 0.9) == []  # a further slip extends to 18
    assert sm.update(12, 0.1) == [] and sm.mode == "amble"
    [e] = sm.update(18, 0.1)
    assert e.mode == "normal" and sm.mode == "normal" and "no slip predicted" in e.cause
    assert sm.update(19, None) == []
    with pytest.raises(PredictorError):
        SafeMode(safe_gait="sprint")


@pytest.mark.slow
def _rows_as_trained(spec, a):
    """Training's feature rows of a run, NaN where the predictor is not ready (the history
    incomplete or a value missing: the whole row)."""
    from prepare.features import history_intact
    from prepare.train import run_channels

    rows = embed(spec, run_channels(spec, a)[2])
    ready = history_intact(np.asarray(a.tick_valid), spec.history)
    rows[np.isnan(rows).any(axis=1) | ~ready] = np.nan
    return rows


def test_the_predictor_computes_the_training_features_and_probabilities(exported):
    s, db, folder = exported
    run = get_run(db, 1)
    a = load_arrays(s.data_dir, run.sha256)
    model = models.get_model(db, "active")
    est, spec = models.load_model(s, model)
    from prepare.calibration import from_card

    cal = from_card(model["metrics"])
    assert cal is not None and pred_card_calibration(folder) == model["metrics"]["calibration"]

    assert spec.foot_cues  # the default reads the pooled foot cues
    train_rows = _rows_as_trained(spec, a)
    ticks = np.asarray(a.tick_t_ns)
    pred = SlipPredictor.load(folder)
    t, x = np.asarray(a.raw_t_ns), np.asarray(a.raw_values)
    checked = 0
    for k in range(1200):
        out = pred.push(int(t[k]), x[k])
        j = np.searchsorted(ticks, t[k], side="right") - 1  # the newest tick so far
        row = pred.features()
        assert np.array_equal(row, train_rows[j], equal_nan=True), (k, j)
        if out.p_slip is not None:
            raw = est.predict_proba(train_rows[j : j + 1].astype(np.float64))[0, 1]
            # the card's calibration applied to ONNX's float32 vote share, which may differ
            # from scikit-learn's by 1e-5: the map is monotone, so p lies between its images
            lo, hi = cal(np.array([raw - 1e-5, raw + 1e-5]))
            assert lo - 1e-9 <= out.p_slip <= hi + 1e-9, (out.p_slip, lo, hi)
            checked += 1
        else:
            assert np.isnan(train_rows[j]).any()
    assert checked > 800


def pred_card_calibration(folder):
    return json.loads((folder / "card.json").read_text())["calibration"]


@pytest.mark.slow
def test_a_model_exported_with_a_double_input_still_predicts_the_same(exported, tmp_path):
    # before the scaler was folded into the thresholds, model.onnx was a forest that took
    # float64 rows and scaled them itself; robots may still carry such a file. A forest of
    # the active model's width, exported both ways, with the same card
    import shutil

    from skl2onnx import to_onnx as skl_to_onnx
    from skl2onnx.common.data_types import DoubleTensorType
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler

    from prepare.models._onnx import to_onnx

    s, db, folder = exported
    _, spec = models.load_model(s, models.get_model(db, "active"))
    n = len(spec.columns)
    a = load_arrays(s.data_dir, get_run(db, 1).sha256)
    from prepare.train import run_channels

    rows = embed(spec, run_channels(spec, a)[2])
    rows = rows[~np.isnan(rows).any(axis=1)][::5]
    y = (rows[:, 36 * 0] > np.median(rows[:, 0])).astype(int)  # any split will do
    forest = Pipeline(
        [
            ("scale", StandardScaler()),
            ("forest", RandomForestClassifier(n_estimators=20, max_depth=8, random_state=0)),
        ]
    ).fit(rows.astype(np.float64), y)
    new, old = tmp_path / "new", tmp_path / "old"
    for path in (new, old):
        shutil.copytree(folder, path)
        # the card's calibration is the active model's, not this forest's: its steep steps
        # would turn float32's rounding (1e-7) into 1e-5 of p_slip. The graphs are compared
        card = json.loads((path / "card.json").read_text())
        card.pop("calibration", None)
        (path / "card.json").write_text(json.dumps(card))
    (new / "model.onnx").write_bytes(to_onnx(forest, n))
    onx = skl_to_onnx(
        forest,
        initial_types=[("features", DoubleTensorType([None, n]))],
        options={id(forest.steps[-1][1]): {"zipmap": False}},
    )
    (old / "model.onnx").write_bytes(onx.SerializeToString())
    now, before = SlipPredictor.load(new), SlipPredictor.load(old)
    assert before.session.get_inputs()[0].type == "tensor(double)"
    t, x = np.asarray(a.raw_t_ns), np.asarray(a.raw_values)
    p = [
        (now.push(int(t[k]), x[k]).p_slip, before.push(int(t[k]), x[k]).p_slip) for k in range(900)
    ]
    ready = [(a, b) for a, b in p if a is not None]
    assert len(ready) > 500 and all(b is not None for _, b in ready)
    assert max(abs(a - b) for a, b in ready) < 1e-5 and len({a for a, _ in ready}) > 1


def test_bad_input_is_refused_or_not_ready(exported):
    _, _, folder = exported
    pred = SlipPredictor.load(folder)
    with pytest.raises(PredictorError, match="36 values"):
        pred.push(0, np.zeros(12))
    with pytest.raises(PredictorError, match="expects"):
        pred.check_names(pred.signals[::-1])
    pred.check_names(pred.signals)
    x = np.tile([0.0, 0.9, -1.6], 12)
    period = 20_000_000
    outs = [pred.push(k * period, x) for k in range(300)]
    assert outs[0].p_slip is None and outs[-1].p_slip is not None
    with pytest.raises(PredictorError, match="before the previous"):
        pred.push(100 * period, x)
    assert pred.push(299 * period, x).p_slip == outs[-1].p_slip  # a repeated stamp
    bad = x.copy()
    bad[5] = np.nan
    assert pred.push(300 * period, bad).p_slip is None  # NaN: dropped, not ready
    assert pred.push(301 * period, x).p_slip is not None and pred.dropped == 1
    after = [pred.push(301 * period + 600_000_000 + k * period, x).p_slip for k in range(250)]
    history_samples = pred.spec.history * pred.spec.clock_ns // period
    assert after[history_samples - 5] is None and after[-1] is not None  # a 0.6 s gap


def test_the_standalone_module_needs_only_numpy_and_onnxruntime(exported):
    _, _, folder = exported
    code = f"""
import sys, importlib.abc
BLOCKED = ("sklearn", "imblearn", "fastapi", "starlette", "sqlite_utils", "mujoco", "viser",
           "uvicorn", "mcap", "skops", "pandas", "scipy", "joblib", "pydantic")
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"blocked: {{name}}")
sys.meta_path.insert(0, Block())
import numpy as np
from prepare.predict.online import SlipPredictor
p = SlipPredictor.load({str(folder)!r})
for k in range(200):
    out = p.push(k * 20_000_000, np.tile([0.0, 0.9, -1.6], 12))
print(out.p_slip is not None, out.mode)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "normal"]


def test_card_geometry_puts_the_feet_where_mujoco_does(exported):
    import mujoco

    from prepare.features import leg_geometry
    from prepare.robot.kinematics import forward
    from prepare.robot.spot import load_spot

    _, _, folder = exported
    card = json.loads((folder / "card.json").read_text())
    from prepare.features import FeatureSpec

    geo = leg_geometry(FeatureSpec.from_dict(card["spec"]))
    spot = load_spot()
    data = mujoco.MjData(spot.model)
    q = np.tile([0.2, 0.7, -1.5], 4)
    data.qpos[3] = 1.0
    data.qpos[spot.qpos_adr] = q
    mujoco.mj_kinematics(spot.model, data)
    base = data.xpos[spot.base_body]
    assert np.allclose(forward(geo, q), data.geom_xpos[spot.foot_geom] - base, atol=1e-9)


@pytest.mark.slow
def test_prepare_predict_writes_csv_and_mcap_per_log(exported, tmp_path, capsys):
    from mcap.reader import make_reader

    from prepare import cli
    from prepare.simulate import simulate

    _, _, folder = exported
    log = simulate(minutes=0.5, seed=5, out_dir=tmp_path, jobs=1, stem="walk", terrain="ice")
    assert (
        cli.main(["predict", "--model", str(folder), str(log.mcap), "-o", str(tmp_path / "out")])
        == 0
    )
    rows = list(csv.DictReader((tmp_path / "out" / "walk.csv").open()))
    assert list(rows[0]) == ["stamp_ns", "p_slip", "mode"]
    assert rows[0]["p_slip"] == "" and rows[-1]["p_slip"] != ""
    assert {r["mode"] for r in rows} <= {"normal", "crawl"}
    with (tmp_path / "out" / "walk.mcap").open("rb") as f:
        n = sum(1 for _ in make_reader(f).iter_messages(topics=["/prepare/p_slip"]))
    assert n == len(rows) > 500
    assert (
        cli.main(["predict", "--model", str(tmp_path), str(log.mcap), "-o", str(tmp_path / "o2")])
        == 1
    )
    # against the simulator's ground truth (a log the model never saw)
    from prepare.detect import events
    from prepare.predict._replay import warning_report
    from prepare.simulate import load_truth

    truth = load_truth(log.truth)
    slips = [(a, b + 1) for a, b in events(truth["stamp_ns"], truth["slip"])]
    res = {
        "p": np.array([float(r["p_slip"]) if r["p_slip"] else np.nan for r in rows]),
        "mode": np.array([r["mode"] for r in rows], dtype=object),
        "events": [],
    }
    rep = warning_report(np.array([int(r["stamp_ns"]) for r in rows]), res, slips, 0.5)
    print(
        f"true slips: {rep['slips']}; preceded by safe mode {rep['slips_preceded_by_safe_mode']},"
        f" in safe mode by their end {rep['slips_in_safe_mode_by_their_end']}; safe time "
        f"{rep['safe_time_share']:.0%}"
    )
    assert rep["slips"] > 0 and rep["slips_in_safe_mode_by_their_end"] > 0
    # the same truth as a labels export: event metrics, at the card's threshold or a flag's
    labels = tmp_path / "labels.csv"
    labels.write_text(
        "run_id,start_ns,end_ns,verdict,onset_ns,offset_ns\n"
        + "".join(f"1,{a},{b},slip,{a},{b}\n" for a, b in slips)
        + f"1,{slips[0][0]},{slips[0][1]},"
        "no_slip,,\n"
    )
    card = json.loads((folder / "card.json").read_text())
    capsys.readouterr()
    for flag, tau in (([], card["threshold"]), (["--threshold", "0.5"], 0.5)):
        assert (
            cli.main(
                [
                    "predict",
                    "--model",
                    str(folder),
                    str(log.mcap),
                    "-o",
                    str(tmp_path / "o3"),
                    "--labels",
                    str(labels),
                    "--json",
                    *flag,
                ]
            )
            == 0
        )
        report = json.loads(capsys.readouterr().out)[0]
        ev = report["events"]
        assert report["threshold"] == tau == ev["threshold"]
        assert ev["labelled_slips"] == len(slips) and 0 < ev["events"] <= len(slips)
        assert 0 < ev["caught"] <= ev["events"] and ev["false_alarms"] <= ev["alarms"]
        print(
            f"threshold {tau}: event P {ev['precision']:.2f} R {ev['recall']:.2f}", file=sys.stderr
        )
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert (
        cli.main(
            [
                "predict",
                "--model",
                str(folder),
                str(log.mcap),
                "-o",
                str(tmp_path / "o4"),
                "--labels",
                str(bad),
            ]
        )
        != 0
    )


def _wait(db, job):
    from prepare import jobs

    for _ in range(600):
        j = jobs.get_job(db, job)
        if j["status"] in jobs.TERMINAL:
            return j
        time.sleep(0.1)
    raise AssertionError(j)


@pytest.mark.slow
def test_deployment_replay_risk_map_and_live_stream(with_model, client, worker):
    s, db = with_model
    r = client.post("/api/runs/1/deployment", json={})
    assert r.status_code == 202
    done = _wait(db, r.json()["job"]["id"])
    assert done["status"] == "done", done
    dep = client.get("/api/runs/1/deployment").json()
    assert dep["model"] == "m0001" and dep["slips"] > 5
    share = dep["slips_preceded_by_safe_mode"] / dep["slips"]
    print(
        f"slips preceded by safe mode: {share:.0%}; caught by their end: "
        f"{dep['slips_in_safe_mode_by_their_end']}/{dep['slips']}; safe time share "
        f"{dep['safe_time_share']:.0%}"
    )
    assert dep["slips_in_safe_mode_by_their_end"] >= dep["slips_preceded_by_safe_mode"]
    assert 0 < dep["safe_time_share"] <= 1 and len(dep["timeline"]["t_ns"]) > 100
    png = client.get("/api/runs/1/risk-map")
    assert png.headers["content-type"] == "image/png" and png.content[:4] == b"\x89PNG"
    grid = client.get("/api/runs/1/risk-map?format=json").json()
    assert grid["cell_m"] == 0.5 and sum(map(sum, grid["slips"])) > 0
    assert client.get("/api/sites/ice hall/risk-map").status_code == 200
    assert client.get("/api/sites/nowhere/risk-map").status_code == 404
    assert client.get("/api/runs/2/deployment").status_code == 404
    x = np.tile([0.0, 0.9, -1.6], 12).tolist()
    with client.websocket_connect("ws://127.0.0.1:8000/api/predict/stream") as ws:
        hello = ws.receive_json()
        assert hello["model"] == "m0001" and len(hello["signals"]) == 36
        ws.send_text(json.dumps({"signals": hello["signals"]}))
        assert ws.receive_json() == {"signals": "ok"}
        ws.send_text(json.dumps([{"t_ns": k * 20_000_000, "values": x} for k in range(250)]))
        answers = ws.receive_json()
        assert answers[0]["p_slip"] is None and answers[-1]["p_slip"] is not None
        ws.send_text(json.dumps({"t_ns": 0, "values": x}))
        assert "before the previous" in ws.receive_json()["error"]["message"]


@pytest.mark.slow
def test_a_model_of_cue_version_2_predicts_from_the_features_it_trained_on(labelled, tmp_path):
    """A model of the cues before the default (version 2: no friction use) end to end:
    trained through the preset field, exported, and the live predictor's rows equal
    training's, with none of version 3's columns."""
    from prepare.train import train_model

    s, db = labelled
    grid = {"hgb__max_iter": [30], "hgb__learning_rate": [0.1], "hgb__max_leaf_nodes": [15]}
    r = train_model(db, s, preset="fast", grid=grid, variant={"cue_version": 2})
    names = r.spec.channel_names()
    assert r.spec.cue_version == 2 and "hr_foot.slide_max" in names
    assert not any("friction" in n for n in names)
    version = models.register(db, s, r, history_ms=3600, lookahead_ms=0)
    models.export(db, s, version["version"], "onnx", tmp_path / "m")
    a = load_arrays(s.data_dir, get_run(db, 1).sha256)
    rows = _rows_as_trained(r.spec, a)
    slide = [k for k, n in enumerate(r.spec.column_names()) if "slide_max" in n]
    assert np.nanmax(rows[:, slide]) > 0.05  # the cue columns carry the cue
    pred, ticks = SlipPredictor.load(tmp_path / "m"), np.asarray(a.tick_t_ns)
    t, x = np.asarray(a.raw_t_ns), np.asarray(a.raw_values)
    for k in range(600):
        pred.push(int(t[k]), x[k])
        j = np.searchsorted(ticks, t[k], side="right") - 1
        assert np.array_equal(pred.features(), rows[j], equal_nan=True), (k, j)
