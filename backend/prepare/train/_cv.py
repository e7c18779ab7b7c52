"""Cross-validation: the paper's stratified split and a leakage-free grouped one.

Neighbouring rows share most of their history, so a random split puts near-copies of a
test row in training and flatters the model; the grouped split keeps whole time blocks
(or whole runs) on one side. Fits are joblib tasks: with a Dask client registered as
joblib's backend they run on the cluster, otherwise in local processes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import clone
from sklearn.metrics import average_precision_score, precision_recall_curve
from sklearn.model_selection import ParameterGrid, StratifiedGroupKFold, StratifiedKFold

from prepare.calibration import PAPER_THRESHOLD
from prepare.errors import Conflict

if TYPE_CHECKING:  # the rows' type only: the dataset does not need the folds
    from prepare.train._dataset import LabelledData

SPLITS = ("stratified", "grouped")
THRESHOLD = PAPER_THRESHOLD


def folds(
    split: str, y: np.ndarray, groups: np.ndarray, *, n_splits: int = 5, seed: int = 0
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (train, test) row indices of each fold: ``stratified`` (the paper's) or
    ``grouped`` (whole groups on one side)."""
    if split == "stratified":
        cv = StratifiedKFold(n_splits, shuffle=True, random_state=seed)
        return list(cv.split(np.zeros(len(y)), y))
    cv = StratifiedGroupKFold(n_splits, shuffle=True, random_state=seed)
    return list(cv.split(np.zeros(len(y)), y, groups))


def fit_and_score(pipe, params: dict, X, y, train, test, keep: bool = False) -> dict[str, Any]:
    """Fit on ``train`` rows, predict ``test`` rows; the leak checks are assertions.
    ``keep`` returns the fitted model too (to predict the fold's evaluation ticks)."""
    assert np.intersect1d(train, test).size == 0, "a row is in both the training and test fold"
    model = clone(pipe).set_params(**params).fit(X[train], y[train])
    sampler = model.named_steps.get("oversample")
    # the oversampler saw exactly the training fold, and predicting resamples nothing
    assert sampler is None or sampler.n_in_ == len(train), (
        "the oversampler saw rows outside the training fold"
    )
    p = model.predict_proba(X[test])[:, 1]
    assert len(p) == len(test), "test rows were resampled"
    synthetic = 0 if sampler is None else sampler.n_out_ - sampler.n_in_
    return {"p": p, "test": test, "synthetic": synthetic} | ({"model": model} if keep else {})


def metrics(
    y: np.ndarray, p: np.ndarray, w: np.ndarray | None = None, *, threshold: float = THRESHOLD
) -> dict[str, Any]:
    """Precision, recall, F at ``threshold``, PR-AUC and the confusion matrix, all weighted
    (weights undo the negative subsampling; None: every row counts once)."""
    w = np.ones(len(y)) if w is None else w
    hit = p >= threshold
    tp, fp = float(w[hit & (y == 1)].sum()), float(w[hit & (y == 0)].sum())
    fn, tn = float(w[~hit & (y == 1)].sum()), float(w[~hit & (y == 0)].sum())
    prec = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    f = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    ap = float(average_precision_score(y, p, sample_weight=w)) if 0 < y.sum() < len(y) else None
    return {
        "precision": prec,
        "recall": rec,
        "f": f,
        "pr_auc": ap,
        "confusion": {"tp": round(tp), "fp": round(fp), "fn": round(fn), "tn": round(tn)},
    }


def summarize(results: list[dict], y, w) -> dict[str, Any]:
    """Mean and std over folds, plus the pooled out-of-fold confusion matrix and PR-AUC."""
    per = [metrics(y[r["test"]], r["p"], w[r["test"]]) for r in results]
    out: dict[str, Any] = {}
    for key in ("precision", "recall", "f", "pr_auc"):
        vals = [m[key] for m in per if m[key] is not None]
        out[key] = {
            "mean": float(np.mean(vals)) if vals else None,
            "std": float(np.std(vals)) if vals else None,
        }
    oof = out_of_fold(results, len(y))
    pooled = metrics(y, oof, w)
    out["confusion"] = pooled["confusion"]
    out["pooled_pr_auc"] = pooled["pr_auc"]
    out["folds"] = len(results)
    out["synthetic_rows"] = int(np.mean([r["synthetic"] for r in results]))
    return out


