"""The deployable model as ONNX: the forest alone, on the float32 feature row.

The pipeline is scale -> forest, and the scaler is there only for SVMSMOTE's distances: a
tree compares one scaled feature with a threshold, and scaling is monotonic, so every
comparison can be moved back onto the unscaled feature. scikit-learn decides a split as
``float32((float64(x) - mean) / scale) <= threshold`` (the scaler in float64, the tree casts
to float32 and compares against a float64 threshold). That is a non-decreasing function of
``x``, so for each split there is one largest float32 ``t`` with the same answer for every
float32 ``x``: ``x <= t``. :func:`fold_thresholds` finds it, so the ONNX forest takes the very
branches scikit-learn takes, with no Sub/Div nodes and no float64 copy of the row on the
robot (and none of the flips that rounding a float64 threshold to float32 would cause).

onnxruntime lays each tree out depth first with a split's "false" child right after it, so a
row that keeps going the false way reads the tree in order from memory. :func:`_hot_path_next`
makes the child that more training samples reached the false one: a split whose left child is
the busier becomes a split on the negated feature, ``-x <= t'`` with ``t'`` the float32 just
below ``-t`` (true exactly when ``x > t``, so it goes right), its children swapped. The graph
negates the row once (Neg, Concat) to feed it. The branches taken are unchanged; a row now
touches fewer cache lines, which is what a prediction costs when the forest is cold in cache.
"""

from __future__ import annotations

import contextlib
import threading

import numpy as np

ONNX_INPUT = "features"


def _decide(x32: np.ndarray, mean: np.ndarray, scale: np.ndarray, thr: np.ndarray) -> np.ndarray:
    """scikit-learn's split decision on float32 values ``x32`` (the pipeline fed float64)."""
    # float32 against a float64 threshold compares in float64, as the tree's Cython does
    # (a Python float threshold would make numpy compare in float32)
    with np.errstate(over="ignore"):  # a huge x / a tiny scale: inf
        z = ((np.asarray(x32, np.float32).astype(np.float64) - mean) / scale).astype(np.float32)
    return z <= np.asarray(thr, np.float64)


