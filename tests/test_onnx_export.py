"""The exported ONNX forest takes scikit-learn's branches exactly, on float32 rows."""

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st
from sklearn.ensemble import RandomForestClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from prepare.models import _onnx
from prepare.models._onnx import fold_thresholds, mirror_threshold, to_onnx

F32 = st.floats(width=32, allow_nan=False, allow_infinity=False)


@pytest.mark.slow
@hsettings(max_examples=300, deadline=None)
@given(thr=st.floats(-1e6, 1e6), mean=st.floats(-1e4, 1e4), scale=st.floats(1e-6, 1e6), probe=F32)
def test_the_folded_threshold_is_the_exact_border(thr, mean, scale, probe):
    [t] = fold_thresholds(np.array([thr]), np.array([mean]), np.array([scale]))
    decide = lambda x: _onnx._decide(np.array([x], np.float32), mean, scale, thr)[0]
    assert decide(t) and not decide(np.nextafter(t, np.float32(np.inf)))
    assert decide(probe) == (np.float32(probe) <= t)  # any float32: the same answer


@hsettings(max_examples=300, deadline=None)
@given(t=F32 | st.just(-np.inf), x=F32 | st.sampled_from([np.inf, -np.inf, 0.0, -0.0]))
def test_the_mirrored_split_is_true_exactly_when_x_goes_right(t, x):
    [m] = mirror_threshold(np.array([t], np.float32))
    x = np.float32(x)
    assert bool(-x <= m) == bool(x > np.float32(t))


def _data():
    rng = np.random.default_rng(5)
    # features on very different scales and offsets: one scaled ulp spans many raw ones
    X = rng.normal(size=(600, 8)) * np.logspace(-3, 3, 8) + np.linspace(-50, 50, 8)
    X = X.astype(np.float32)
    z = (X - X.mean(axis=0)) / X.std(axis=0)
    return X, (z[:, 0] + z[:, 5] + z[:, 7] + rng.normal(size=600) > 0).astype(int)


@pytest.fixture(scope="module", params=["scaled", "scaled without mean", "bare forest"])
def forest(request):
    X, y = _data()
    rf = RandomForestClassifier(n_estimators=30, random_state=0)
    scaler = {
        "scaled": StandardScaler(),
        "scaled without mean": StandardScaler(with_mean=False),
        "bare forest": None,
    }[request.param]
    model = rf if scaler is None else Pipeline([("scale", scaler), ("forest", rf)])
    return model.fit(X.astype(np.float64), y)


def _borderline_rows(onx: bytes, n: int = 3000) -> np.ndarray:
    """Rows whose features sit on a split's folded threshold or one float32 above it."""
    [node] = [
        x for x in onnx.load_from_string(onx).graph.node if x.op_type == "TreeEnsembleClassifier"
    ]
    a = {x.name: x for x in node.attribute}
    values = np.array(a["nodes_values"].floats, np.float32)
    feats = np.array(a["nodes_featureids"].ints)
    mirrored = feats >= 8  # -x <= t' on the negated copy: x's border is -t'
    feats[mirrored] -= 8
    values[mirrored] = -np.nextafter(values[mirrored], np.float32(np.inf))
    branch = np.flatnonzero([m != b"LEAF" for m in a["nodes_modes"].strings])
    rng = np.random.default_rng(9)
    rows = np.tile(_data()[0].mean(axis=0), (n, 1))
    for r in rows:
        k = rng.choice(branch, 8)
        up = rng.random(8) < 0.5
        r[feats[k]] = np.where(up, np.nextafter(values[k], np.float32(np.inf)), values[k])
    return rows


