"""Demo benchmark: seconds from ``prepare serve`` on an empty data folder until each of the
demo's runs is listed (``GET /api/runs``), and its items with it. Target: the first run
within about 30 s on this 2-core machine.

Baseline in the same run: simulating the demo's first part alone, in this process (the part
of the wait no server can skip); the ratio says what serving, ingest and the job queue add.
The demo's seeds are fixed (``prepare.jobs.DEMO_PARTS``): this measures speed, not quality.
Run: ``.venv/bin/python bench/demo.py``.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault(
    "MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" / "menagerie")
)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "backend"))


def listed(timeout_s: float = 600.0) -> dict[str, float]:
    """File name -> seconds from the server's start until the run was listed."""
    import httpx

    from prepare.jobs import DEMO_PARTS

    d = tempfile.mkdtemp()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PREPARE_DATA_DIR": f"{d}/data", "PREPARE_PORT": str(port)}
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "prepare", "serve"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    seen: dict[str, float] = {}
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as c:
            while True:
                try:
                    r = c.post("/api/auth/demo")
                    r.raise_for_status()
                    break
                except httpx.HTTPError:
                    time.sleep(0.1)
            while len(seen) < len(DEMO_PARTS) and time.perf_counter() - t0 < timeout_s:
                for run in c.get("/api/runs").json()["runs"]:
                    seen.setdefault(run["file_name"], time.perf_counter() - t0)
                time.sleep(0.2)
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    return seen


def main() -> None:
    from prepare.jobs import DEMO_PARTS
    from prepare.simulate import simulate

    seen = listed()
    minutes, seed = DEMO_PARTS[0]
    t = time.perf_counter()
    simulate(minutes=minutes, seed=seed, out_dir=tempfile.mkdtemp(), stem="baseline")
    alone = time.perf_counter() - t
    for name, s in sorted(seen.items(), key=lambda kv: kv[1]):
        print(f"{name}: listed {s:.1f} s after `prepare serve` started")
    first = min(seen.values()) if seen else float("nan")
    print(
        f"baseline, simulating the first part ({minutes:g} min, seed {seed}) alone: {alone:.1f} s"
    )
    print(f"ratio: the first run is listed {first / alone:.2f}x the simulation time (target ~30 s)")


if __name__ == "__main__":
    main()
