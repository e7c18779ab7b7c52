"""Training: from confirmed labels to a validated slip model (the paper's Algorithm 1, part 2).

:func:`train_model` builds the labelled rows (time-delay embedding), grid-searches the
imblearn Pipeline (scaling -> SVMSMOTE -> random forest) on one split, reports both the
paper's stratified split and a grouped (leakage-free) one, computes the feature importance
per signal x lag, retrains without the low-importance lags (ablation) and keeps the better.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import time
from typing import Any

import joblib
import numpy as np
import sqlite_utils
from sklearn.base import clone

from prepare import calibration
from prepare.calibration import Calibration
from prepare.errors import BadRequest, ConfigError, Conflict
from prepare.features import FeatureSpec
from prepare.robot.spot import spot_geometry
from prepare.settings import Settings
from prepare.train._cv import (
    SPLITS,
    THRESHOLD,
    folds,
    grid_search,
    metrics,
    out_of_fold,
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
from prepare.train._events import best_threshold, event_metrics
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
    "feature_spec",
    "folds",
    "get_preset",
    "label_snapshot",
    "make_pipeline",
    "metrics",
    "model_sequence",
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
    history_ms: int = 3600,
    lookahead_ms: int = 0,
    grid: dict | None = None,
    run_ids: list[int] | None = None,
    seed: int = 0,
    ablate: bool | None = None,
    max_rows: int | None = None,
    progress=None,
    variant: dict[str, Any] | None = None,
) -> TrainResult:
    """Train and validate one model. ``grid`` overrides the preset's grid and ``ablate``
    its ablation step, ``max_rows`` its row budget (a fixed one), ``variant`` any other
    :class:`Preset` field, e.g. ``{"model": "hgb"}`` (tests, sweeps, benchmarks)."""
    t0 = time.perf_counter()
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
        geometry=spot_geometry() if pre.kinematic or pre.foot_cues else None,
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
        report(0.05, f"fits: {where}")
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
    }
    return TrainResult(model, spec_used, preset, params, mets, info, time.perf_counter() - t0)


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
    X, y, w = data.X, data.y, data.weight
    pipe = make_pipeline(seed=seed, svm_rows=pre.svm_rows, model=pre.model)
    groups, n_folds, validation = _groups(data, pre.folds)
    if validation["why"]:
        report(0.05, validation["why"])
    split = {
        s: folds(s, y, groups if s == "grouped" else data.run, n_splits=n_folds, seed=seed)
        for s in SPLITS
    }
    sel = pre.select_on
    params, best, table = grid_search(
        pipe,
        grid,
        X,
        y,
        w,
        split[sel],
        n_jobs=n_jobs,
        progress=lambda f, s: report(0.05 + 0.55 * f, s),
        keep=sel == "grouped",
    )
    other = "grouped" if sel == "stratified" else "stratified"
    tasks = [(k, pipe, params, tr, te) for k, (tr, te) in enumerate(split[other])]
    res_other = run_tasks(
        tasks,
        X,
        y,
        n_jobs=n_jobs,
        keep=other == "grouped",
        label=lambda k: f"{other} split: fold {k + 1} of {len(tasks)}",
        progress=lambda f, s: report(0.6 + 0.15 * f, s),
    )
    results = {sel: best, other: res_other}
    report(0.75, "fitting the model on all rows")
    full = _fit(pipe, params, X, y, n_jobs)
    imp = _importances(full, X, y, seed)
    mets: dict[str, Any] = {s: summarize(results[s], y, w) for s in SPLITS}
    mets.update(
        selected_on=sel,
        grid=table,
        importance=importance_matrix(spec, imp),
        pr_curve=pr_curve(y, out_of_fold(results[sel], len(y)), w),
        per_site=_per_site(data, out_of_fold(results["grouped"], len(y))),
        validation=validation,
    )
    model, used, judged, cols = full, spec, results["grouped"], None
    if pre.ablate:
        keep = ablation_mask(spec, imp)
        Xa = np.ascontiguousarray(X[:, keep])
        tasks = [(k, pipe, params, tr, te) for k, (tr, te) in enumerate(split[sel])]
        res_a = run_tasks(
            tasks,
            Xa,
            y,
            n_jobs=n_jobs,
            label=lambda k: f"ablation: fold {k + 1} of {len(tasks)}",
            progress=lambda f, s: report(0.8 + 0.12 * f, s),
            keep=sel == "grouped",
        )
        abl = summarize(res_a, y, w)
        mets["ablation"] = {
            "kept": int(keep.sum()),
            "of": len(keep),
            sel: abl,
            "used": abl["f"]["mean"] >= mets[sel]["f"]["mean"],
        }
        if mets["ablation"]["used"]:
            report(0.93, "fitting the ablated model on all rows")  # after the folds' 0.8-0.92
            model, used = _fit(pipe, params, Xa, y, n_jobs), spec.subset(keep)
            if sel == "grouped":  # judge the ablated model by its own folds
                judged, cols = res_a, keep
    report(0.96, "event metrics on the grouped folds' evaluation ticks")
    mets["events"] = _judge_events(data, groups, split["grouped"], judged, cols, spec, n_jobs)
    mets["calibration"] = mets["events"].pop("calibration")
    mets["threshold"] = mets["events"]["threshold"]
    return deployable(model), used, params, mets


def _judge_events(
    data: LabelledData,
    groups: np.ndarray,
    fold_list,
    results: list[dict],
    cols: np.ndarray | None,
    spec: FeatureSpec,
    n_jobs: int,
) -> dict[str, Any]:
    """Out-of-fold p_slip on every evaluation tick (each by the fold model that never saw
    its group), calibrated (:func:`_calibrate`), the threshold with the best event F, and
    the event metrics at it and at the paper's 0.5: pooled, per fold and per site, with the
    per-sample ones on the same ticks."""
    ev = data.eval
    if ev is None:
        raise ValueError("the labelled data carries no evaluation ticks")
    key = ev.run if groups is data.run else ev.block
    raw, fold_of = _eval_p(ev, key, groups, fold_list, results, cols, n_jobs)
    ok = ev.usable
    args = dict(lookahead=spec.lookahead, clock_ns=spec.clock_ns)
    y = np.where(ev.label == 1, 1, 0)
    cal, cal_info = _calibrate(raw, ev.target, ok, fold_of, len(fold_list))
    p = raw if cal is None else cal(raw)
    tau, curve = best_threshold(ev.run, ev.tick, y, p, **args)
    why = "best event F on grouped out-of-fold p_slip"
    if not (y == 1).any():
        tau, why = THRESHOLD, "the paper's 0.5: no slip event among the evaluation ticks"
    pick = lambda m, t=tau: event_metrics(ev.run[m], ev.tick[m], y[m], p[m], threshold=t, **args)
    site = np.array([data.sites.get(int(r), "") for r in ev.run])
    sample = metrics(ev.target[ok], p[ok], threshold=tau)  # unsubsampled: no weights
    every = np.ones(len(p), bool)
    return {
        **pick(every),
        "chosen_by": why,
        "curve": curve,
        "at_paper_threshold": pick(every, THRESHOLD),
        "calibration": cal_info,
        "per_fold": [pick(fold_of == k) for k in range(len(fold_list))],
        "per_site": {s or "(none)": pick(site == s) for s in sorted(set(site))},
        "per_sample": {k: sample[k] for k in ("precision", "recall", "f")},
    }


def _eval_p(ev: EvalTicks, key, groups, fold_list, results, cols, n_jobs) -> tuple:
    """The forest's out-of-fold vote share on every usable evaluation tick (NaN elsewhere)
    and each tick's fold (``key``: each tick's group)."""
    fold_of = np.asarray([g % len(fold_list) for g in key.tolist()])  # groups no fold holds
    for k, (_, te) in enumerate(fold_list):
        fold_of[np.isin(key, np.unique(groups[te]))] = k
    p = np.full(len(key), np.nan)
    ok = ev.usable
    for k, res in enumerate(results):
        model, sel = res.pop("model"), ok & (fold_of == k)
        if sel.any():
            if "forest" in model.named_steps:
                model.named_steps["forest"].n_jobs = max(n_jobs, 1)
            rows = ev.X[sel] if cols is None else ev.X[sel][:, cols]
            p[sel] = model.predict_proba(rows)[:, 1]
    return p, fold_of


def _calibrate(
    raw: np.ndarray, target: np.ndarray, ok: np.ndarray, fold_of: np.ndarray, n_folds: int
) -> tuple[Calibration | None, dict[str, Any]]:
    """The isotonic map from the out-of-fold vote share to the slip rate, fitted on every
    usable evaluation tick. Its reliability is measured cross-fitted (each fold's ticks by
    a map fitted on the other folds), so the curve on the card is not the fit's own data."""
    y, r, f = target[ok], raw[ok], fold_of[ok]
    if not (0 < y.sum() < len(y)):
        return None, {"method": None, "why": "no slip or no other tick to calibrate on"}
    cal = calibration.fit(r, y)
    cross = np.full(len(r), np.nan)
    for k in range(n_folds):
        mine = f == k
        if mine.any() and 0 < y[~mine].sum() < (~mine).sum():
            cross[mine] = calibration.fit(r[~mine], y[~mine])(r[mine])
    held = ~np.isnan(cross)
    return cal, {
        **cal.to_dict(),
        "fit_on": f"grouped out-of-fold p_slip of {len(y)} evaluation ticks",
        "reliability": {
            "raw": calibration.reliability(r[held], y[held]),
            "calibrated": calibration.reliability(cross[held], y[held]),
        },
    }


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


