"""Training benchmark: the default (fast) preset beside the paper-faithful configuration.

About 3 hours of simulated logs (six 30-minute runs, cached in bench/out), detected and
labelled from the simulator's ground truth; then, in the same run, for look-ahead 0 and
720 ms: the `fast` preset (its own grid, grouped selection) and the paper's configuration
(full 3.6 s embedding of the 36 signals, SVMSMOTE + Gini forest; one grid point, since
the paper's 25-point grid is meant for a Dask cluster; no ablation step). Prints wall time
and F on both splits. Both use the same row budget (the fast preset's), so the two see the
same rows. Run: ``.venv/bin/python bench/train.py [--hours 3]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" /
                                            "menagerie"))
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "bench"))
TERRAINS = ["mixed", "ice", "mixed", "mud", "mixed", "mixed"]
PAPER_POINT = {"forest__n_estimators": [200], "forest__max_depth": [20]}


def dataset(hours: float, db, settings) -> int:
    from detect import sim
    from helpers import label_from_truth

    from prepare.ingest import ingest_file
    from prepare.jobs import detect_and_queue

    n = max(1, round(hours * 2))
    for k in range(n):
        mcap, truth = sim(min(30.0, hours * 60), 41 + k, TERRAINS[k % len(TERRAINS)])
        run = ingest_file(db, settings, mcap).run
        detect_and_queue(db, settings, run.id)
        label_from_truth(db, run.id, truth)
    return n


def one(db, settings, preset: str, lookahead: int, grid=None, ablate=None, max_rows=None) -> dict:
    from prepare.train import train_model

    t0 = time.perf_counter()
    r = train_model(db, settings, preset=preset, lookahead_ms=lookahead, grid=grid,
                    ablate=ablate, max_rows=max_rows)
    m = r.metrics
    return {"s": time.perf_counter() - t0, "grouped": m["grouped"]["f"]["mean"],
            "stratified": m["stratified"]["f"]["mean"], "rows": r.data["rows"],
            "features": r.data["features"], "ablated": m.get("ablation", {}).get("used")}


def _row(name: str, look: int, r: dict) -> None:
    print(f"{name:34s} {look:6d} ms {r['s']:8.1f} {r['rows']:6d} {r['features']:8d}"
          f"  {r['grouped']:9.3f}  {r['stratified']:12.3f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=3.0)
    args = ap.parse_args()
    from prepare.db import connect
    from prepare.settings import Settings

    # the labelled data set is built once (ingest, detection, labels) and kept in bench/out
    folder = ROOT / "bench" / "out" / f"train-{args.hours:g}h"
    settings = Settings(data_dir=folder)
    ready = (folder / "annotations.db").exists()
    db = connect(settings, migrate=True)
    if not ready:
        dataset(args.hours, db, settings)
    runs = db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    print(f"{runs} runs, {args.hours:g} h of simulated logs, labelled from ground truth",
          flush=True)
    from prepare.train import PRESETS
    print("configuration                      look-ahead   wall s   rows  features  "
          "F grouped  F stratified")
    for look in (0, 720):
        fast = one(db, settings, "fast", look)
        _row("fast (default)", look, fast)
        paper = one(db, settings, "paper", look, PAPER_POINT, ablate=False,
                    max_rows=PRESETS["fast"].max_rows)
        _row("paper-faithful, 1 grid point", look, paper)
        print(f"  fast vs paper-faithful: {paper['s'] / fast['s']:.1f}x faster, "
              f"F grouped {fast['grouped'] - paper['grouped']:+.3f}")


if __name__ == "__main__":
    main()