def fold_thresholds(thr: np.ndarray, mean: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(K,) float32: for split k, the largest float32 ``t`` such that, for every float32 x,
    ``x <= t`` exactly when scikit-learn sends x left (``thr`` float64 on the scaled
    feature, ``mean`` and ``scale`` the scaler's for that feature, ``scale > 0``)."""
    thr, mean, scale = (np.asarray(a, np.float64) for a in (thr, mean, scale))
    # bisect over the float32 values in order (as integers); one scaled ulp can span many
    # unscaled ones, so stepping an ulp at a time from thr * scale + mean may take thousands
    lo = np.full(thr.shape, _key(np.float32(-np.inf)) - 1)  # "goes left" sentinel
    hi = np.full(thr.shape, _key(np.float32(np.inf)) + 1)  # "goes right" sentinel
    while (hi - lo > 1).any():
        mid = (lo + hi) // 2
        left = _decide(_value(mid), mean, scale, thr)
        left |= hi - lo <= 1  # settled (mid is lo): keep lo
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
    return _value(np.maximum(lo, _key(np.float32(-np.inf))))


def _key(x) -> np.ndarray:
    """float32 -> int64 in the same order (-0.0 and 0.0 both 0)."""
    b = np.asarray(x, np.float32).view(np.int32).astype(np.int64)
    return np.where(b >= 0, b, -(b & 0x7FFFFFFF))


def _value(k: np.ndarray) -> np.ndarray:
    k = np.asarray(k, np.int64)
    b = np.where(k >= 0, k, (-k) | 0x80000000).astype(np.uint32)
    return b.view(np.float32)


def to_onnx(model, n_features: int) -> bytes:
    """A fitted scale -> forest pipeline (or a bare forest) as ONNX: input ``features``
    (N, n_features) float32, outputs ``label`` (N,) and ``probabilities`` (N, 2)."""
    # here, not at the top: keeps skl2onnx out of start-up
    from skl2onnx import to_onnx as convert
    from skl2onnx.common.data_types import FloatTensorType
    from sklearn.preprocessing import StandardScaler

    steps = [est for _, est in model.steps] if hasattr(model, "steps") else [model]
    if type(steps[-1]).__name__ == "HistGradientBoostingClassifier":
        if len(steps) != 1:
            raise ValueError("expected histogram gradient boosting alone (it needs no scaler)")
        return _boosting(steps[0], n_features)
    forest, scaler = steps[-1], steps[0] if len(steps) == 2 else None
    if len(steps) > 2 or (scaler is not None and not isinstance(scaler, StandardScaler)):
        raise ValueError(
            f"expected a forest or StandardScaler -> forest, got "
            f"{[type(e).__name__ for e in steps]}"
        )
    onx = convert(
        forest,
        initial_types=[(ONNX_INPUT, FloatTensorType([None, n_features]))],
        options={id(forest): {"zipmap": False}},
        target_opset={"": 17, "ai.onnx.ml": 3},
    )
    [node] = [n for n in onx.graph.node if n.op_type == "TreeEnsembleClassifier"]
    nodes = _NodeArrays(node, forest)
    _fold(nodes, n_features, scaler)
    _hot_path_next(nodes, n_features)
    nodes.write()
    _feed_negated(onx.graph)
    return onx.SerializeToString()


class _NodeArrays:
    """The TreeEnsembleClassifier's per-node attributes as numpy arrays (read once, changed
    in place, written back by :meth:`write`), beside each node's scikit-learn tree."""

    INTS = ("nodes_featureids", "nodes_truenodeids", "nodes_falsenodeids")

    def __init__(self, node, forest) -> None:
        self.attrs = {a.name: a for a in node.attribute}
        if any(m not in (b"LEAF", b"BRANCH_LEQ") for m in self.attrs["nodes_modes"].strings):
            raise ValueError("expected a forest of x <= t splits (BRANCH_LEQ) from skl2onnx")
        self.branch = np.array([m != b"LEAF" for m in self.attrs["nodes_modes"].strings])
        self.trees = np.array(self.attrs["nodes_treeids"].ints)
        self.ids = np.array(self.attrs["nodes_nodeids"].ints)  # skl2onnx keeps sklearn's
        self.feature, self.true, self.false = (np.array(self.attrs[n].ints) for n in self.INTS)
        self.values = np.array(self.attrs["nodes_values"].floats, np.float32)
        self.forest = forest

    def per_tree(self):
        """(node positions, scikit-learn tree) for each tree."""
        for k, est in enumerate(self.forest.estimators_):
            yield np.flatnonzero(self.trees == k), est.tree_

    def write(self) -> None:
        for name, new in zip(self.INTS, (self.feature, self.true, self.false)):
            del self.attrs[name].ints[:]
            self.attrs[name].ints.extend(new.tolist())
        del self.attrs["nodes_values"].floats[:]
        self.attrs["nodes_values"].floats.extend(self.values.tolist())


def _fold(nodes: _NodeArrays, n_features: int, scaler) -> None:
    """The scaler into the split thresholds (see the module docstring)."""
    thr = np.zeros(len(nodes.ids))
    for here, tree in nodes.per_tree():
        thr[here] = tree.threshold[nodes.ids[here]]
    mean, scale = np.zeros(n_features), np.ones(n_features)
    if scaler is not None and scaler.with_mean:
        mean = scaler.mean_
    if scaler is not None and scaler.with_std:
        scale = scaler.scale_
    f = nodes.feature[nodes.branch]
    nodes.values[nodes.branch] = fold_thresholds(thr[nodes.branch], mean[f], scale[f])


def mirror_threshold(t: np.ndarray) -> np.ndarray:
    """(K,) float32 ``t'`` with ``-x <= t'`` exactly when ``x > t``, for every non-NaN float32
    ``x`` (``t`` finite or -inf)."""
    return np.nextafter(-np.asarray(t, np.float32), np.float32(-np.inf))


def _hot_path_next(nodes: _NodeArrays, n_features: int) -> None:
    """Make each split's busier child (by weighted training samples) its false child."""
    flip = np.zeros(len(nodes.ids), bool)
    for here, tree in nodes.per_tree():
        inner = here[nodes.branch[here]]
        left, right = tree.children_left[nodes.ids[inner]], tree.children_right[nodes.ids[inner]]
        flip[inner] = tree.weighted_n_node_samples[left] > tree.weighted_n_node_samples[right]
    flip &= nodes.values < np.inf  # x <= inf holds for all x: nothing goes right
    nodes.values[flip] = mirror_threshold(nodes.values[flip])
    nodes.feature[flip] += n_features
    nodes.true[flip], nodes.false[flip] = nodes.false[flip], nodes.true[flip]


def _feed_negated(graph) -> None:
    """The forest reads (row, -row): feature j and, negated, feature n_features + j."""
    # here, not at the top: keeps onnx out of start-up
    from onnx import helper

    both = "features_and_negated"
    for n in graph.node:
        n.input[:] = [both if i == ONNX_INPUT else i for i in n.input]
    head = [
        helper.make_node("Neg", [ONNX_INPUT], ["negated"], name="negate"),
        helper.make_node("Concat", [ONNX_INPUT, "negated"], [both], axis=1, name="mirror"),
    ]
    nodes = head + list(graph.node)
    del graph.node[:]
    graph.node.extend(nodes)


def _boosting(model, n_features: int) -> bytes:
    """Histogram gradient boosting as ONNX. It splits on ``float64(x) <= threshold`` with a
    float64 threshold (a midpoint between two training values, which float32 rounding can
    put on either side of the upper one); the largest float32 at or below the threshold
    gives the very same answer for every float32 ``x``."""
    # here, not at the top: keeps skl2onnx out of start-up
    from skl2onnx import to_onnx as convert
    from skl2onnx.common.data_types import FloatTensorType

    with _int_missing_flags():
        onx = convert(
            model,
            initial_types=[(ONNX_INPUT, FloatTensorType([None, n_features]))],
            options={id(model): {"zipmap": False}},
            target_opset={"": 17, "ai.onnx.ml": 3},
        )
    [node] = [n for n in onx.graph.node if n.op_type == "TreeEnsembleClassifier"]
    attrs = {a.name: a for a in node.attribute}
    trees, ids = attrs["nodes_treeids"].ints, attrs["nodes_nodeids"].ints
    modes = attrs["nodes_modes"].strings
    values = np.array(attrs["nodes_values"].floats, np.float32)
    from prepare.train import boosting_trees  # scikit-learn and imblearn: not at start-up

    fitted = boosting_trees(model)
    for k, mode in enumerate(modes):
        if mode == b"BRANCH_LEQ":
            tree = fitted[trees[k]]
            values[k] = round_down(tree.nodes[ids[k]]["num_threshold"])
        elif mode != b"LEAF":
            raise ValueError(f"unexpected split mode {mode!r} from skl2onnx")
    del attrs["nodes_values"].floats[:]
    attrs["nodes_values"].floats.extend(values.tolist())
    return onx.SerializeToString()


_PATCH = threading.Lock()


@contextlib.contextmanager
def _int_missing_flags():
    """skl2onnx 1.20 gives boosting's leaves a Python ``False`` missing-value flag, which
    protobuf's int list refuses ("Expected an int, got a boolean"); pass it as an int."""
    # here, not at the top: keeps skl2onnx out of start-up
    import skl2onnx.common.tree_ensemble as te

    with _PATCH:
        original = te.add_node

        def add_node(*args, nodes_missing_value_tracks_true=0, **kwargs):
            return original(
                *args,
                nodes_missing_value_tracks_true=int(nodes_missing_value_tracks_true),
                **kwargs,
            )

        te.add_node = add_node
        try:
            yield
        finally:
            te.add_node = original


def round_down(t: float) -> np.float32:
    """The largest float32 at or below the float64 ``t``."""
    v = np.float32(t)
    return np.nextafter(v, np.float32(-np.inf)) if np.float64(v) > t else v
