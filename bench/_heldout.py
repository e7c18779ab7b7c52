"""The held-out simulated logs of the detection benchmark.

Seeds 7001-7024 were never run while the detector was developed (development used seeds
900-911); their parameter draws (sensors, gait, world) come from the seed. Each log is
2.5 minutes on mixed ground, 60 minutes in all, the odometry condition forced in turn:
none, noisy, exact (8 logs, 20 minutes each). Cached in bench/out/.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault(
    "MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" / "menagerie")
)
CACHE = Path(__file__).resolve().parent / "out"
HELD_OUT_SEEDS = tuple(range(7001, 7025))
CONDITIONS = ("none", "noisy", "exact")
MINUTES = 2.5


def heldout_logs() -> list[tuple[Path, Path, str]]:
    """(mcap, truth, odometry condition) of every held-out log, simulating what is missing."""
    from prepare.simulate import simulate

    CACHE.mkdir(exist_ok=True)
    out = []
    for k, seed in enumerate(HELD_OUT_SEEDS):
        cond = CONDITIONS[k % 3]
        stem = f"heldout_seed{seed}_{cond}_{MINUTES:g}min"
        mcap = CACHE / f"{stem}.mcap"
        if not mcap.exists():
            simulate(minutes=MINUTES, seed=seed, out_dir=CACHE, stem=stem, odometry=cond)
        out.append((mcap, CACHE / f"{stem}.truth.npz", cond))
    return out


if __name__ == "__main__":
    for m, _, c in heldout_logs():
        print(m.name, c, flush=True)
