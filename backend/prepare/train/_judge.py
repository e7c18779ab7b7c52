"""Judging a trained model by events: every evaluation tick predicted by the grouped fold
model that never saw its group, the isotonic calibration of those out-of-fold scores, and the
threshold with the best event F (the card's recommendation, beside the paper's 0.5).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from prepare import calibration
from prepare.calibration import Calibration
from prepare.features import FeatureSpec
from prepare.train._cv import THRESHOLD, metrics
from prepare.train._dataset import EvalTicks, LabelledData
from prepare.train._events import best_threshold, event_metrics, long_event_metrics


def judge_events(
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
    long = long_event_metrics(ev.run, ev.tick, y, p, threshold=tau, **args)
    return {
        **pick(every),
        # the same, for events of 100 ms or more alone (the shorter ones left out)
        "long": {k: v for k, v in long.items() if k != "lead_ms_histogram"},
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
