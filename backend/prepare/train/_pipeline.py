"""The slip model: presets, the time-delay embedding as a transformer, the imblearn Pipeline.

The Pipeline is scaling -> SVM-borderline SMOTE -> random forest. Being an imblearn
Pipeline, the oversampler runs in ``fit`` only, so inside cross-validation it sees
training folds only; :class:`FoldOversampler` records what it saw so that the CV code can
assert it. The embedding learns nothing, so it is applied per run before the split.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from imblearn.over_sampling import SVMSMOTE
from imblearn.pipeline import Pipeline
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.ensemble import HistGradientBoostingClassifier, RandomForestClassifier
from sklearn.pipeline import Pipeline as SkPipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.utils.validation import check_is_fitted, check_X_y

from prepare.errors import BadRequest
from prepare.features import FeatureSpec, channels, embed, log_lags
from prepare.footcue import CUE_VERSION
from prepare.robot import SIGNALS
from prepare.robot.joints import DEFAULT_ROBOT
from prepare.robot.kinematics import LegGeometry


@dataclasses.dataclass(frozen=True)
class Preset:
    """How a model is trained. Grid values as in scikit-learn's ``param_grid``."""

    name: str
    grid: dict[str, list]
    select_on: str  # the split whose mean F picks the grid candidate
    lag_count: int | None  # None: every lag of the history (the paper's full embedding)
    kinematic: bool
    max_rows: int  # the row budget; with rows_per_minute, its floor
    folds: int = 5
    ablate: bool = True
    svm_rows: int | None = None  # fit SVMSMOTE's SVM on at most this many rows (None: all)
    foot_cues: bool = False  # the pooled stance-foot cues (prepare.footcue)
    cue_version: int = CUE_VERSION  # which of them (3 adds each foot's friction use)
    model: str = "rf_smote"  # the model family: one of FAMILIES
    # the budget grows with the labelled minutes: max(max_rows, rows_per_minute x minutes);
    # 0: a fixed budget (the paper's: SVMSMOTE on uncapped rows would take hours)
    rows_per_minute: int = 0
    # long slip spans narrowed to where detection's speed cue slid (prepare.train._gate)
    span_gate: bool = False


PRESETS = {
    # Section IV-C of the paper: the full 3.6 s embedding of the 36 signals, SVMSMOTE, a
    # Gini forest, the 5 x 5 grid and 5-fold stratified CV.
    "paper": Preset(
        "paper",
        {
            "forest__n_estimators": [50, 100, 200, 500, 1000],
            "forest__max_depth": [5, 10, 15, 20, 25],
        },
        select_on="stratified",
        lag_count=None,
        kinematic=False,
        max_rows=20_000,
    ),
    # Interactive retraining: log-spaced lags (dense near now, where the paper found the
    # importance) of the 36 signals, each foot's departure speed from forward kinematics and
    # the pooled stance-foot cues; histogram gradient boosting, one grid point, grouped
    # selection. bench/train.py chose the family: of the paper's forest with SVMSMOTE, the
    # same forest with class weights and boosting, on the same rows and folds, boosting had
    # the best grouped out-of-fold event F (0.61 against 0.54 and 0.56).
    "fast": Preset(
        "fast",
        {"hgb__max_iter": [150], "hgb__learning_rate": [0.1], "hgb__max_leaf_nodes": [31]},
        select_on="grouped",
        lag_count=12,
        kinematic=True,
        max_rows=6_000,
        foot_cues=True,
        model="hgb",
        ablate=False,
        # the budget grows with the labels, and half the iterations at twice the rate pay
        # for four times the rows: on 222 labelled minutes (bench/train.py's training logs)
        # grouped out-of-fold event F 0.753 in 278 s, against 0.741 at 200 rows a minute
        # (164 s) and 0.692 with 300 iterations at 0.05 and 100 rows a minute (162 s)
        rows_per_minute=400,
        # an annotator's one span over an item's slips taught its stance as slip: trained
        # on every other training log of bench/train.py and scored on the rest by their
        # truth, event F 0.62 against 0.57 with such labels, 0.65 against 0.64 with one
        # span a slip, 0.68 against 0.67 with the truth's own spans
        span_gate=True,
    ),
}


