"""Predictor benchmark: per-sample latency of ``push`` + p_slip with the default model,
beside scikit-learn's ``predict_proba`` on the same forest with a single row (the baseline,
measured in the same run), and the equality of their probabilities.

The model (``--family``): ``default``, the fast preset as it trains today (histogram
gradient boosting on the lags and the pooled foot cues), or ``forest``, its 200-tree forest
of before issue 17 (with the tree-layout figures), trained on a simulated 3-minute walk on
ice labelled from its ground truth (built once, kept in bench/out;
``--train-minutes`` for a longer walk and bigger trees). Input: a
5-minute walk at 50 Hz; the model clock ticks at 16.7 Hz, so about one push in three
computes features and runs the forest. The predictor is timed in a fresh process that
imports only what a robot computer would (numpy, onnxruntime, the predictor module): one
warm-up pass over the walk (its p99 printed apart), five passes back to back (the figures),
then 1,000 samples at the walk's own 50 Hz, sleeping and then spinning between samples (what a
bridge on a live stream sees: the caches have gone cold by the next sample); before the
passes, one second of a loop that only reads the clock counts the host's stalls. The baseline,
the equality check and the forest alone in both layouts (ours, and the same export as skl2onnx
lays it out) run in this process.
Run: ``.venv/bin/python bench/predict.py [--family default|forest]``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault(
    "MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" / "menagerie")
)
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


ROBOT = """
import gc, sys, time
import numpy as np
from prepare.predict.online import SlipPredictor
t, x = np.load(sys.argv[1]), np.load(sys.argv[2])
heavy = [m for m in sys.modules if m.split(".")[0] in ("sklearn", "fastapi", "mujoco")]
assert not heavy, heavy

def replay(paced=None, n=len(t)):
    pred = SlipPredictor.load(sys.argv[3])
    gc.collect()
    lat, ticked, start = [], [], None
    for k in range(n):
        if paced and k >= 300:                  # the robot's own rate: wait for the sample
            if start is None:
                start = time.perf_counter()
            due = start + (t[k] - t[300]) / 1e9
            while (left := due - time.perf_counter()) > 0:
                if paced == "sleep":
                    time.sleep(left)
        w = pred._w
        t0 = time.perf_counter()
        pred.push(int(t[k]), x[k])
        if k >= 300:                                   # once the history is full
            lat.append(time.perf_counter() - t0)
            ticked.append(pred._w != w)                # this push completed a model tick
    return np.array(lat) * 1e3, np.array(ticked)

def stalls(seconds=1.0):
    # a loop that only reads the clock: the gaps over 50 us are the host's, not ours
    pc, gaps = time.perf_counter_ns, []
    prev = start = pc()
    while (now := pc()) - start < seconds * 1e9:
        if now - prev > 50_000:
            gaps.append(now - prev)
        prev = now
    return np.array(gaps, float) / 1e6

gauge = stalls()
runs = [replay() for _ in range(6)]                    # the first one warms up, reported apart
runs += [replay("sleep", 1300), replay("spin", 1300)]
np.savez(sys.argv[4], stalls=gauge, **{f"lat{i}": r[0] for i, r in enumerate(runs)},
         **{f"ticked{i}": r[1] for i, r in enumerate(runs)})