def out_of_fold(results: list[dict], n: int) -> np.ndarray:
    oof = np.full(n, np.nan)
    for r in results:
        oof[r["test"]] = r["p"]
    return oof


def pr_curve(y, p, w, points: int = 50) -> list[list[float]]:
    prec, rec, _ = precision_recall_curve(y, p, sample_weight=w)
    pick = np.unique(np.linspace(0, len(prec) - 1, points).round().astype(int))
    return [[round(float(rec[i]), 4), round(float(prec[i]), 4)] for i in pick]


def run_tasks(
    tasks: list[tuple], X, y, *, n_jobs: int, progress=None, label=lambda k: "", keep: bool = False
) -> list[dict]:
    """Run (key, pipe, params, train, test) tasks with joblib; results in task order
    (with the fitted models when ``keep``)."""
    out: list[dict | None] = [None] * len(tasks)
    gen = Parallel(n_jobs=n_jobs, return_as="generator_unordered")(
        delayed(_indexed)(k, pipe, params, X, y, tr, te, keep)
        for k, (_, pipe, params, tr, te) in enumerate(tasks)
    )
    for done, (k, res) in enumerate(gen, start=1):
        out[k] = res
        if progress:
            progress(done / len(tasks), label(tasks[k][0]))
    return [r for r in out if r is not None]


def _indexed(k, pipe, params, X, y, train, test, keep=False):
    return k, fit_and_score(pipe, params, X, y, train, test, keep)


def grid_search(
    pipe, grid: dict, X, y, w, fold_list, *, n_jobs: int, progress=None, keep: bool = False
) -> tuple[dict, list[dict], list[dict]]:
    """Every candidate on every fold; the best mean F wins. Returns (best params, its fold
    results, a table of every candidate's mean and std F)."""
    cands = list(ParameterGrid(grid))
    tasks = [
        ((j, k), pipe, c, tr, te)
        for j, c in enumerate(cands)
        for k, (tr, te) in enumerate(fold_list)
    ]
    label = lambda key: (
        f"grid search: candidate {key[0] + 1} of {len(cands)}, "
        f"fold {key[1] + 1} of {len(fold_list)}"
    )
    res = run_tasks(tasks, X, y, n_jobs=n_jobs, progress=progress, label=label, keep=keep)
    table = []
    for j, c in enumerate(cands):
        mine = res[j * len(fold_list) : (j + 1) * len(fold_list)]
        fs = [metrics(y[r["test"]], r["p"], w[r["test"]])["f"] for r in mine]
        table.append(
            {"params": c, "f_mean": float(np.mean(fs)), "f_std": float(np.std(fs)), "results": mine}
        )
    best = max(table, key=lambda r: r["f_mean"])
    for r in table:  # only the winner's fold models are needed
        if r is not best:
            for fold in r["results"]:
                fold.pop("model", None)
    return (
        best["params"],
        best["results"],
        [{k: v for k, v in r.items() if k != "results"} for r in table],
    )


SHORT_BLOCK_NS = 5_000_000_000  # the fallback blocks: longer than most slips, shorter than 20 s


def grouping(data: LabelledData, n_splits: int) -> tuple[np.ndarray, int, dict[str, Any]]:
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


def per_site(data: LabelledData, oof: np.ndarray) -> dict[str, Any]:
    """The per-sample metrics of the out-of-fold predictions ``oof``, site by site."""
    out = {}
    for s in sorted(set(data.site)):
        sel = (data.site == s) & ~np.isnan(oof)
        if sel.any():
            out[s or "(none)"] = metrics(data.y[sel], oof[sel], data.weight[sel])
    return out
