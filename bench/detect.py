"""Detection benchmark: speed beside scikit-learn's IsolationForest alone, and coverage of
true slip events against effort reduction on held-out simulated logs with realistic sensors.

Speed: our whole detection of a 30-minute run (cues, scoring, windows, the trade-off curve,
storing items) beside ``IsolationForest(n_estimators=100).fit(X)`` + ``score_samples(X)`` on
the same standardised 36 signals, in the same run. Target <= 1.5x.

Quality: the 36 held-out logs of ``bench/_heldout.py`` of both walking controllers (trot
seeds 7001-7024, walk seeds 8101-8112; 90 minutes, a third per odometry condition), never
used while developing the detector, which was chosen on trot seeds 900-911 and walk seeds
950-955 (``--choose`` prints those and the speed that holds 95% of their events). An event
(a run of slip samples of the truth) is covered when it overlaps an item; its length is its
last stamp minus its first plus one 20 ms sample. One operating point applies to every log,
as in the app (a speed for ``stance``, a share of ticks for the others); effort reduction is
pooled over all frames. Intervals are Wilson 95% over events. First the defaults (what a
newcomer meets), then each detector's curve, pooled and per controller, odometry condition
and cell; then the recall rule on half the logs applied to the other half, and the audited
recall's interval over redrawn audits.
Run: ``./dev bench`` or ``.venv/bin/python bench/detect.py [--minutes 30] [--skip-speed]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _heldout import (  # noqa: E402
    CACHE,
    SIM_VERSION,
    development_logs,
    fresh_logs,
    go1_development_logs,
    go1_heldout_logs,
    heldout_logs,
    no_odometry_development_logs,
)

LABELS = {
    "dev": "development",
    "heldout": "held-out",
    "fresh": "fresh",
    "go1-dev": "Go1 development",
    "go1": "Go1 held-out",
    "dev-none": "development (no odometry)",
}
SETS = {
    "dev": development_logs,
    "fresh": fresh_logs,
    "heldout": heldout_logs,
    "go1-dev": go1_development_logs,
    "go1": go1_heldout_logs,
    "dev-none": no_odometry_development_logs,
}

GRID = np.concatenate([[0.0], np.geomspace(0.001, 0.45, 70)])
SPEEDS = np.geomspace(0.02, 1.5, 60)  # the stance cue's operating points [m/s]
MAX_ITEM_NS = 3_000_000_000  # PREPARE_MAX_ITEM_S's default
LONG_NS = 100_000_000
SAMPLE_NS = 20_000_000
EFFORTS = (0.6, 0.7, 0.8, 0.9)
COVERAGES = (0.90, 0.95, 0.99)


def sim(minutes: float, seed: int, odometry: str = "noisy") -> Path:
    from prepare.simulate import simulate

    CACHE.mkdir(exist_ok=True)
    cond = "" if odometry == "noisy" else f"_{odometry}"
    stem = f"bench_speed_seed{seed}_{minutes:g}min{cond}_v{SIM_VERSION}"
    mcap = CACHE / f"{stem}.mcap"
    if not mcap.exists():
        simulate(minutes=minutes, seed=seed, out_dir=CACHE, stem=stem, odometry=odometry)
    return mcap


def speed(minutes: float, odometry: str = "noisy") -> None:
    from sklearn.ensemble import IsolationForest

    from prepare.db import connect
    from prepare.detect import detect_run
    from prepare.detect._scorers import _standardise
    from prepare.ingest import ingest_file, load_arrays
    from prepare.robot.spot import load_spot
    from prepare.settings import Settings

    mcap = sim(minutes, 1, odometry)
    with tempfile.TemporaryDirectory() as d:
        settings = Settings(data_dir=Path(d))
        db = connect(settings, migrate=True)
        run = ingest_file(db, settings, mcap).run
        x = _standardise(np.asarray(load_arrays(settings.data_dir, run).tick_values))
        load_spot()  # a worker loads the Spot model once per process, not per run
        results, forest = {}, []
        for _ in range(3):  # best of 3: this host's load comes and goes
            t0 = time.perf_counter()
            IsolationForest(n_estimators=100, random_state=0, n_jobs=1).fit(x).score_samples(x)
            forest.append(time.perf_counter() - t0)
            for name in ("paper", "stance"):
                t0 = time.perf_counter()
                det = detect_run(db, settings, run.id, detector=name)
                sec = time.perf_counter() - t0
                results[name] = (min(sec, results.get(name, (sec,))[0]), det)
    base = min(forest)
    print(
        f"run: {minutes:g} min, {run.samples} raw samples, {run.model_samples} model-clock "
        f"ticks (realistic sensors and an IMU, odometry {odometry}), best of 3"
    )
    print(f"IsolationForest fit+score alone      {base:6.2f} s   1.00x")
    for name, (sec, det) in results.items():
        print(
            f"our detection, {name:<7} (whole)     {sec:6.2f} s   {sec / base:.2f}x  "
            f"({len(det.items)} items, effort reduction {det.effort_reduction:.1%})"
        )


def _load(which: str = "heldout") -> list[dict]:
    from prepare.db import connect
    from prepare.detect import events
    from prepare.ingest import ingest_file, load_arrays
    from prepare.settings import Settings
    from prepare.simulate import load_truth

    d = tempfile.mkdtemp()
    settings = Settings(data_dir=Path(d))
    db = connect(settings, migrate=True)
    logs = []
    for mcap, truth_path, cond, controller in SETS[which]():
        run = ingest_file(db, settings, mcap).run
        arrays = load_arrays(settings.data_dir, run)
        truth = load_truth(truth_path)
        slips = events(truth["stamp_ns"], truth["slip"])
        length = np.array([b - a + SAMPLE_NS for a, b in slips], np.int64)
        logs.append(
            {
                "run": run,
                "arrays": arrays,
                "slips": slips,
                "long": length >= LONG_NS,
                "cond": cond,
                "controller": controller,
                "cell": f"{'go1 ' if run.robot != 'boston_dynamics_spot' else ''}"
                f"{controller}/{cond}",
            }
        )
    return logs


def _items(log: dict, scores: np.ndarray, detector: str, **op) -> list:
    """The review items detection makes at one operating point (split as the app splits)."""
    from prepare.detect import detector_items

    a, run = log["arrays"], log["run"]
    return detector_items(
        a.tick_t_ns,
        a.tick_valid,
        scores,
        detector,
        start_ns=run.start_ns,
        end_ns=run.end_ns,
        max_item_ns=MAX_ITEM_NS,
        **op,
    )


def _counts(log: dict, items: list) -> tuple[float, float, float, float]:
    """frames, frames in items, events covered, long events covered."""
    from prepare.detect import covered, inside

    ticks = log["arrays"].tick_t_ns
    hit = covered(log["slips"], items)
    return len(ticks), float(inside(ticks, items).sum()), hit.sum(), hit[log["long"]].sum()


def _curve(log: dict, scores: np.ndarray, detector: str) -> np.ndarray:
    """Per point of the detector's grid (speeds for a speed, shares for the others)."""
    from prepare.detect import SPEED

    if detector in SPEED:
        ops = [{"threshold": float(v)} for v in SPEEDS]
    else:
        ops = [{"contamination": float(c)} for c in GRID]
    return np.array([_counts(log, _items(log, scores, detector, **op)) for op in ops], float)


