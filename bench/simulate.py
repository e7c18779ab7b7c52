"""Simulator benchmark: simulated seconds per wall second, beside bare MuJoCo stepping.

In one run: the same world stepped with constant targets and no controller, sensors or
truth (the ceiling), our walk in one process, and ``simulate`` with two processes.
Also prints the slip share of a few seeds on the default mixed ground.
Run: ``./dev bench`` or ``.venv/bin/python bench/simulate.py``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

os.environ.setdefault(
    "MENAGERIE_ROOT", os.path.join(os.path.dirname(__file__), "..", "..", "shared", "menagerie")
)


def bare_mujoco(seconds: float) -> float:
    import mujoco

    from prepare.simulate._params import Scale
    from prepare.simulate._physics import TIMESTEP_S, _reset, build_world

    model, spot, _ = build_world("mixed", 50, np.random.default_rng(0))
    data = mujoco.MjData(model)
    _reset(model, data, spot, Scale(), x=0, y=0)
    data.ctrl[spot.actuator] = spot.home_qpos()[spot.qpos_adr]
    start = time.perf_counter()
    for _ in range(int(seconds / TIMESTEP_S)):
        mujoco.mj_step(model, data)
    return seconds / (time.perf_counter() - start)


def our_walk(seconds: float) -> float:
    from prepare.simulate._physics import run_walk

    start = time.perf_counter()
    run_walk(seconds=seconds, seed=0)
    return seconds / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    from prepare.robot.spot import model_source
    from prepare.simulate import simulate

    print(f"Spot model: {model_source()}; {os.cpu_count()} cores")
    bare = bare_mujoco(args.seconds)
    ours = our_walk(args.seconds)
    with tempfile.TemporaryDirectory() as d:
        start = time.perf_counter()
        res = simulate(minutes=4, seed=0, out_dir=d, jobs=2)
        parallel = 240 / (time.perf_counter() - start)
        shares = [
            simulate(minutes=3, seed=s, out_dir=d, jobs=2).slip_share for s in range(1, args.seeds)
        ] + [res.slip_share]
    print(f"bare mj_step (no controller)      {bare:6.1f} sim s / wall s   1.00x")
    print(f"our walk, 1 process               {ours:6.1f} sim s / wall s   {ours / bare:.2f}x bare")
    print(
        f"simulate(), 2 processes (4 min)   {parallel:6.1f} sim s / wall s   "
        f"{parallel / bare:.2f}x bare (incl. writing the MCAP)"
    )
    print(
        f"slip share, mixed ground, {len(shares)} seeds: "
        + ", ".join(f"{s:.2%}" for s in shares)
        + f"  (mean {np.mean(shares):.2%})"
    )


if __name__ == "__main__":
    main()