@pytest.mark.slow
def test_onnx_equals_scikit_learn_on_borderline_rows(forest, monkeypatch):
    onx = to_onnx(forest, 8)
    sess = ort.InferenceSession(onx, providers=["CPUExecutionProvider"])
    assert [n.op_type for n in onnx.load_from_string(onx).graph.node] == [
        "Neg",
        "Concat",
        "TreeEnsembleClassifier",
    ]  # no Sub/Div: folded away
    rows = _borderline_rows(onx)
    assert len(np.unique(rows)) > 1000  # many different splits hit
    want = forest.predict_proba(rows.astype(np.float64))[:, 1]
    got = sess.run(None, {"features": rows})[1][:, 1]
    assert np.abs(got - want).max() < 1e-6
    # the same rows catch thresholds merely rounded onto the raw scale
    monkeypatch.setattr(
        _onnx, "fold_thresholds", lambda thr, m, s: (thr * s + m).astype(np.float32)
    )
    rounded = ort.InferenceSession(to_onnx(forest, 8), providers=["CPUExecutionProvider"])
    off = np.abs(rounded.run(None, {"features": rows})[1][:, 1] - want)
    assert (off > 1e-3).any()


def test_only_a_scaler_may_come_before_the_forest():
    from sklearn.preprocessing import MinMaxScaler

    X, y = _data()
    pipe = Pipeline(
        [
            ("scale", MinMaxScaler()),
            ("forest", RandomForestClassifier(n_estimators=2, random_state=0)),
        ]
    ).fit(X, y)
    with pytest.raises(ValueError, match="MinMaxScaler"):
        to_onnx(pipe, 8)


def test_each_splits_busier_child_is_the_one_laid_out_next(forest):
    """onnxruntime stores a split's false child right after it: that must be the child more
    training samples reached (so a typical row reads its path in order)."""
    onx = to_onnx(forest, 8)
    [node] = [
        x for x in onnx.load_from_string(onx).graph.node if x.op_type == "TreeEnsembleClassifier"
    ]
    a = {x.name: np.array(x.ints) for x in node.attribute if x.ints}
    rf = forest[-1] if hasattr(forest, "steps") else forest
    mirrored = 0
    for k, est in enumerate(rf.estimators_):
        t, here = est.tree_, (a["nodes_treeids"] == k) & (a["nodes_truenodeids"] > 0)
        busy = t.weighted_n_node_samples
        assert (busy[a["nodes_falsenodeids"][here]] >= busy[a["nodes_truenodeids"][here]]).all()
        mirrored += (a["nodes_featureids"][here] >= 8).sum()
    assert mirrored > 0


@pytest.mark.slow
def test_boosting_onnx_equals_scikit_learn_on_its_thresholds(monkeypatch):
    from sklearn.ensemble import HistGradientBoostingClassifier

    X, y = _data()
    hgb = Pipeline([("hgb", HistGradientBoostingClassifier(max_iter=40, random_state=0))])
    hgb.fit(X.astype(np.float64), y)
    onx = to_onnx(hgb, 8)
    [tree] = hgb[-1]._predictors[0]
    branch = tree.nodes[~tree.nodes["is_leaf"].astype(bool)]
    rng = np.random.default_rng(3)
    rows = np.tile(X.mean(axis=0), (3000, 1))
    thr = np.concatenate(
        [
            p[0].nodes["num_threshold"][~p[0].nodes["is_leaf"].astype(bool)]
            for p in hgb[-1]._predictors
        ]
    )
    feat = np.concatenate(
        [
            p[0].nodes["feature_idx"][~p[0].nodes["is_leaf"].astype(bool)]
            for p in hgb[-1]._predictors
        ]
    )
    for r in rows:  # each feature on a threshold's float32 neighbours
        k = rng.choice(len(thr), 8)
        v = np.float32(thr[k])
        r[feat[k]] = np.where(rng.random(8) < 0.5, v, np.nextafter(v, np.float32(-np.inf)))
    assert len(branch) and len(np.unique(rows)) > 500
    want = hgb.predict_proba(rows.astype(np.float64))[:, 1]
    sess = ort.InferenceSession(onx, providers=["CPUExecutionProvider"])
    assert [o.name for o in sess.get_outputs()] == ["label", "probabilities"]
    assert np.abs(sess.run(None, {"features": rows})[1][:, 1] - want).max() < 1e-5
    # rounding the thresholds to the nearest float32 instead flips some of these rows
    monkeypatch.setattr(_onnx, "round_down", np.float32)
    near = ort.InferenceSession(to_onnx(hgb, 8), providers=["CPUExecutionProvider"])
    assert (np.abs(near.run(None, {"features": rows})[1][:, 1] - want) > 1e-3).any()
