"""The review budget (PREPARE_MIN_EFFORT_REDUCTION): what it costs and what it saves, at the
stance detector's default operating point, per odometry condition and pooled.

``--choose`` runs on the development logs (trot seeds 900-911, walk 950-955): the default is the
highest budget of the grid whose items keep the pooled share of events within 0.02 of no budget
(the budget should bind where the detector floods, not where it works). Without it, on the
held-out logs (trot 7001-7024, walk 8101-8112), never used for the choice; ``--fresh`` the
fresh ones; ``--go1`` the Unitree Go1's (development 960-965/975-977, held out 9001-9012/
9101-9106). Effort reduction is pooled over frames; intervals Wilson 95% over events.
Run: ``.venv/bin/python bench/budget.py [--choose | --fresh]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detect import LABELS, _cell, _counts, _default_items, _groups, _load  # noqa: E402

BUDGETS = (0.0, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8)
LOSS = 0.02  # the most pooled event share a default budget may cost on development logs


def _table(logs: list[dict], items: list[list]) -> dict[float, dict]:
    """Per budget: the pooled ER, all-event share and long-event share, and the held count."""
    from prepare.detect._budget import within_budget

    out = {}
    for budget in BUDGETS:
        kept = [within_budget(g["arrays"].tick_t_ns, it, budget) for g, it in zip(logs, items)]
        counts = [_counts(g, first) for g, (first, _) in zip(logs, kept)]
        rows = {}
        for label, sel in _groups(logs):
            f, i, hit, hit_long = np.sum([counts[k] for k in sel], axis=0)
            n = sum(len(logs[k]["slips"]) for k in sel)
            n_long = sum(int(logs[k]["long"].sum()) for k in sel)
            held = sum(len(kept[k][1]) for k in sel)
            rows[label] = (1 - i / f, hit, n, hit_long, n_long, held)
        out[budget] = rows
    return out


def main() -> None:
    from prepare.detect import score_arrays
    from prepare.settings import Settings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--choose", action="store_true", help="choose the default on dev logs")
    ap.add_argument("--fresh", action="store_true", help="the fresh logs, not the held-out")
    ap.add_argument("--go1", action="store_true", help="the Unitree Go1's logs, not Spot's")
    args = ap.parse_args()
    which = "dev" if args.choose else "fresh" if args.fresh else "heldout"
    if args.go1:
        which = "go1-dev" if args.choose else "go1"
    t0 = time.perf_counter()
    logs = _load(which)
    scores = [score_arrays(g["arrays"], "stance", g["run"].model_clock_ns)[1] for g in logs]
    items = [_default_items(g, sc) for g, sc in zip(logs, scores)]
    table = _table(logs, items)
    print(f"== review budget on the {LABELS[which]} logs ({len(logs)} logs, stance default)")
    for label, _sel in _groups(logs):
        print(f"  {label}")
        for budget, rows in table.items():
            er, hit, n, hit_long, n_long, held = rows[label]
            print(
                f"    budget {budget:<4}  ER {er:.3f}  all {_cell(hit, n)} of {n:<4} "
                f"long {_cell(hit_long, n_long)} of {n_long:<4} held {held}"
            )
    pooled = {b: rows[_groups(logs)[0][0]] for b, rows in table.items()}
    base = pooled[0.0][1] / max(pooled[0.0][2], 1)
    ok = [b for b, r in pooled.items() if r[1] / max(r[2], 1) >= base - LOSS]
    print(f"\nhighest budget within {LOSS} of no budget's pooled event share: {max(ok)}")
    print(f"the app's default: {Settings().min_effort_reduction}")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