SHORT_BLOCK_NS = 5_000_000_000  # the fallback blocks: longer than most slips, shorter than 20 s


def _groups(data: LabelledData, n_splits: int) -> tuple[np.ndarray, int, dict[str, Any]]:
    """The grouped split's groups and fold count, and what was chosen and why: whole runs
    when enough of them hold slips, else 20 s time blocks; with few labels, fewer folds
    (never under 2), then 5 s blocks (whose 3.6 s of history reach across a fold's edge more
    often, which the card says). Refused only when every slip lies in one 5 s block."""
    pos = data.y == 1
    if len(np.unique(data.run[pos])) >= n_splits:
        return data.run, n_splits, {"groups": "runs", "folds": n_splits, "why": None}
    blocks = len(np.unique(data.block[pos]))
    if blocks >= n_splits:
        return data.block, n_splits, {"groups": "20 s blocks", "folds": n_splits, "why": None}
    if blocks >= 2:
        why = (
            f"confirmed slips lie in {blocks} time blocks of 20 s, fewer than {n_splits}: "
            f"{blocks}-fold grouped validation instead of {n_splits}; label more for {n_splits}"
        )
        return data.block, blocks, {"groups": "20 s blocks", "folds": blocks, "why": why}
    short = data.run * 1_000_000 + (data.t_ns - data.t_ns.min()) // SHORT_BLOCK_NS
    n = min(n_splits, len(np.unique(short[pos])))
    if n < 2:
        raise Conflict(
            "every confirmed slip lies in one 5 s stretch: grouped validation needs slips in "
            "two at least; label more",
            blocks=int(blocks),
        )
    why = (
        f"confirmed slips lie in one time block of 20 s: {n}-fold grouped validation over "
        "blocks of 5 s, whose history can reach across a fold's edge (the grouped figures "
        "flatter the model a little); label more"
    )
    return short, n, {"groups": "5 s blocks", "folds": n, "why": why}


def _per_site(data: LabelledData, oof: np.ndarray) -> dict[str, Any]:
    site = data.site
    out = {}
    for s in sorted(set(site)):
        sel = (site == s) & ~np.isnan(oof)
        if sel.any():
            out[s or "(none)"] = {
                k: v for k, v in metrics(data.y[sel], oof[sel], data.weight[sel]).items()
            }
    return out
