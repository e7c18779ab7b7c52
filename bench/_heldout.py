"""The simulated logs of the detection benchmark: development sets and held-out sets.

Each log is 2.5 minutes on mixed ground with realistic sensors, the odometry condition forced
in turn (none, noisy, exact); every other parameter (sensors, gait, world) is drawn from the
seed. Cached in bench/out/.

* Development, used to choose the detector and its operating point: trot seeds 900-911
  (30 minutes), walk seeds 950-955 (15 minutes); and without odometry (with the IMU), trot
  seeds 912-923 and walk 956-961 (45 minutes, issue 41).
* Held out, never run while developing: trot seeds 7001-7024 (60 minutes; held out since
  issue 16), walk seeds 8101-8112 (30 minutes; drawn for issue 28, when the second walking
  controller came, and first simulated for its report).
* Fresh: trot seeds 7101-7112, walk seeds 8201-8206 (45 minutes), drawn after issue 28's
  detector was final. Its development looked at the held-out set's per-condition figures
  once (that no single speed suited noisy odometry and none, which led to the noise floor),
  so the held-out set is no longer wholly unseen; the fresh set is, and `bench/detect.py
  --fresh` reports on it.

The Unitree Go1 (``robot="unitree_go1"``, issue 41; the same sensor draws, the walk scaled to
its legs): development trot seeds 960-965 and walk 975-977 (22.5 minutes), held out trot
9001-9012 and walk 9101-9106 (45 minutes), drawn before the Go1 first walked and first
simulated for the issue's report.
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
# more development logs without odometry (issue 41's second attempt at that cell: the 6 of
# DEVELOPMENT were too few to choose on), all of them "none"
DEVELOPMENT_NO_ODOMETRY = {"trot": tuple(range(912, 924)), "walk": tuple(range(956, 962))}
GO1 = "unitree_go1"
GO1_HELD_OUT = {"trot": tuple(range(9001, 9013)), "walk": tuple(range(9101, 9107))}
GO1_DEVELOPMENT = {"trot": tuple(range(960, 966)), "walk": tuple(range(975, 978))}


def _stem(seed: int, cond: str, controller: str, kind: str, robot: str | None = None) -> str:
    ctl = "" if controller == "trot" else f"_{controller}"
    bot = "" if robot is None else "go1_"
    return f"{bot}{kind}{ctl}_seed{seed}_{cond}_{MINUTES:g}min_v{SIM_VERSION}"


def logs(
    sets: dict[str, tuple[int, ...]],
    kind: str,
    robot: str | None = None,
    conditions: tuple[str, ...] = CONDITIONS,
) -> list[tuple[Path, Path, str, str]]:
    """(mcap, truth, odometry condition, controller) of every log, simulating what is missing;
    Spot's unless ``robot`` is the Go1; the conditions in turn."""
    from prepare.simulate import simulate

    CACHE.mkdir(exist_ok=True)
    out = []
    for controller, seeds in sets.items():
        for k, seed in enumerate(seeds):
            cond = conditions[k % len(conditions)]
            stem = _stem(seed, cond, controller, kind, robot)
            mcap = CACHE / f"{stem}.mcap"
            if not mcap.exists():
                simulate(
                    minutes=MINUTES,
                    seed=seed,
                    out_dir=CACHE,
                    stem=stem,
                    odometry=cond,
                    controller=controller,
                    **({} if robot is None else {"robot": robot}),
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


def no_odometry_development_logs(controllers: tuple[str, ...] = ("trot", "walk")):
    """The extra development logs without odometry (with the IMU)."""
    sets = {c: DEVELOPMENT_NO_ODOMETRY[c] for c in controllers}
    return logs(sets, "dev", conditions=("none",))


def go1_heldout_logs(controllers: tuple[str, ...] = ("trot", "walk")):
    """Every held-out Go1 log of ``controllers``."""
    return logs({c: GO1_HELD_OUT[c] for c in controllers}, "heldout", GO1)


def go1_development_logs(controllers: tuple[str, ...] = ("trot", "walk")):
    """Every development Go1 log of ``controllers``."""
    return logs({c: GO1_DEVELOPMENT[c] for c in controllers}, "dev", GO1)


if __name__ == "__main__":
    import sys

    which = {
        "--dev": development_logs,
        "--fresh": fresh_logs,
        "--go1-dev": go1_development_logs,
        "--dev-none": no_odometry_development_logs,
        "--go1": go1_heldout_logs,
    }.get(next((a for a in sys.argv[1:] if a.startswith("--")), ""), heldout_logs)
    ctl = tuple(a for a in sys.argv[1:] if not a.startswith("--")) or ("trot", "walk")
    for m, _, c, k in which(ctl):
        print(m.name, c, k, flush=True)
