"""Training on a simulated walk labelled from its ground truth: honest CV, the registry."""

import dataclasses
import json

import numpy as np
import pytest

from prepare import models as registry
from prepare.errors import Conflict
from prepare.train import PRESETS, make_pipeline, train_model
from prepare.train._cv import fit_and_score

SMALL = {"hgb__max_iter": [60], "hgb__learning_rate": [0.1], "hgb__max_leaf_nodes": [31]}


@pytest.fixture(scope="module")
def trained(labelled_template, tmp_path_factory):
    """One fast-preset model trained and registered in its own copy of the labelled data."""
    import shutil

    from prepare.db import connect
    from prepare.settings import Settings

    s = Settings(data_dir=tmp_path_factory.mktemp("trained") / "data")
    shutil.copytree(labelled_template, s.data_dir)
    db = connect(s, migrate=True)
    stages = []
    result = train_model(
        db, s, preset="fast", grid=SMALL, progress=lambda f, stage: stages.append((f, stage))
    )
    model = registry.register(db, s, result, history_ms=3600, lookahead_ms=0)
    yield s, db, result, model, stages
    db.close()


@pytest.mark.slow
def test_the_fast_preset_learns_slips_and_reports_both_splits(trained):
    _, db, result, model, stages = trained
    m = result.metrics
    for split in ("stratified", "grouped"):
        for key in ("precision", "recall", "f", "pr_auc"):
            assert 0 <= m[split][key]["mean"] <= 1 and m[split][key]["std"] >= 0
        assert set(m[split]["confusion"]) == {"tp", "fp", "fn", "tn"}
    assert m["grouped"]["f"]["mean"] > 0.25  # it learned something real
    # a random split flatters: neighbouring windows share their history
    assert m["stratified"]["f"]["mean"] > m["grouped"]["f"]["mean"]
    assert m["selected_on"] == "grouped" and "ice hall" in m["per_site"]
    assert result.data["positive"] > 100 and result.data["label_snapshot"]
    # the template's labels are one span an item: long ones narrowed, and the card says so
    assert m["labels"]["span_gate_min_ms"] == 300 and m["labels"]["span_ticks_gated"] > 0
    assert model["metrics"]["labels"] == m["labels"]
    # events of 100 ms or more scored apart, the shorter ones left out (issue 44 item 3)
    long = m["events"]["long"]
    assert long["events"] + long["short_events_left_out"] == m["events"]["events"]
    assert model["metrics"]["events"]["long"]["f"] == long["f"]
    imp = m["importance"]
    assert len(imp["channels"]) == 36 + 4 + 16 and len(imp["values"][0]) == len(imp["lags"])
    assert {"fl_foot.slide_max", "hr_foot.friction_max"} <= set(imp["channels"])  # foot cues
    gains = [v for row in imp["values"] for v in row if v is not None]
    assert abs(sum(gains) - 1) < 1e-4 and max(gains) > 3 / len(gains)  # boosting's split gains
    assert type(result.model[-1]).__name__ == "HistGradientBoostingClassifier"
    assert "ablation" not in m and len(result.spec.columns) == 56 * len(imp["lags"])
    ev = m["events"]  # judged per event, at a chosen threshold
    assert ev["events"] > 5 and ev["minutes"] > 0.5 and 0 < ev["threshold"] < 1
    best = max(ev["curve"], key=lambda c: (c["f"], c["threshold"]))
    assert m["threshold"] == ev["threshold"] == best["threshold"]
    assert ev["f"] > 0.25 and ev["caught"] <= ev["events"]
    assert len(ev["per_fold"]) == 5 and sum(f["events"] for f in ev["per_fold"]) >= ev["events"]
    assert set(ev["per_site"]) == {"ice hall"} and ev["per_sample"]["f"] > 0
    assert sum(ev["lead_ms_histogram"]["counts"]) == ev["caught"]
    assert registry.list_models(db)[0]["summary"]["events"]["f"] == ev["f"]  # the models page
    labels = [s for _, s in stages]
    assert "grid search: candidate 1 of 1, fold 5 of 5" in labels
    assert any(s.startswith("stratified split: fold") for s in labels)
    assert [f for f, _ in stages] == sorted(f for f, _ in stages)


def test_oversampling_never_reaches_a_test_fold(trained):
    _, _, result, _, _ = trained
    rng = np.random.default_rng(0)
    X = rng.normal(size=(300, 5))
    y = (rng.random(300) < 0.1).astype(int)
    X[y == 1] += 1.5
    train, test = np.arange(0, 200), np.arange(200, 300)
    out = fit_and_score(
        make_pipeline(), {"forest__n_estimators": 10, "forest__max_depth": 3}, X, y, train, test
    )
    assert out["synthetic"] > 0 and len(out["p"]) == len(test)
    with pytest.raises(AssertionError, match="both the training and test"):
        fit_and_score(make_pipeline(), {}, X, y, np.arange(0, 250), test)


