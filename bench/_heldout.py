"""The simulated logs of the detection benchmark: development sets and held-out sets.

Each log is 2.5 minutes on mixed ground with realistic sensors, the odometry condition forced
in turn (none, noisy, exact); every other parameter (sensors, gait, world) is drawn from the
seed. Cached in bench/out/.

* Development, used to choose the detector and its operating point: trot seeds 900-911
  (30 minutes), walk seeds 950-955 (15 minutes).
* Held out, never run while developing: trot seeds 7001-7024 (60 minutes; held out since
  issue 16), walk seeds 8101-8112 (30 minutes; drawn for issue 28, when the second walking
  controller came, and first simulated for its report).
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault(
    "MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" / "menagerie")
)
CACHE = Path(__file__).resolve().parent / "out"
CONDITIONS = ("none", "noisy", "exact")
MINUTES = 2.5
HELD_OUT = {"trot": tuple(range(7001, 7025)), "walk": tuple(range(8101, 8113))}
DEVELOPMENT = {"trot": tuple(range(900, 912)), "walk": tuple(range(950, 956))}
HELD_OUT_SEEDS = HELD_OUT["trot"]  # the name bench/train.py reads


def _stem(seed: int, cond: str, controller: str, held_out: bool) -> str:
    kind = "heldout" if held_out else "dev"
    ctl = "" if controller == "trot" else f"_{controller}"
    return f"{kind}{ctl}_seed{seed}_{cond}_{MINUTES:g}min"


def logs(sets: dict[str, tuple[int, ...]], held_out: bool) -> list[tuple[Path, Path, str, str]]:
    """(mcap, truth, odometry condition, controller) of every log, simulating what is missing."""
    from prepare.simulate import simulate

    CACHE.mkdir(exist_ok=True)
    out = []
    for controller, seeds in sets.items():
        for k, seed in enumerate(seeds):
            cond = CONDITIONS[k % 3]
            stem = _stem(seed, cond, controller, held_out)
            mcap = CACHE / f"{stem}.mcap"
            if not mcap.exists():
                simulate(
                    minutes=MINUTES,
                    seed=seed,
                    out_dir=CACHE,
                    stem=stem,
                    odometry=cond,
                    controller=controller,
                )
            out.append((mcap, CACHE / f"{stem}.truth.npz", cond, controller))
    return out


def heldout_logs(controllers: tuple[str, ...] = ("trot", "walk")):
    """Every held-out log of ``controllers``."""
    return logs({c: HELD_OUT[c] for c in controllers}, held_out=True)


def development_logs(controllers: tuple[str, ...] = ("trot", "walk")):
    """Every development log of ``controllers``."""
    return logs({c: DEVELOPMENT[c] for c in controllers}, held_out=False)


if __name__ == "__main__":
    import sys

    which = development_logs if "--dev" in sys.argv else heldout_logs
    ctl = tuple(a for a in sys.argv[1:] if not a.startswith("--")) or ("trot", "walk")
    for m, _, c, k in which(ctl):
        print(m.name, c, k, flush=True)
