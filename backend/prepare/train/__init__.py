"""Training: from confirmed labels to a validated slip model (the paper's Algorithm 1, part 2).

:func:`train_model` builds the labelled rows (time-delay embedding), grid-searches the
imblearn Pipeline (scaling -> SVMSMOTE -> random forest) on one split, reports both the
paper's stratified split and a grouped (leakage-free) one, computes the feature importance
per signal x lag, retrains without the low-importance lags (ablation) and keeps the better.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import logging
import time
from collections.abc import Callable
from typing import Any

import joblib
import numpy as np
import sqlite_utils
from sklearn.base import clone

from prepare.errors import BadRequest, ConfigError
from prepare.features import FeatureSpec
from prepare.robot.joints import DEFAULT_ROBOT
from prepare.robot.robots import describe
from prepare.robot.spot import robot_geometry
from prepare.settings import HISTORY_MS, Settings
from prepare.train._cv import (
    SPLITS,
    THRESHOLD,
    folds,
    grid_search,
    grouping,
    metrics,
    out_of_fold,
    per_site,
    pr_curve,
    run_tasks,
    summarize,
)
from prepare.train._dataset import (
    EvalTicks,
    LabelledData,
    build,
    label_snapshot,
    model_sequence,
    run_channels,
    tick_labels,
)
from prepare.train._events import event_metrics, long_event_metrics
from prepare.train._judge import judge_events
from prepare.train._pipeline import (
    FAMILIES,
    MODELS,
    PRESETS,
    Preset,
    TimeDelayEmbedding,
    ablation_mask,
    boosting_trees,
    deployable,
    feature_spec,
    final_step,
    get_preset,
    importance_matrix,
    make_pipeline,
)

log = logging.getLogger(__name__)

__all__ = [
    "FAMILIES",
    "MODELS",
    "PRESETS",
    "SPLITS",
    "THRESHOLD",
    "EvalTicks",
    "LabelledData",
    "Preset",
    "TimeDelayEmbedding",
    "TrainResult",
    "boosting_trees",
    "build",
    "deployable",
    "event_metrics",
    "long_event_metrics",
    "feature_spec",
    "folds",
    "get_preset",
    "label_snapshot",
    "make_pipeline",
    "metrics",
    "model_sequence",
    "one_robot",
    "run_channels",
    "tick_labels",
    "train_model",
]


@dataclasses.dataclass
class TrainResult:
    """A trained model and its record. ``model`` is scale -> forest (no oversampler)."""

    model: Any
    spec: FeatureSpec
    preset: str
    params: dict[str, Any]
    metrics: dict[str, Any]
    data: dict[str, Any]
    seconds: float


@contextlib.contextmanager
def _backend(settings: Settings):
    """(n_jobs, where) for the fits: joblib on the Dask cluster when one is configured, else
    local processes. With ``dask_fallback`` an unreachable scheduler means local fits."""
    local = (settings.train_jobs, f"local: {settings.train_jobs} processes")
    if not settings.dask_address:
        yield local
        return
    # here, not at the top: keeps Dask out of start-up
    from distributed import Client

    try:
        client = Client(settings.dask_address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        if not settings.dask_fallback:
            raise ConfigError(
                f"PREPARE_DASK_ADDRESS={settings.dask_address!r}: the Dask "
                f"scheduler cannot be reached ({exc})",
                key="PREPARE_DASK_ADDRESS",
            ) from None
        log.warning(
            "Dask scheduler %s unreachable (%s): training locally", settings.dask_address, exc
        )
        yield local[0], f"{local[1]} (Dask scheduler {settings.dask_address} unreachable)"
        return
    with client, joblib.parallel_backend("dask", client=client):
        workers = len(client.scheduler_info()["workers"])
        yield -1, f"dask: {settings.dask_address}, {workers} workers"


def _ticks(ms: int, clock_ns: int, what: str) -> int:
    if ms < 0 or ms > 60_000:
        raise BadRequest(f"{what}_ms={ms} must be in [0, 60000]", **{f"{what}_ms": ms})
    return int(round(ms * 1_000_000 / clock_ns))


def train_model(
    db: sqlite_utils.Database,
    settings: Settings,
    *,
    preset: str = "fast",
    history_ms: int = HISTORY_MS,
    lookahead_ms: int = 0,
    grid: dict | None = None,
    run_ids: list[int] | None = None,
    seed: int = 0,
    ablate: bool | None = None,
    max_rows: int | None = None,
    progress=None,
    variant: dict[str, Any] | None = None,
    robot: str | None = None,
    on_rows: Callable[[int], None] | None = None,
) -> TrainResult:
    """Train and validate one model, for one robot: ``robot``, by default the one whose runs
    hold the most labels (:func:`one_robot`). ``grid`` overrides the preset's grid and
    ``ablate`` its ablation step, ``max_rows`` its row budget (a fixed one), ``variant`` any
    other :class:`Preset` field, e.g. ``{"model": "hgb"}`` (tests, sweeps, benchmarks).
    ``on_rows`` hears the training rows' count once the data set is built."""
    t0 = time.perf_counter()
    robot, run_ids = one_robot(db, robot, run_ids)
    pre = get_preset(preset)
    if ablate is not None:
        pre = dataclasses.replace(pre, ablate=ablate)
    if max_rows is not None:
        pre = dataclasses.replace(pre, max_rows=max_rows, rows_per_minute=0)
    if variant:
        pre = dataclasses.replace(pre, **variant)
    report = progress or (lambda f, s: None)
    clock = settings.tick_ns
    spec = feature_spec(
        pre,
        clock_ns=clock,
        history=max(_ticks(history_ms, clock, "history"), 1),
        lookahead=_ticks(lookahead_ms, clock, "lookahead"),
        geometry=robot_geometry(robot) if pre.kinematic or pre.foot_cues else None,
        robot=robot,
    )
    with _backend(settings) as (n_jobs, where):  # an unreachable cluster fails first
        data = build(
            db,
            settings,
            spec,
            max_rows=pre.max_rows,
            rows_per_minute=pre.rows_per_minute,
            seed=seed,
            run_ids=run_ids,
            span_gate=pre.span_gate,
            progress=lambda f, s: report(0.05 * f, s),
        )
        if on_rows is not None:
            on_rows(len(data.y))
        # words on the models page, not the backend's label ("fits: local: 2 processes")
        on = "the Dask cluster" if where.startswith("dask:") else "this machine"
        report(0.05, f"fitting the models on {on}")
        out = _fit_all(pre, spec, data, grid or pre.grid, n_jobs=n_jobs, seed=seed, report=report)
    model, spec_used, params, mets = out
    mets["backend"] = where
    # how slip spans became rows: a lead reads on the card whether long ones were narrowed
    mets["labels"] = {k: data.counts[k] for k in ("span_gate_min_ms", "span_ticks_gated")}
    info = {
        **data.counts,
        "runs": sorted(int(r) for r in np.unique(data.run)),
        "label_snapshot": data.snapshot,
        "features": len(spec_used.columns),
        "robot": robot,
    }
    return TrainResult(model, spec_used, preset, params, mets, info, time.perf_counter() - t0)