@pytest.mark.slow
def test_the_paper_preset_is_the_papers_configuration_and_runs(labelled):
    s, db = labelled
    paper = PRESETS["paper"]
    assert paper.grid == {
        "forest__n_estimators": [50, 100, 200, 500, 1000],
        "forest__max_depth": [5, 10, 15, 20, 25],
    }
    assert paper.select_on == "stratified" and paper.folds == 5 and not paper.kinematic
    pipe = make_pipeline()
    assert [n for n, _ in pipe.steps] == ["scale", "oversample", "forest"]
    assert type(pipe.named_steps["oversample"]).__mro__[1].__name__ == "SVMSMOTE"
    assert pipe.named_steps["forest"].criterion == "gini"
    # the 25-point grid takes hours on two cores: one point of it here, all else as the paper
    r = train_model(
        db, s, preset="paper", grid={"forest__n_estimators": [50], "forest__max_depth": [5]}
    )
    assert r.metrics["importance"]["lags"] == list(range(60))
    assert r.metrics["ablation"]["of"] == 2160


def test_onnx_probabilities_equal_scikit_learn(trained):
    import onnxruntime as ort

    s, _, result, model, _ = trained
    folder = registry.model_dir(s, model["version"])
    est, spec = registry.load_model(s, model)
    assert spec == result.spec
    sess = ort.InferenceSession(str(folder / "model.onnx"), providers=["CPUExecutionProvider"])
    assert [o.name for o in sess.get_outputs()] == ["label", "probabilities"]
    assert sess.get_inputs()[0].type == "tensor(float)"  # the float32 feature row
    rng = np.random.default_rng(3)
    X = rng.normal(size=(500, len(spec.columns))).astype(np.float32)
    onnx_p = sess.run(None, {"features": X})[1][:, 1]
    assert np.abs(onnx_p - est.predict_proba(X.astype(np.float64))[:, 1]).max() < 1e-5
    assert np.abs(onnx_p - result.model.predict_proba(X.astype(np.float64))[:, 1]).max() < 1e-5


def test_registry_records_promotes_rolls_back_and_exports(trained, tmp_path):
    s, db, result, first, _ = trained
    assert first["version"] == "m0001" and first["active"]
    card = json.loads((registry.model_dir(s, "m0001") / "card.json").read_text())
    assert card["spec"]["signals"][0] == "fl_hx.position"
    tau = result.metrics["threshold"]
    assert card["threshold"] == tau == card["metrics"]["events"]["threshold"]
    assert card["files"]["onnx"]["sha256"] == first["files"]["onnx"]["sha256"]
    for key in ("label_snapshot", "runs", "params", "code_version", "train_seconds"):
        assert first[key] not in (None, "", [])
    # no useless model becomes active by itself; none replaces a lead's choice
    weak = dataclasses.replace(
        result, metrics=result.metrics | {"events": result.metrics["events"] | {"f": 0.05}}
    )
    second = registry.register(db, s, weak, history_ms=3600, lookahead_ms=0)
    assert second["version"] == "m0002" and not second["active"]
    assert "event F in validation is 0.05, below the 0.20 a model needs" in second["candidate_why"]
    assert "PREPARE_" not in second["candidate_why"]  # words, not the setting's name
    assert registry.get_model(db, "active")["version"] == "m0001"
    assert registry.promote(db, "m0002")["active"]
    assert not registry.get_model(db, "m0001")["active"]
    third = registry.register(db, s, result, history_ms=3600, lookahead_ms=0)
    assert not third["active"] and "made active by a lead" in third["candidate_why"]
    assert registry.rollback(db)["version"] == "m0001"
    assert registry.get_model(db, "active")["version"] == "m0001"
    assert registry.get_model(db, "m0001")["activated_by"] == "lead"  # a rollback is a lead's
    paths = registry.export(db, s, "active", "skops", tmp_path / "out")
    assert sorted(p.name for p in paths) == ["card.json", "model.skops"]
    assert registry.sha256(paths[0]) == first["files"]["skops"]["sha256"]
    assert not list((s.data_dir / "models").glob("*.tmp"))


def test_items_get_p_slip_for_the_uncertainty_order(trained):
    s, db, _, model, _ = trained
    db.execute("DELETE FROM label_events WHERE id IN (SELECT id FROM label_events LIMIT 3)")
    n = registry.rank_items(db, s, model)
    assert n >= 1
    p = [r[0] for r in db.execute("SELECT p_slip FROM items WHERE p_slip IS NOT NULL")]
    assert len(p) == n and all(0 <= v <= 1 for v in p)


def test_too_few_labels_is_a_clear_conflict(labelled):
    s, db = labelled
    db.execute("DELETE FROM label_events WHERE verdict = 'slip'")
    with pytest.raises(Conflict, match="confirmed slip"):
        train_model(db, s, preset="fast", grid=SMALL)


def test_an_automatic_model_replaces_only_an_automatic_one_no_worse_on_the_same_labels(trained):
    from prepare.models import candidate_why

    _, _, result, _, _ = trained
    f = result.metrics["events"]["f"]
    auto = {
        "version": "m0009",
        "activated_by": "auto",
        "label_snapshot": result.data["label_snapshot"],
        "metrics": {"events": {"f": f + 0.01}},
    }
    assert candidate_why(None, result, 0.2) is None
    assert "it does worse than m0009" in candidate_why(auto, result, 0.2)
    assert candidate_why(auto | {"label_snapshot": "other labels"}, result, 0.2) is None
    assert candidate_why(auto | {"metrics": {"events": {"f": f}}}, result, 0.2) is None
    assert "by a lead" in candidate_why(auto | {"activated_by": "lead"}, result, 0.2)
    assert "to become active by itself" in candidate_why(None, result, f + 0.01)