"""


def model_folder(d: Path, minutes: int, family: str) -> tuple[Path, object]:
    """The exported model of ``family``, trained on a simulated walk of ``minutes``, and
    its scikit-learn pipeline (cached in bench/out)."""
    import skops.io

    OUT = (
        ROOT
        / "bench"
        / "out"
        / (
            "predict-model"
            + ("" if family == "forest" else "-default")
            + ("" if minutes == 3 else f"-{minutes}min")
        )
    )

    if (OUT / "model" / "card.json").exists():
        # the cached forest, exported afresh: the benchmark measures today's ONNX export
        import shutil

        from prepare.models._onnx import to_onnx

        pipe = skops.io.load(
            OUT / "pipeline.skops",
            trusted=skops.io.get_untrusted_types(file=OUT / "pipeline.skops"),
        )
        shutil.copy(OUT / "model" / "card.json", d / "card.json")
        n = len(json.loads((d / "card.json").read_text())["spec"]["columns"])
        (d / "model.onnx").write_bytes(to_onnx(pipe, n))
        return d, pipe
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
    log = simulate(minutes=minutes, seed=31, out_dir=d, terrain="ice")
    run = ingest_file(db, s, log.mcap).run
    detect_and_queue(db, s, run.id)
    label_from_truth(db, run.id, log.truth)
    if family == "forest":  # the paper's family, and the fast preset's before issue 17
        r = train_model(
            db,
            s,
            preset="fast",
            grid={"forest__n_estimators": [200], "forest__max_depth": [24]},
            variant={"model": "rf_smote", "ablate": True},
        )
    else:  # the default as a lead's retrain makes it
        r = train_model(db, s, preset="fast")
    models.register(db, s, r, history_ms=3600, lookahead_ms=0)
    OUT.mkdir(parents=True, exist_ok=True)
    models.export(db, s, "active", "onnx", OUT / "model")
    skops.io.dump(r.model, OUT / "pipeline.skops")
    return OUT / "model", r.model


def _parts(pred, rows: list[np.ndarray], t: np.ndarray, x: np.ndarray) -> dict[str, float]:
    """Median cost of each step of a tick [ms]: the pooled foot cues of the tick's samples
    (of the walk, in order), resampling and the other channels, the feature row, the model
    (over distinct rows: one row again and again would sit in the cache)."""

    def median_ms(f, n=300):
        out = []
        for k in range(n):
            t0 = time.perf_counter()
            f(k)
            out.append(time.perf_counter() - t0)
        return float(np.median(out)) * 1e3

    last = pred._buf[pred._w, :36].copy()
    feeds = [r.astype(pred._in.dtype) for r in rows[:300]]

    def forest(k):  # as the predictor calls it: through its I/O binding
        pred._in[0] = feeds[k]
        pred.session.run_with_iobinding(pred._io)

    per_tick = pred.spec.clock_ns // int(np.median(np.diff(t)))  # samples a tick pools
    cue = pred._cue

    def cues(k):  # a tick's samples pushed untimed, their pooling timed
        for j in range(k * per_tick, (k + 1) * per_tick):
            cue.push(int(t[j]), x[j])
        t0 = time.perf_counter()
        cue.take()
        return time.perf_counter() - t0

    parts = {}
    if cue is not None:
        cue.reset()
        parts["foot cues"] = float(np.median([cues(k) for k in range(300)])) * 1e3
    # with no samples pending the cues' share of a shift is a few microseconds: apart above
    return parts | {
        "shift + channels": median_ms(lambda k: pred._shift(last)),
        "feature row": median_ms(lambda k: pred._take_row()),
        "onnx model": median_ms(forest, n=len(feeds)),
    }


def layouts(folder: Path, pipe, rows: list[np.ndarray], d: Path) -> dict[str, tuple]:
    """The forest alone through the predictor's I/O binding, as exported (each split's busier
    child next to it) and as skl2onnx lays it out (the same export without that step):
    median [ms] back to back over distinct rows, and median and p90 [ms] when called every
    20 ms (spinning in between, the two interleaved). Also the largest difference between
    their probabilities."""
    import shutil
    from unittest import mock

    from prepare.models import _onnx
    from prepare.predict import SlipPredictor

    plain = d / "plain-layout"
    plain.mkdir()
    shutil.copy(folder / "card.json", plain / "card.json")
    with mock.patch.object(_onnx, "_hot_path_next", lambda nodes, n: None):
        (plain / "model.onnx").write_bytes(_onnx.to_onnx(pipe, len(rows[0])))
    preds = {"ours": SlipPredictor.load(folder), "plain": SlipPredictor.load(plain)}
    feeds = [r.astype(np.float32) for r in rows[:300]]

    def call(pred, k):
        pred._in[0] = feeds[k % len(feeds)]
        t0 = time.perf_counter()
        pred.session.run_with_iobinding(pred._io)
        return time.perf_counter() - t0, float(pred._probs[0, 1])

    out = {name: ([call(p, k)[0] for k in range(len(feeds))], []) for name, p in preds.items()}
    due = time.perf_counter()
    for k in range(150):
        for name, p in preds.items():
            due += 0.020
            while time.perf_counter() < due:
                pass
            out[name][1].append(call(p, k)[0])
    diff = max(
        abs(call(preds["ours"], k)[1] - call(preds["plain"], k)[1]) for k in range(len(feeds))
    )
    res = {
        name: (np.median(w) * 1e3, np.median(c) * 1e3, np.percentile(c, 90) * 1e3)
        for name, (w, c) in out.items()
    }
    return {**res, "diff": diff}


def robot_side(folder: Path, t: np.ndarray, x: np.ndarray, d: Path) -> dict:
    """Per-sample latencies [ms] and tick flags (the pushes that completed a model-clock tick;
    the others do no model work), measured in a fresh, lean process: ``warm-up`` (the first
    pass, reported apart), ``passes`` (five more, back to back), ``sleep`` and ``spin`` (1,000
    samples at the log's own 50 Hz, the process sleeping or spinning between them); ``stalls``
    [ms]: the gaps over 50 us in one second of a loop that only reads the clock, just before."""
    np.save(d / "t.npy", t)
    np.save(d / "x.npy", x)
    env = os.environ | {"PYTHONPATH": str(ROOT / "backend")}
    subprocess.run(
        [
            sys.executable,
            "-c",
            ROBOT,
            str(d / "t.npy"),
            str(d / "x.npy"),
            str(folder),
            str(d / "lat.npz"),
        ],
        check=True,
        env=env,
    )
    z = np.load(d / "lat.npz")
    runs = [(z[f"lat{i}"], z[f"ticked{i}"]) for i in range(8)]
    return {
        "warm-up": runs[0],
        "passes": runs[1:6],
        "sleep": runs[6],
        "spin": runs[7],
        "stalls": z["stalls"],
    }


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--train-minutes",
        type=int,
        default=3,
        help="length of the simulated walk the model learns from (a longer one "
        "grows bigger trees; default 3)",
    )
    ap.add_argument(
        "--family",
        choices=("default", "forest"),
        default="default",
        help="the fast preset's model as it is (boosting) or its forest of "
        "before issue 17, with the tree-layout figures (default: default)",
    )
    args = ap.parse_args()
    minutes, family = args.train_minutes, args.family
    from prepare.ingest import read_log
    from prepare.predict import SlipPredictor
    from prepare.simulate import simulate

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        folder, sk = model_folder(d, minutes, family)
        if "forest" in sk.named_steps:
            sk.named_steps["forest"].set_params(n_jobs=1)
        walk = read_log(simulate(minutes=5, seed=77, out_dir=d, stem="walk").mcap)
        t, x = np.asarray(walk.stamps_ns), np.asarray(walk.values)
        measured = robot_side(folder, t, x, d)
        pred = SlipPredictor.load(folder)
        rows, ps = [], []
        for k in range(len(t)):
            out = pred.push(int(t[k]), x[k])
            if out.p_slip is not None and (
                not rows or not np.array_equal(pred.features(), rows[-1])
            ):
                rows.append(pred.features().copy())
                ps.append(float(pred._probs[0, 1]))  # the model's vote share, before the map
                if pred._cal is not None:  # and the map is the card's, applied as trained
                    assert out.p_slip == pred._cal.one(ps[-1])
        base = []
        for row in rows[:500]:
            t0 = time.perf_counter()
            sk.predict_proba(row[None].astype(np.float64))
            base.append(time.perf_counter() - t0)
        base_ms = np.array(base) * 1e3
        # the vote shares are compared: ours then maps them through the card's calibration
        # (issue 29, checked above), whose steep steps would magnify float32's 1e-7 into 1e-4
        diff = np.abs(np.array(ps) - sk.predict_proba(np.array(rows, np.float64))[:, 1]).max()
        parts = _parts(pred, rows, t, x)
        lay = layouts(folder, sk, rows, d) if family == "forest" else None
    report(sk, pred, t, measured, base_ms, parts, lay, diff, len(rows), minutes)


def _describe(sk) -> str:
    if "forest" in sk.named_steps:
        forest = sk.named_steps["forest"]
        nodes = sum(e.tree_.node_count for e in forest.estimators_)
        depth = np.median([e.tree_.max_depth for e in forest.estimators_])
        return (
            f"forest of {forest.n_estimators} trees ({nodes:,} nodes, median tree depth {depth:g})"
        )
    hgb = sk.named_steps["hgb"]
    leaves = sum(int(tree.nodes["is_leaf"].sum()) for (tree,) in hgb._predictors)
    return f"gradient boosting, {hgb.n_iter_} trees ({leaves:,} leaves)"


def _p(a: np.ndarray, q: float) -> str:
    return f"{np.percentile(a, q):.3f}"


def report(sk, pred, t, measured, base_ms, parts, lay, diff, n_rows, minutes) -> None:
    passes = measured["passes"]
    lat_ms = np.concatenate([p[0] for p in passes])
    ticked = np.concatenate([p[1] for p in passes])
    print(
        f"model: {_describe(sk)}, trained on a {minutes}-minute walk, "
        f"{len(pred.spec.columns)} features, {len(t)} samples at 50 Hz, 5 passes back to "
        "back after one warm-up pass"
    )
    print(
        f"ours: push + p_slip per sample     p50 {_p(lat_ms, 50)} ms   "
        f"p99 {_p(lat_ms, 99)} ms   (paper: 10 ms a prediction)"
    )
    print(
        "  p99 of each pass: "
        + ", ".join(_p(p[0], 99) for p in passes)
        + f" ms (warm-up pass: {_p(measured['warm-up'][0], 99)}); samples over 0.1 ms: "
        f"{(lat_ms > 0.1).mean():.2%}"
    )
    # a push without a tick runs a few microseconds of Python and no model: its tail is the
    # machine's (preemption, a loaded host), not the predictor's
    print(
        f"  pushes with a model tick p99 {_p(lat_ms[ticked], 99)} ms; pushes without one "
        f"(no model work) p50 {_p(lat_ms[~ticked], 50)} ms, p99 {_p(lat_ms[~ticked], 99)} ms"
    )
    # at the log's own rate the caches have gone cold by the next sample (on this VM even
    # when the process spins between samples), which back-to-back passes do not show
    for how, doing in (("sleep", "sleeping"), ("spin", "spinning")):
        lat, tk = measured[how]
        print(
            f"  at 50 Hz, {doing} between samples: all p50 {_p(lat, 50)} p99 {_p(lat, 99)} "
            f"ms; with a tick p50 {_p(lat[tk], 50)} p99 {_p(lat[tk], 99)} ms; without "
            f"p50 {_p(lat[~tk], 50)} ms"
        )
    print(
        f"scikit-learn predict_proba, 1 row  p50 {np.percentile(base_ms, 50):.3f} ms   "
        f"p99 {np.percentile(base_ms, 99):.3f} ms   (n_jobs=1)"
    )
    print("per model-clock tick: " + ", ".join(f"{k} {v:.3f} ms" for k, v in parts.items()))
    for name, what in (("ours", "busier child next (ours)"), ("plain", "skl2onnx's layout")):
        if lay is None:
            break
        warm, cold, cold90 = lay[name]
        print(
            f"  the forest alone, {what}: back to back {warm:.3f} ms; every 20 ms p50 "
            f"{cold:.3f} p90 {cold90:.3f} ms"
        )
    if lay is not None:
        print(f"  the two layouts' probabilities differ by at most {lay['diff']:.1e}")
    gaps = measured["stalls"]
    print(
        f"host: in 1 s of a loop that only reads the clock, {len(gaps)} stalls over 0.05 ms "
        f"(median {np.median(gaps) if len(gaps) else 0:.3f} ms), {gaps.sum() / 1e3:.1%} of "
        "the time"
    )
    print(
        f"ratio at p50: {np.percentile(base_ms, 50) / np.percentile(lat_ms, 50):.0f}x faster, "
        f"at p99: {np.percentile(base_ms, 99) / np.percentile(lat_ms, 99):.0f}x; "
        f"max |p_ours - p_sklearn| = {diff:.1e} over {n_rows} ticks (must be <= 1e-5)"
    )


if __name__ == "__main__":
    main()