def _oracle(log: dict) -> tuple[float, float]:
    from prepare.detect import inside

    ticks = log["arrays"].tick_t_ns
    w = sorted(
        (a + (b - a) // 2 - 500_000_000, a + (b - a) // 2 + 500_000_000) for a, b in log["slips"]
    )
    merged: list[list[int]] = []
    for a, b in w:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    return float(len(ticks)), float(inside(ticks, [tuple(m) for m in merged]).sum())


def _report(curves: list[np.ndarray], logs: list[dict]) -> dict:
    total = np.sum(curves, axis=0)
    n_all = sum(len(g["slips"]) for g in logs)
    n_long = sum(int(g["long"].sum()) for g in logs)
    return {
        "er": 1 - total[:, 1] / total[:, 0],
        "all": total[:, 2] / max(n_all, 1),
        "long": total[:, 3] / max(n_long, 1),
        "n_all": n_all,
        "n_long": n_long,
        "hits": total[:, 2],
        "hits_long": total[:, 3],
    }


def _cell(hits: float, n: int) -> str:
    from prepare.review import wilson

    if n == 0:
        return "   no events    "
    lo, hi = wilson(hits, n)
    return f"{hits / n:.3f} [{lo:.2f},{hi:.2f}]"


def _at_effort(r: dict, key: str, e: float) -> str:
    ok = r["er"] >= e - 1e-12
    if not ok.any():
        return "       -        "
    i = np.flatnonzero(ok)[np.argmax(r[key][ok])]
    return _cell(r["hits" if key == "all" else "hits_long"][i], r["n_" + key])


def _at_coverage(r: dict, key: str, c: float) -> str:
    ok = r[key] >= c - 1e-12
    return f"{r['er'][ok].max():.3f}" if ok.any() else "  -  "


def _groups(logs: list[dict]) -> list[tuple[str, list[int]]]:
    cells = sorted({g["cell"] for g in logs})
    ctl = sorted({g["controller"] for g in logs})
    conds = sorted({g["cond"] for g in logs})
    out = [("pooled", list(range(len(logs))))]
    out += [(c, [k for k, g in enumerate(logs) if g["controller"] == c]) for c in ctl]
    out += [(f"odometry {c}", [k for k, g in enumerate(logs) if g["cond"] == c]) for c in conds]
    out += [(c, [k for k, g in enumerate(logs) if g["cell"] == c]) for c in cells]
    return out


def defaults(detectors: list[str], logs: list[dict], scores: dict) -> None:
    """What a newcomer meets: each detector at its default operating point, no audits."""
    from prepare.detect import operating_point
    from prepare.detect._budget import within_budget
    from prepare.settings import Settings

    settings = Settings()
    budget = settings.min_effort_reduction
    print(
        "\n== the defaults, no audits (what the first log of a new site gets; review budget "
        f"{budget})"
    )
    for name in detectors:
        c, t = operating_point(settings, name, None, None)
        op = {"contamination": c} if c is not None else {"threshold": t}
        counts = [
            _counts(
                g,
                within_budget(
                    g["arrays"].tick_t_ns, _items(g, scores[name][k], name, **op), budget
                )[0],
            )
            for k, g in enumerate(logs)
        ]
        print(f"  {name} at {op}:")
        for label, sel in _groups(logs):
            f, i, hit, hit_long = np.sum([counts[k] for k in sel], axis=0)
            n = sum(len(logs[k]["slips"]) for k in sel)
            n_long = sum(int(logs[k]["long"].sum()) for k in sel)
            print(
                f"    {label:<18} ER {1 - i / f:.3f}  all {_cell(hit, n)} of {n:<4} "
                f"long {_cell(hit_long, n_long)} of {n_long}"
            )


def under_the_line(logs: list[dict]) -> None:
    """The share of the default's items (budget in force) in which no stance foot passes the
    0.15 m/s slip line: the operating point is a speed above the run's resting noise, below
    the line, so such items exist by design (issue 42 item 4); and how many of those hold a
    true slip."""
    from prepare.detect import covered, score_arrays
    from prepare.detect._budget import within_budget
    from prepare.robot.contact import SLIP_SPEED_MPS
    from prepare.settings import Settings

    budget = Settings().min_effort_reduction
    n = under = under_slip = 0
    for g in logs:
        sig, sc = score_arrays(g["arrays"], "stance", g["run"].model_clock_ns)
        t, fastest = g["arrays"].tick_t_ns, np.nanmax(np.nan_to_num(sig.stance_speed), axis=1)
        items = within_budget(t, _default_items(g, sc), budget)[0]
        for a, b, *_ in items:
            sel = (t >= a) & (t < b)
            n += 1
            if not (fastest[sel] > SLIP_SPEED_MPS).any():
                under += 1
                under_slip += bool(len(g["slips"]) and covered(g["slips"], [(a, b, 0.0)]).any())
    print(
        f"\nitems with no stance foot over the {SLIP_SPEED_MPS} m/s line: {under} of {n} "
        f"({under / max(n, 1):.1%}); {under_slip} of them hold a true slip"
    )


def choose_speed(logs: list[dict], scores: list[np.ndarray], share: float = 0.95) -> float:
    """The highest speed of SPEEDS whose items hold ``share`` of the events, pooled."""
    r = _report([_curve(g, sc, "stance") for g, sc in zip(logs, scores)], logs)
    ok = np.flatnonzero(r["all"] >= share)
    return float(SPEEDS[ok.max()]) if ok.size else float(SPEEDS[0])


def quality(detectors: list[str], logs: list[dict], which: str) -> dict:
    from prepare.detect import score_arrays

    frames, inside_oracle = np.sum([_oracle(g) for g in logs], axis=0)
    seeds = LABELS[which]
    print(
        f"\n{seeds} logs: {len(logs)} ({', '.join(sorted({g['controller'] for g in logs}))}), "
        f"{sum(g['run'].model_samples for g in logs) * 0.06 / 60:.0f} min, "
        f"{sum(len(g['slips']) for g in logs)} slip events, "
        f"{sum(int(g['long'].sum()) for g in logs)} of 100 ms or more"
    )
    print(
        f"oracle (1 s windows centred on every true slip): effort reduction "
        f"{1 - inside_oracle / frames:.3f}"
    )
    scores = {
        name: [score_arrays(g["arrays"], name, g["run"].model_clock_ns)[1] for g in logs]
        for name in detectors
    }
    defaults(detectors, logs, scores)
    for label, sel in _groups(logs):
        part = [logs[k] for k in sel]
        f, i = np.sum([_oracle(g) for g in part], axis=0)
        print(
            f"\n== {label} ({len(part)} logs, {sum(len(g['slips']) for g in part)} "
            f"events, {sum(int(g['long'].sum()) for g in part)} long; oracle ER {1 - i / f:.3f})"
        )
        print(
            "coverage at effort reduction >= "
            + "  ".join(f"{e:<16}" for e in EFFORTS)
            + "| ER at coverage "
            + "  ".join(f"{c:<5}" for c in COVERAGES)
        )
        reports = {}
        for name in detectors:
            r = reports[name] = _report([_curve(logs[k], scores[name][k], name) for k in sel], part)
            for key in ("all", "long"):
                print(
                    f"  {name:<9} {key:<4} "
                    + "  ".join(_at_effort(r, key, e) for e in EFFORTS)
                    + " | "
                    + "  ".join(f"{_at_coverage(r, key, c):<5}" for c in COVERAGES)
                )
        if label == "pooled":
            _curve_table(reports)
    return scores


def _curve_table(reports: dict) -> None:
    """The curves themselves, at every fifth point of each grid (all events)."""
    from prepare.detect import SPEED

    for name, r in reports.items():
        grid = SPEEDS if name in SPEED else GRID
        picks = list(range(0, len(grid), 5))
        unit = "m/s" if name in SPEED else "share"
        print(f"  curve {name:<9} {unit:<5} " + " ".join(f"{grid[k]:.3f}" for k in picks))
        print(f"    {'':<15} ER  " + " ".join(f"{r['er'][k]:.3f}" for k in picks))
        print(f"    {'':<15} cov " + " ".join(f"{r['all'][k]:.3f}" for k in picks))


def _default_items(g: dict, scores: np.ndarray) -> list:
    from prepare.detect import operating_point
    from prepare.settings import Settings

    c, t = operating_point(Settings(), "stance", None, None)
    return _items(g, scores, "stance", contamination=c, threshold=t)


def operating_point(
    logs: list[dict], label: str, shares=(0.03, 0.1, 0.3, 0.5), targets=(0.9, 0.95, 0.98)
) -> None:
    """The recall rule end to end: slips confirmed on every other log
    (every event in an item at the default speed, and those in blind audits drawn at
    ``share`` of the normal windows) choose the speed; the other half, never seen by the
    rule, says what it gives. Also: how fast audits find slips at each share (expected over
    all logs, not one draw)."""
    from prepare.detect import covered, inside, score_arrays
    from prepare.review import choose

    scored = [(g, score_arrays(g["arrays"], "stance", g["run"].model_clock_ns)[1]) for g in logs]
    hours = sum(g["run"].model_samples for g in logs) * 0.06 / 3600
    holding = sum(_slip_windows(g, sc) for g, sc in scored)
    print(
        f"\nblind audits at the default speed: {holding} normal 1 s windows in {hours:.1f} h "
        f"hold a missed slip; audited slips per hour and hours to the {30} the rule needs:"
    )
    print(
        "  "
        + "   ".join(
            f"share {sh}: {sh * holding / hours:.1f}/h, "
            f"{30 / max(sh * holding / hours, 1e-9):.1f} h"
            for sh in shares
        )
    )
    first, second = scored[0::2], scored[1::2]  # both controllers and conditions in each
    print(f"recall rule: confirmed on {len(first)} logs, applied to the other {len(second)}")
    for share in shares:
        slips, strata = [], {}
        for g, sc in first:
            found, st = _confirmed(g, sc, share, np.random.default_rng(0))
            slips, strata = slips + found, {**strata, **st}
        for target in targets:
            op = choose(slips, strata, target=target, min_audited=30)
            line = (
                f"  share {share:<4} target {target}: {sum(s.audited for s in slips)} audited"
                f" slips, effective n {op.effective_n:.0f}: "
            )
            if op.threshold is None:
                print(line + op.why)
                continue
            frames = in_items = events = caught = 0
            for g, sc in second:
                t = g["arrays"].tick_t_ns
                w = _items(g, sc, "stance", threshold=op.threshold)
                frames, in_items = frames + len(t), in_items + int(inside(t, w).sum())
                events += len(g["slips"])
                caught += int(covered(g["slips"], w).sum())
            print(
                line + f"speed {op.threshold:.3f} m/s, estimated recall {op.recall:.3f} (>= "
                f"{op.recall_lower:.3f}); unseen logs: coverage {caught / events:.3f}, "
                f"effort reduction {1 - in_items / frames:.3f}"
            )
    audit_draws(scored, label)


def audit_draws(scored: list, label: str, draws: int = 200, share: float = 0.1) -> None:
    """The dashboard's audited recall against the truth: per log at the default speed,
    ``draws`` redrawn audits at ``share`` of the normal windows and half the items, reviewed
    by the truth; how often the 95% interval holds the true share of slips in items. Audits
    sample whole 1 s windows of normal time, so a slip in a gap between items shorter than a
    window is in no unit: the truth is taken both over the slips the units hold and over
    every slip (those out of reach counted as missed)."""
    from prepare.detect import overlapping
    from prepare.review import normal_windows, sampled_strata, stratified_recall

    held = held_all = total = out_of_reach = events = 0
    for g, sc in scored:
        items, run = _default_items(g, sc), g["run"]
        normal = normal_windows(run.start_ns, run.end_ns, items)
        in_item, in_window = overlapping(g["slips"], items), overlapping(g["slips"], normal)
        reach = (in_item >= 0) | (in_window >= 0)
        events, out_of_reach = events + len(g["slips"]), out_of_reach + int((~reach).sum())
        if not items or not normal or reach.sum() == 0:
            continue
        true = float((in_item >= 0).sum() / reach.sum())
        true_all = float((in_item >= 0).sum() / len(g["slips"]))
        per_item = np.bincount(in_item[in_item >= 0], minlength=len(items))
        per_win = np.bincount(in_window[(in_item < 0) & (in_window >= 0)], minlength=len(normal))
        for seed in range(draws):
            rng = np.random.default_rng([seed, run.id])
            audits = rng.choice(len(normal), max(1, round(share * len(normal))), replace=False)
            rev = rng.choice(len(items), max(1, len(items) // 2), replace=False)
            est = stratified_recall(sampled_strata(per_item, rev, per_win, audits))
            held += est.lower <= true <= est.upper
            held_all += est.lower <= true_all <= est.upper
            total += 1
    print(
        f"\naudited recall at the default speed, {draws} audit draws ({share:.0%} of the normal "
        f"windows, half the items reviewed) on each of {total // draws} {label} logs: the 95% "
        f"interval held the true share of the slips audits can reach in {held} of {total} "
        f"({held / max(total, 1):.1%}), of every slip in {held_all} "
        f"({held_all / max(total, 1):.1%}); {out_of_reach} of {events} slips lie in gaps "
        "shorter than a window, out of reach"
    )


def _slip_windows(g: dict, scores: np.ndarray) -> int:
    """Normal 1 s windows (outside the default items) that hold a slip event."""
    from prepare.detect import covered
    from prepare.review import normal_windows

    run = g["run"]
    normal = normal_windows(run.start_ns, run.end_ns, _default_items(g, scores))
    return sum(bool(covered(g["slips"], [w]).any()) for w in normal)


def _confirmed(g: dict, scores: np.ndarray, share: float, rng) -> tuple[list, dict]:
    """What annotators would confirm, with the strata of review: the events inside the
    default items (every item reviewed), and those in audit windows."""
    from prepare.detect import overlapping
    from prepare.review import ScoredSlip, Stratum, normal_windows

    t, run = g["arrays"].tick_t_ns, g["run"]
    items = _default_items(g, scores)
    normal = normal_windows(run.start_ns, run.end_ns, items)
    picked = sorted(rng.choice(len(normal), int(round(share * len(normal))), replace=False))
    audits = [normal[k] for k in picked]
    in_items, in_audits = overlapping(g["slips"], items), overlapping(g["slips"], audits)
    key_a, key_b = f"{run.id}:anomaly", f"{run.id}:audit"
    strata = {
        key_a: Stratum(len(items), len(items)),
        key_b: Stratum(len(normal), len(audits)),
    }
    out = []
    for (a, b), item, audit in zip(g["slips"], in_items, in_audits):
        if item < 0 and audit < 0:
            continue
        lo, hi = np.searchsorted(t, [a - 500_000_000, b + 500_000_001])  # as the app
        score = float(scores[lo : max(hi, lo + 1)].max())
        key, unit = (key_a, int(item)) if item >= 0 else (key_b, int(audit))
        w = strata[key].units / max(strata[key].reviewed, 1)
        out.append(ScoredSlip(run.id, a, b, score, w, item < 0, key, unit))
    return out, strata


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--skip-speed", action="store_true")
    ap.add_argument(
        "--speed-odometry",
        default="noisy",
        choices=("noisy", "none"),
        help="the speed run's odometry (none: the gyro is the reference)",
    )
    ap.add_argument("--detectors", default="stance,paper,combined,kinematic")
    ap.add_argument(
        "--choose",
        action="store_true",
        help="on the development logs: print the speed that holds 95%% of their events "
        "(how PREPARE_SLIP_CUE_MPS was chosen) and their figures",
    )
    ap.add_argument(
        "--fresh",
        action="store_true",
        help="the fresh logs (drawn after the detector was final) instead of the held-out ones",
    )
    ap.add_argument(
        "--robot",
        default="spot",
        choices=("spot", "go1"),
        help="the simulated robot of the quality logs (go1: the Unitree Go1's sets)",
    )
    args = ap.parse_args()
    go1 = args.robot == "go1"
    if args.choose:
        logs = _load("go1-dev" if go1 else "dev")
        scores = quality(args.detectors.split(","), logs, "go1-dev" if go1 else "dev")
        print(f"\nspeed holding 95% of development events: {choose_speed(logs, scores['stance'])}")
        return
    if not args.skip_speed:
        speed(args.minutes, args.speed_odometry)
    which = "go1" if go1 else "fresh" if args.fresh else "heldout"
    logs = _load(which)
    quality(args.detectors.split(","), logs, which)
    under_the_line(logs)
    operating_point(logs, LABELS[which])


if __name__ == "__main__":
    main()
