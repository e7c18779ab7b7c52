"""Deployment replay of a run in the app, and the slip-risk map (a traversability cost map)."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import sqlite_utils

from prepare.calibration import threshold_rule
from prepare.ingest import get_run, load_arrays
from prepare.models import model_dir
from prepare.predict._records import Deployment, RiskGrid
from prepare.predict._replay import replay_samples, warning_report
from prepare.predict.online import SlipPredictor
from prepare.review import confirmed_spans
from prepare.settings import Settings

if TYPE_CHECKING:
    from prepare.ingest import StoredArrays

CELL_M = 0.5


def _predictor(settings: Settings, model: dict) -> SlipPredictor:
    return SlipPredictor.load(
        model_dir(settings, model["version"]), max_gap_ns=settings.max_gap_ms * 1_000_000
    )


def deployment(
    db: sqlite_utils.Database, settings: Settings, run_id: int, model: dict, *, progress=None
) -> Deployment:
    """What the predictor would have done on this run: p_slip per model tick, safe-mode
    intervals, the confirmed slips beside them, the counts, and the risk grid."""
    run = get_run(db, run_id)
    predictor = _predictor(settings, model)
    predictor.spec.check_robot(run.robot, f"run {run_id}")
    a = load_arrays(settings.data_dir, run)
    t, x = np.asarray(a.raw_t_ns), np.asarray(a.raw_values, float)
    res = replay_samples(predictor, t, x)
    if progress:
        progress(0.8, "slip-risk map")
    slips = confirmed_spans(db).get(run_id, [])
    ticks = np.asarray(a.tick_t_ns)
    idx = np.clip(np.searchsorted(t, ticks, side="right") - 1, 0, len(t) - 1)
    p_tick = res["p"][idx]
    report = warning_report(t, res, sorted(slips), model["metrics"]["threshold"])
    out: dict[str, Any] = {
        "run_id": run_id,
        "model": model["version"],
        "lookahead_ms": model["lookahead_ms"],
        "threshold": model["metrics"]["threshold"],
        "threshold_rule": threshold_rule(model["metrics"]),
        **report,
        "slips_ns": sorted(slips),
        "timeline": {
            "t_ns": ticks[::2].tolist(),
            "p_slip": [None if np.isnan(v) else round(float(v), 4) for v in p_tick[::2]],
        },
        "risk": risk_grid(a, p_tick, slips),
        "path": walked(a),
    }
    return cast(Deployment, out)  # the report's keys are the rest of Deployment's


def walked(arrays: StoredArrays, every: int = 5) -> dict | None:
    """The base's path in the odometry frame at every ``every``-th tick (None without
    odometry): what the risk map draws its slips and safe-gait spells on."""
    pose = np.asarray(arrays.tick_base_pose)
    if not len(pose):
        return None
    t = np.asarray(arrays.tick_t_ns)[::every]
    xy = pose[::every, :2]
    ok = np.isfinite(xy).all(axis=1)
    return {"t_ns": t[ok].tolist(), "xy": np.round(xy[ok], 3).tolist()}


def risk_grid(
    arrays: StoredArrays, p_tick: np.ndarray, slips, cell_m: float = CELL_M
) -> RiskGrid | None:
    """Mean p_slip and confirmed-slip count per ground cell of the run's odometry frame."""
    pose = np.asarray(arrays.tick_base_pose)
    if not len(pose):
        return None
    xy = pose[:, :2]
    ok = np.isfinite(p_tick) & np.isfinite(xy).all(axis=1)
    if not ok.any():
        return None
    lo = np.floor(xy[ok].min(axis=0) / cell_m) * cell_m
    ij = np.floor((xy - lo) / cell_m).astype(int)
    shape = tuple(ij[ok].max(axis=0) + 1)
    total, count, slipc = np.zeros(shape), np.zeros(shape), np.zeros(shape, int)
    np.add.at(total, tuple(ij[ok].T), p_tick[ok])
    np.add.at(count, tuple(ij[ok].T), 1)
    ticks = np.asarray(arrays.tick_t_ns)
    for onset, _ in slips:
        k = min(int(np.searchsorted(ticks, onset)), len(ticks) - 1)
        if (ij[k] >= 0).all() and (ij[k] < shape).all():
            slipc[tuple(ij[k])] += 1
    mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return {
        "cell_m": cell_m,
        "origin": lo.tolist(),
        "shape": [int(v) for v in shape],
        "mean_p": [[None if np.isnan(v) else round(float(v), 4) for v in row] for row in mean],
        "samples": count.astype(int).tolist(),
        "slips": slipc.tolist(),
    }


def merge_grids(grids: list[RiskGrid | None]) -> RiskGrid | None:
    """One site's map from its runs' grids (their odometry frames taken as one site frame)."""
    kept = [g for g in grids if g]
    if not kept:
        return None
    cell = kept[0]["cell_m"]
    lo = np.min([g["origin"] for g in kept], axis=0)
    hi = np.max([np.add(g["origin"], np.multiply(g["shape"], cell)) for g in kept], axis=0)
    shape = tuple(np.ceil((hi - lo) / cell - 1e-9).astype(int))
    total, count, slips = np.zeros(shape), np.zeros(shape), np.zeros(shape, int)
    for g in kept:
        o = np.round((np.asarray(g["origin"]) - lo) / cell).astype(int)
        m = np.array([[np.nan if v is None else v for v in row] for row in g["mean_p"]])
        n = np.asarray(g["samples"], float)
        sl = (slice(o[0], o[0] + m.shape[0]), slice(o[1], o[1] + m.shape[1]))
        total[sl] += np.nan_to_num(m) * n
        count[sl] += n
        slips[sl] += np.asarray(g["slips"], int)
    mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return {
        "cell_m": cell,
        "origin": lo.tolist(),
        "shape": [int(v) for v in shape],
        "mean_p": [[None if np.isnan(v) else round(float(v), 4) for v in row] for row in mean],
        "samples": count.astype(int).tolist(),
        "slips": slips.tolist(),
    }


def risk_png(grid: RiskGrid, *, pixels_per_cell: int = 12) -> bytes:
    """The grid as a picture: grey unvisited, green (p 0) to red (p 1), black dots at slips."""
    # here, not at the top: keeps Pillow out of start-up
    from PIL import Image, ImageDraw

    m = np.array([[np.nan if v is None else v for v in row] for row in grid["mean_p"]])
    rgb = np.full(m.shape + (3,), 225, np.uint8)
    seen = ~np.isnan(m)
    p = np.nan_to_num(m)[..., None]
    rgb[seen] = (np.array([40, 170, 60]) * (1 - p) + np.array([220, 30, 30]) * p)[seen]
    # x east to the right, y north up: rows of the image are -y
    img = Image.fromarray(np.flipud(rgb.transpose(1, 0, 2))).resize(
        (m.shape[0] * pixels_per_cell, m.shape[1] * pixels_per_cell), Image.Resampling.NEAREST
    )
    draw = ImageDraw.Draw(img)
    slips = np.asarray(grid["slips"])
    for i, j in zip(*np.nonzero(slips)):
        cx = (i + 0.5) * pixels_per_cell
        cy = (m.shape[1] - j - 0.5) * pixels_per_cell
        draw.ellipse([cx - 3, cy - 3, cx + 3, cy + 3], fill=(0, 0, 0))
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()