def get_preset(name: str) -> Preset:
    """The :class:`Preset` called ``name``; BadRequest naming the presets otherwise."""
    if name not in PRESETS:
        raise BadRequest(f"unknown preset {name!r}; expected one of {sorted(PRESETS)}", preset=name)
    return PRESETS[name]


def feature_spec(
    preset: Preset,
    *,
    clock_ns: int,
    history: int,
    lookahead: int,
    geometry: LegGeometry | None,
    robot: str = DEFAULT_ROBOT,
) -> FeatureSpec:
    """The :class:`FeatureSpec` a preset trains with at this clock, history and look-ahead,
    for ``robot`` (whose ``geometry`` it is)."""
    lags = None if preset.lag_count is None else log_lags(history, preset.lag_count)
    return FeatureSpec.full(
        clock_ns=clock_ns,
        history=history,
        lookahead=lookahead,
        lags=lags,
        kinematic=preset.kinematic,
        geometry=geometry,
        foot_cues=preset.foot_cues,
        cue_version=preset.cue_version,
        robot=robot,
    )


class TimeDelayEmbedding(TransformerMixin, BaseEstimator):
    """(T, 36) ticks of one run -> (T, F) rows of :func:`prepare.features.embed`.

    Stateless (``fit`` learns nothing); rows whose history is incomplete are NaN.
    """

    def __init__(self, spec: FeatureSpec | None = None):
        self.spec = spec

    def fit(self, X, y=None):
        """Check the spec against ``X`` (scikit-learn checks parameters in ``fit``)."""
        if self.spec is None:
            raise ValueError("TimeDelayEmbedding needs a spec (a FeatureSpec)")
        X = np.asarray(X)
        if X.ndim != 2 or X.shape[1] != len(SIGNALS):
            raise ValueError(
                f"X has shape {X.shape}; expected (T, {len(SIGNALS)}): the tick-clock "
                "samples of the 36 signals"
            )
        self.n_features_in_ = X.shape[1]
        self.spec_: FeatureSpec = self.spec
        return self

    def transform(self, X):
        check_is_fitted(self, "spec_")
        return embed(self.spec_, channels(self.spec_, X))


class FoldOversampler(SVMSMOTE):
    """SVMSMOTE that remembers how many rows it was given and returned (for the leak check)."""

    def fit_resample(self, X, y, **params):
        X_res, y_res = super().fit_resample(X, y, **params)
        self.n_in_, self.n_out_ = len(X), len(X_res)
        return X_res, y_res


class SubsampledSVC(SVC):
    """An SVC fitted on all minority rows and a random sample of the rest, up to ``max_rows``;
    ``support_`` indexes the full input, which is all SVMSMOTE reads from it."""

    def __init__(self, *, max_rows: int = 2500, C: float = 1.0, gamma="scale", random_state=None):
        super().__init__(C=C, gamma=gamma, random_state=random_state)
        self.max_rows = max_rows

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = False  # the subsample indexes rows of a dense array
        return tags

    def fit(self, X, y, sample_weight=None):
        X, y = check_X_y(X, y, dtype=np.float64)
        rng = np.random.default_rng(self.random_state)
        values, counts = np.unique(y, return_counts=True)
        minority = values[np.argmin(counts)]
        small, big = np.flatnonzero(y == minority), np.flatnonzero(y != minority)
        room = max(self.max_rows - len(small), len(small))
        idx = np.sort(np.concatenate([small, rng.permutation(big)[:room]]))
        weight = None if sample_weight is None else _weights(sample_weight, len(y))[idx]
        super().fit(X[idx], y[idx], sample_weight=weight)
        self.support_: np.ndarray = idx[self.support_].astype(np.int32)  # libsvm reads int32
        return self


def _weights(sample_weight, n: int) -> np.ndarray:
    w = np.asarray(sample_weight, dtype=np.float64)
    w = np.full(n, float(w)) if w.ndim == 0 else w
    if w.shape != (n,):
        raise ValueError(f"sample_weight has shape {w.shape}; expected ({n},), one per row")
    return w


def boosting_trees(model) -> list:
    """The fitted trees of a ``HistGradientBoostingClassifier`` (binary: one a round), each
    with its ``nodes`` table. scikit-learn has no public API for them: this is the one place
    that reads the private ``_predictors`` (for the gain importances and the ONNX export's
    thresholds), so a release that moves it fails here, in tests/test_train.py."""
    return [tree for (tree,) in model._predictors]


