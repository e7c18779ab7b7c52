"""Predictor benchmark: per-sample latency of ``push`` + p_slip with the default model,
beside scikit-learn's ``predict_proba`` on the same forest with a single row (the baseline,
measured in the same run), and the equality of their probabilities.

The model: the fast preset's 200-tree forest, trained on a simulated 3-minute walk on ice
labelled from its ground truth. Input: 50 Hz joint samples of another walk; the model clock
ticks at 16.7 Hz, so about one push in three computes features and runs the forest.
Run: ``.venv/bin/python bench/predict.py``.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" /
                                            "menagerie"))
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def model_folder(d: Path) -> tuple[Path, object]:
    from helpers import label_from_truth

    from prepare import models
    from prepare.db import connect
    from prepare.ingest import ingest_file
    from prepare.jobs import detect_and_queue
    from prepare.settings import Settings
    from prepare.simulate import simulate
    from prepare.train import train_model

    s = Settings(data_dir=d / "data")
    db = connect(s, migrate=True)
    log = simulate(minutes=3, seed=31, out_dir=d, terrain="ice")
    run = ingest_file(db, s, log.mcap).run
    detect_and_queue(db, s, run.id)
    label_from_truth(db, run.id, log.truth)
    r = train_model(db, s, preset="fast", grid={"forest__n_estimators": [200],
                                                "forest__max_depth": [24]})
    models.register(db, s, r, history_ms=3600, lookahead_ms=0)
    models.export(db, s, "active", "onnx", d / "model")
    return d / "model", r.model


def _parts(pred) -> dict[str, float]:
    """Median cost of each step of a tick [ms]: resample and channels, embed, forest."""
    from prepare.features import embed

    def median_ms(f, n=300):
        out = []
        for _ in range(n):
            t0 = time.perf_counter()
            f()
            out.append(time.perf_counter() - t0)
        return float(np.median(out)) * 1e3

    row = pred.features()[None].astype(np.float64)
    last = pred._chans[-1, :36].copy()
    return {"shift + channels": median_ms(lambda: pred._shift(last)),
            "embed": median_ms(lambda: embed(pred.spec, pred._chans,
                                             np.array([len(pred._chans) - 1]))),
            "onnx forest": median_ms(lambda: pred.session.run(None, {pred.input: row}))}


def main() -> None:
    from prepare.ingest import read_log
    from prepare.predict import SlipPredictor
    from prepare.simulate import simulate

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        folder, sk = model_folder(d)
        sk.named_steps["forest"].set_params(n_jobs=1)
        walk = read_log(simulate(minutes=1, seed=77, out_dir=d, stem="walk").mcap)
        t, x = np.asarray(walk.stamps_ns), np.asarray(walk.values)
        pred = SlipPredictor.load(folder)
        lat, rows, ps = [], [], []
        for k in range(len(t)):
            t0 = time.perf_counter()
            out = pred.push(int(t[k]), x[k])
            lat.append(time.perf_counter() - t0)
            if out.p_slip is not None and (not rows or not np.array_equal(pred.features(),
                                                                          rows[-1])):
                rows.append(pred.features().copy())
                ps.append(out.p_slip)
        lat_ms = np.array(lat[300:]) * 1e3                     # once the history is full
        base = []
        for row in rows[:500]:
            t0 = time.perf_counter()
            sk.predict_proba(row[None].astype(np.float64))
            base.append(time.perf_counter() - t0)
        base_ms = np.array(base) * 1e3
        diff = np.abs(np.array(ps) - sk.predict_proba(np.array(rows, np.float64))[:, 1]).max()
        parts = _parts(pred)
    trees = sk.named_steps["forest"].n_estimators
    print(f"default model: {trees} trees, {len(pred.spec.columns)} features, "
          f"{len(t)} samples at 50 Hz")
    print(f"ours: push + p_slip per sample     p50 {np.percentile(lat_ms, 50):.3f} ms   "
          f"p99 {np.percentile(lat_ms, 99):.3f} ms   (target p99 <= 0.1 ms; paper 10 ms)")
    print(f"scikit-learn predict_proba, 1 row  p50 {np.percentile(base_ms, 50):.3f} ms   "
          f"p99 {np.percentile(base_ms, 99):.3f} ms   (n_jobs=1)")
    print("per model-clock tick: " + ", ".join(f"{k} {v:.3f} ms" for k, v in parts.items()))
    print(f"ratio at p50: {np.percentile(base_ms, 50) / np.percentile(lat_ms, 50):.0f}x faster; "
          f"max |p_ours - p_sklearn| = {diff:.1e} over {len(rows)} ticks (must be <= 1e-5)")


if __name__ == "__main__":
    main()
