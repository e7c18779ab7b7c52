"""Detection benchmark: speed on a 30-minute run beside scikit-learn's IsolationForest alone,
and the coverage/effort curve of each detector on simulated logs with known slips.

Speed: our whole detection of a run (features, forward kinematics, scoring, windows, the
trade-off curve, storing items) beside ``IsolationForest(n_estimators=100).fit(X)`` +
``score_samples(X)`` on the same standardised 36 signals, in the same run. Target <= 1.2x.
Run: ``./dev bench`` or ``.venv/bin/python bench/detect.py [--minutes 30]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" /
                                            "menagerie"))
CACHE = Path(__file__).resolve().parent / "out"


def sim(minutes: float, seed: int, terrain: str = "mixed") -> tuple[Path, Path]:
    from prepare.simulate import simulate

    CACHE.mkdir(exist_ok=True)
    stem = f"bench_{terrain}_seed{seed}_{minutes:g}min"
    mcap = CACHE / f"{stem}.mcap"
    if not mcap.exists():
        simulate(minutes=minutes, seed=seed, out_dir=CACHE, terrain=terrain, stem=stem)
    return mcap, CACHE / f"{stem}.truth.npz"


def speed(minutes: float) -> None:
    from sklearn.ensemble import IsolationForest

    from prepare.db import connect
    from prepare.detect import detect_run
    from prepare.detect._scorers import _standardise
    from prepare.ingest import ingest_file, load_arrays
    from prepare.settings import Settings

    mcap, _ = sim(minutes, 1)
    with tempfile.TemporaryDirectory() as d:
        settings = Settings(data_dir=Path(d))
        db = connect(settings, migrate=True)
        run = ingest_file(db, settings, mcap).run
        x = _standardise(np.asarray(load_arrays(settings.data_dir, run.sha256)["model_values"]))
        from prepare.robot.model import load_spot
        load_spot()          # a worker loads the Spot model once per process, not per run
        t0 = time.perf_counter()
        IsolationForest(n_estimators=100, random_state=0, n_jobs=1).fit(x).score_samples(x)
        forest = time.perf_counter() - t0
        results = {}
        for name in ("paper", "combined"):
            t0 = time.perf_counter()
            det = detect_run(db, settings, run.id, detector=name)
            results[name] = (time.perf_counter() - t0, det)
    print(f"run: {minutes:g} min, {run.samples} raw samples, {run.model_samples} model-clock ticks")
    print(f"IsolationForest fit+score alone      {forest:6.2f} s   1.00x")
    for name, (sec, det) in results.items():
        print(f"our detection, {name:<9} (whole)   {sec:6.2f} s   {sec / forest:.2f}x  "
              f"({len(det.windows)} items, effort reduction {det.effort_reduction:.1%})")


def curves() -> None:
    from prepare.db import connect
    from prepare.detect import DETECTORS, events, score_arrays
    from prepare.detect._evaluate import curve
    from prepare.ingest import ingest_file, load_arrays
    from prepare.settings import Settings
    from prepare.simulate import load_truth

    grid = [0.005, 0.01, 0.02, 0.03, 0.05, 0.08, 0.12, 0.2]
    logs = [(31, "mixed"), (32, "mixed"), (33, "ice"), (34, "mud"), (35, "mixed")]
    totals: dict[str, np.ndarray] = {}
    with tempfile.TemporaryDirectory() as d:
        settings = Settings(data_dir=Path(d))
        db = connect(settings, migrate=True)
        n_events = 0
        for seed, terrain in logs:
            mcap, truth_path = sim(3, seed, terrain)
            run = ingest_file(db, settings, mcap).run
            arrays = load_arrays(settings.data_dir, run.sha256)
            truth = load_truth(truth_path)
            slips = events(truth["stamp_ns"], truth["slip"])
            n_events += len(slips)
            for name in sorted(DETECTORS):
                sig, scores = score_arrays(arrays, name, run.model_clock_ns)
                pts = curve(sig, scores, slips, start_ns=run.start_ns, end_ns=run.end_ns, grid=grid)
                arr = np.array([[p["effort_reduction"], p["coverage"] * len(slips)] for p in pts])
                totals[name] = totals.get(name, 0) + arr
    print(f"\ncoverage/effort on {len(logs)} simulated 3-minute logs ({n_events} slip events):")
    print("contamination  " + "  ".join(f"{c:>6}" for c in grid))
    for name, arr in totals.items():
        er = arr[:, 0] / len(logs)
        cov = arr[:, 1] / n_events
        print(f"{name:<10} ER   " + "  ".join(f"{v:6.3f}" for v in er))
        print(f"{'':<10} cov  " + "  ".join(f"{v:6.3f}" for v in cov))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    args = ap.parse_args()
    speed(args.minutes)
    curves()


if __name__ == "__main__":
    main()