def one_robot(
    db: sqlite_utils.Database, robot: str | None, run_ids: list[int] | None
) -> tuple[str, list[int] | None]:
    """The robot a model is trained for and the runs it is trained on: a model is for one
    robot. ``robot`` when given (its runs among ``run_ids``), else the robot whose detected
    runs hold the most labels in force (Spot's on a tie, or with no label). The runs stay
    ``run_ids`` when every candidate is that robot's."""
    rows = db.execute(
        "SELECT r.id, r.robot, (SELECT count(*) FROM labels_in_force f WHERE f.run_id = r.id) "
        "FROM runs r WHERE r.id IN (SELECT DISTINCT run_id FROM items)"
    ).fetchall()
    if run_ids is not None:
        rows = [r for r in rows if r[0] in set(run_ids)]
    labels: collections.Counter[str] = collections.Counter()
    for _id, name, n in rows:
        labels[name] += n
    chosen = describe(robot).name if robot else DEFAULT_ROBOT
    if not robot and labels:
        chosen = max(labels, key=lambda name: (labels[name], name == DEFAULT_ROBOT))
    if all(name == chosen for _id, name, _n in rows):
        return chosen, run_ids
    return chosen, sorted(i for i, name, _n in rows if name == chosen)


@dataclasses.dataclass(frozen=True)
class _Fits:
    """What every fit of one training shares: the pipeline, the rows and where fits run."""

    pipe: Any
    X: np.ndarray
    y: np.ndarray
    w: np.ndarray
    n_jobs: int
    report: Any

    def on_folds(self, params, fold_list, what: str, span, *, keep: bool, X=None) -> list:
        """Fit ``params`` on each fold, reporting progress in ``span`` of the job."""
        tasks = [(k, self.pipe, params, tr, te) for k, (tr, te) in enumerate(fold_list)]
        lo, hi = span
        return run_tasks(
            tasks,
            self.X if X is None else X,
            self.y,
            n_jobs=self.n_jobs,
            keep=keep,
            label=lambda k: f"{what}: fold {k + 1} of {len(tasks)}",
            progress=lambda f, s: self.report(lo + (hi - lo) * f, s),
        )

    def on_all(self, params, X=None):
        return _fit(self.pipe, params, self.X if X is None else X, self.y, self.n_jobs)