FAMILIES = ("rf_smote", "rf_weighted", "hgb")  # a preset's `model` field names one
MODELS = FAMILIES  # the name it had before (the glossary's alias)


def make_pipeline(
    *, seed: int = 0, n_jobs: int = 1, svm_rows: int | None = None, model: str = "rf_smote"
) -> Pipeline:
    """The estimator of a model family: ``rf_smote`` (the paper's: scale -> SVMSMOTE ->
    forest), ``rf_weighted`` (the forest with balanced class weights instead of synthetic
    rows) or ``hgb`` (histogram gradient boosting)."""
    if model == "rf_weighted":
        forest = _forest(seed, n_jobs, class_weight="balanced_subsample")
        return Pipeline([("scale", StandardScaler()), ("forest", forest)])
    if model == "hgb":
        return Pipeline([("hgb", _boosting(seed))])
    if model != "rf_smote":
        raise ValueError(f"model family {model!r}; expected one of {FAMILIES}")
    # SVM and nearest neighbours measure distances, so the oversampler needs scaled inputs
    # (the forest does not care); k_neighbors small because slips are few per fold
    svm = None if svm_rows is None else SubsampledSVC(max_rows=svm_rows, random_state=seed)
    oversample = FoldOversampler(
        random_state=seed, k_neighbors=5, m_neighbors=10, svm_estimator=svm
    )
    return Pipeline(
        [("scale", StandardScaler()), ("oversample", oversample), ("forest", _forest(seed, n_jobs))]
    )


def _forest(seed: int, n_jobs: int, class_weight: str | None = None) -> RandomForestClassifier:
    return RandomForestClassifier(
        criterion="gini",
        n_jobs=n_jobs,
        random_state=seed,
        min_samples_leaf=2,
        class_weight=class_weight,
    )


def _boosting(seed: int) -> HistGradientBoostingClassifier:
    # no scaler: boosting bins each feature by its quantiles, and nothing measures
    # distances. No class weights: with sample weights scikit-learn 1.9 bins by weighted
    # percentiles, which took over 15 min per fit on 6,000 x 500 rows here; the tuned
    # threshold, not the weights, sets the balance of alarms and misses.
    # 63 bins, not 255: with 6,000 rows the split search over bins x features is half a
    # fit's time; 63 bins halved it (44 -> 23 s a fit, one thread) at the same grouped
    # out-of-fold event F (0.607 against 0.606, bench/train.py's training logs)
    return HistGradientBoostingClassifier(early_stopping=False, max_bins=63, random_state=seed)


def final_step(pipe) -> tuple[str, Any]:
    """(name, estimator) of a pipeline's model step."""
    return pipe.steps[-1]


def deployable(pipe: Pipeline):
    """The fitted pipeline without its oversampler (it only acts in ``fit``): scale -> forest,
    or the boosting model alone."""
    return SkPipeline([step for step in pipe.steps if step[0] != "oversample"])


def importance_matrix(spec: FeatureSpec, importances: np.ndarray) -> dict[str, Any]:
    """Mean decrease in impurity per (channel, lag): a channels x lags grid (NaN: not used)."""
    lags = sorted({lag for _, lag in spec.columns})
    names = spec.channel_names()
    grid = np.full((len(names), len(lags)), np.nan)
    for (c, lag), v in zip(spec.columns, importances):
        grid[c, lags.index(lag)] = v
    return {
        "channels": names,
        "lags": lags,
        "lag_ms": [lag * spec.clock_ns // 1_000_000 for lag in lags],
        "values": [[None if np.isnan(v) else round(float(v), 6) for v in row] for row in grid],
    }


def ablation_mask(spec: FeatureSpec, importances: np.ndarray) -> np.ndarray:
    """Keep, for each channel, the lags at or above that channel's mean importance.

    The paper drops "for each proprioceptive signal, the time points found to be less
    important within the history"; the channel's own mean is that cut.
    """
    chan = np.array([c for c, _ in spec.columns])
    keep = np.zeros(len(importances), bool)
    for c in np.unique(chan):
        sel = chan == c
        keep[sel] = importances[sel] >= importances[sel].mean()
    return keep
