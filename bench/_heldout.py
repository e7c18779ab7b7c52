"""The simulated logs of the detection benchmark: development sets and held-out sets.

Each log is 2.5 minutes on mixed ground with realistic sensors, the odometry condition forced
in turn (none, noisy, exact); every other parameter (sensors, gait, world) is drawn from the
seed. Cached in bench/out/.

* Development, used to choose the detector and its operating point: trot seeds 900-911
  (30 minutes), walk seeds 950-955 (15 minutes).
* Held out, never run while developing: trot seeds 7001-7024 (60 minutes; held out since
  issue 16), walk seeds 8101-8112 (30 minutes; drawn for issue 28, when the second walking
  controller came, and first simulated for its report).
* Fresh: trot seeds 7101-7112, walk seeds 8201-8206 (45 minutes), drawn after issue 28's
  detector was final. Its development looked at the held-out set's per-condition figures
  once (that no single speed suited noisy odometry and none, which led to the noise floor),
  so the held-out set is no longer wholly unseen; the fresh set is, and `bench/detect.py
  --fresh` reports on it.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault(
    "MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" / "menagerie")
)
CACHE = Path(__file__).resolve().parent / "out"
# the simulator's log version in the cache's names: 2 added the body IMU (/imu), so a log
# simulated before it is simulated again, not read without one
SIM_VERSION = 2
CONDITIONS = ("none", "noisy", "exact")
MINUTES = 2.5
HELD_OUT = {"trot": tuple(range(7001, 7025)), "walk": tuple(range(8101, 8113))}
DEVELOPMENT = {"trot": tuple(range(900, 912)), "walk": tuple(range(950, 956))}
FRESH = {"trot": tuple(range(7101, 7113)), "walk": tuple(range(8201, 8207))}


def _stem(seed: int, cond: str, controller: str, kind: str) -> str:
    ctl = "" if controller == "trot" else f"_{controller}"
    return f"{kind}{ctl}_seed{seed}_{cond}_{MINUTES:g}min_v{SIM_VERSION}"


def logs(sets: dict[str, tuple[int, ...]], kind: str) -> list[tuple[Path, Path, str, str]]:
    """(mcap, truth, odometry condition, controller) of every log, simulating what is missing."""
    from prepare.simulate import simulate

    CACHE.mkdir(exist_ok=True)
    out = []
    for controller, seeds in sets.items():
        for k, seed in enumerate(seeds):
            cond = CONDITIONS[k % 3]
            stem = _stem(seed, cond, controller, kind)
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
    return logs({c: HELD_OUT[c] for c in controllers}, "heldout")


def development_logs(controllers: tuple[str, ...] = ("trot", "walk")):
    """Every development log of ``controllers``."""
    return logs({c: DEVELOPMENT[c] for c in controllers}, "dev")


def fresh_logs(controllers: tuple[str, ...] = ("trot", "walk")):
    """Every fresh log of ``controllers`` (see the module's note)."""
    return logs({c: FRESH[c] for c in controllers}, "fresh")


if __name__ == "__main__":
    import sys

    which = {"--dev": development_logs, "--fresh": fresh_logs}.get(
        next((a for a in sys.argv[1:] if a.startswith("--")), ""), heldout_logs
    )
    ctl = tuple(a for a in sys.argv[1:] if not a.startswith("--")) or ("trot", "walk")
    for m, _, c, k in which(ctl):
        print(m.name, c, k, flush=True)