def _fit_all(
    pre: Preset,
    spec: FeatureSpec,
    data: LabelledData,
    grid: dict,
    *,
    n_jobs: int,
    seed: int,
    report,
) -> tuple:
    pipe = make_pipeline(seed=seed, svm_rows=pre.svm_rows, model=pre.model)
    fits = _Fits(pipe, data.X, data.y, data.weight, n_jobs, report)
    groups, n_folds, validation = grouping(data, pre.folds)
    if validation["why"]:
        report(0.05, validation["why"])
    split = {
        s: folds(s, data.y, groups if s == "grouped" else data.run, n_splits=n_folds, seed=seed)
        for s in SPLITS
    }
    sel = pre.select_on
    params, results, table = _search(fits, grid, split, sel)
    report(0.75, "fitting the model on all rows")
    full = fits.on_all(params)
    imp = _importances(full, data.X, data.y, seed)
    mets: dict[str, Any] = {s: summarize(results[s], data.y, data.weight) for s in SPLITS}
    mets.update(
        selected_on=sel,
        grid=table,
        importance=importance_matrix(spec, imp),
        pr_curve=pr_curve(data.y, out_of_fold(results[sel], len(data.y)), data.weight),
        per_site=per_site(data, out_of_fold(results["grouped"], len(data.y))),
        validation=validation,
    )
    model, used, judged, cols = full, spec, results["grouped"], None
    if pre.ablate:
        full_f = mets[sel]["f"]["mean"]
        mets["ablation"], ablated = _ablate(fits, params, spec, imp, split[sel], sel, full_f)
        if ablated is not None:
            model, used, res_a, keep = ablated
            if sel == "grouped":  # judge the ablated model by its own folds
                judged, cols = res_a, keep
    report(0.96, "event metrics on the grouped folds' evaluation ticks")
    mets["events"] = judge_events(data, groups, split["grouped"], judged, cols, spec, n_jobs)
    mets["calibration"] = mets["events"].pop("calibration")
    mets["threshold"] = mets["events"]["threshold"]
    return deployable(model), used, params, mets


def _search(fits: _Fits, grid: dict, split: dict, sel: str) -> tuple[dict, dict, list]:
    """The grid searched on the ``sel`` split, its winner refitted on the other split's
    folds (reported beside it): (params, fold results per split, the grid's table)."""
    params, best, table = grid_search(
        fits.pipe,
        grid,
        fits.X,
        fits.y,
        fits.w,
        split[sel],
        n_jobs=fits.n_jobs,
        progress=lambda f, s: fits.report(0.05 + 0.55 * f, s),
        keep=sel == "grouped",
    )
    other = "grouped" if sel == "stratified" else "stratified"
    keep = other == "grouped"
    res = fits.on_folds(params, split[other], f"{other} split", (0.6, 0.75), keep=keep)
    return params, {sel: best, other: res}, table


def _ablate(fits: _Fits, params, spec, imp, fold_list, sel: str, full_f: float) -> tuple:
    """The model without its low-importance lags on the same folds: (its record for the
    metrics' "ablation", and (model, spec, fold results, kept columns) when its F on the
    ``sel`` folds is at least the full model's ``full_f``, else None)."""
    keep = ablation_mask(spec, imp)
    Xa = np.ascontiguousarray(fits.X[:, keep])
    res = fits.on_folds(params, fold_list, "ablation", (0.8, 0.92), keep=sel == "grouped", X=Xa)
    abl = summarize(res, fits.y, fits.w)
    used = abl["f"]["mean"] >= full_f
    record = {"kept": int(keep.sum()), "of": len(keep), sel: abl, "used": used}
    if not used:
        return record, None
    fits.report(0.93, "fitting the ablated model on all rows")  # after the folds' 0.8-0.92
    return record, (fits.on_all(params, Xa), spec.subset(keep), res, keep)


def _fit(pipe, params, X, y, n_jobs):
    jobs = {"forest__n_jobs": max(n_jobs, 1)} if "forest" in pipe.named_steps else {}
    return clone(pipe).set_params(**params, **jobs).fit(X, y)


def _importances(model, X, y, seed: int) -> np.ndarray:
    """Mean decrease in impurity for a forest; for boosting (which has none) each column's
    share of the split gain over all trees, as LightGBM reports it (permutation importance
    took minutes on 500 columns here; the gains are in the fitted trees already)."""
    final = final_step(model)[1]
    if hasattr(final, "feature_importances_"):
        return final.feature_importances_
    gain = np.zeros(X.shape[1])
    for tree in boosting_trees(final):
        split = tree.nodes[~tree.nodes["is_leaf"].astype(bool)]
        np.add.at(gain, split["feature_idx"], split["gain"])
    return gain / gain.sum() if gain.sum() > 0 else gain
