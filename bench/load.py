"""Load benchmark: 20 simulated annotators pull items and submit labels for a fixed time
against a real `prepare serve` on loopback; throughput and p50/p99 latency of next-item and
submit, and a check that no item was ever held by two annotators at once.

Baseline in the same run: ``GET /api/health`` (the server's floor per request).
Run: ``.venv/bin/python bench/load.py [--seconds 20]``.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MENAGERIE_ROOT", str(Path(__file__).resolve().parents[2] / "shared" /
                                            "menagerie"))
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
ANNOTATORS = 20


def _setup(d: Path):
    from helpers import token

    from prepare.db import connect
    from prepare.ingest import ingest_file
    from prepare.jobs import detect_and_queue
    from prepare.settings import Settings
    from prepare.simulate import simulate

    s = Settings(data_dir=d / "data")
    db = connect(s, migrate=True)
    log = simulate(minutes=15, seed=12, out_dir=d)
    run = ingest_file(db, s, log.mcap).run
    detect_and_queue(db, s, run.id)
    items = db.execute("SELECT COUNT(*) FROM items").fetchone()[0]
    return s, token(s), items


def main() -> None:
    import httpx

    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        s, tok, items = _setup(Path(tmp))
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            port = sock.getsockname()[1]
        env = {**os.environ, "PREPARE_DATA_DIR": str(s.data_dir), "PREPARE_PORT": str(port),
               "PREPARE_DEMO": "false", "PREPARE_RETRAIN_AFTER_LABELS": "0"}
        proc = subprocess.Popen([sys.executable, "-m", "prepare", "serve", "--no-worker"],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        url = f"http://127.0.0.1:{port}"
        try:
            for _ in range(300):
                try:
                    httpx.get(url + "/api/health", timeout=1)
                    break
                except httpx.HTTPError:
                    time.sleep(0.1)
            report = _run(url, tok, args.seconds)
        finally:
            proc.terminate()
            proc.wait(timeout=20)
    _print(report, items, args.seconds)


def _run(url: str, tok: str, seconds: float) -> dict:
    import httpx

    lat = {"health": [], "next": [], "submit": []}
    held: dict[int, str] = {}
    clash = []
    lock = threading.Lock()
    stop = time.monotonic() + seconds

    def annotator(k: int) -> None:
        name = f"annotator{k}"
        with httpx.Client(base_url=url, timeout=30,
                          headers={"Authorization": f"Bearer {tok}"}) as h:
            while time.monotonic() < stop:
                t0 = time.perf_counter()
                h.get("/api/health")
                lat["health"].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                item = h.post("/api/queue/next", json={"annotator": name}).json()["item"]
                lat["next"].append(time.perf_counter() - t0)
                if item is None:
                    break
                with lock:
                    if item["id"] in held:
                        clash.append(item["id"])
                    held[item["id"]] = name
                with lock:     # given back as the submit leaves, before the server frees it
                    held.pop(item["id"], None)
                t0 = time.perf_counter()
                r = h.post("/api/labels", json={"annotator": name, "item_id": item["id"],
                                                "verdict": "no_slip"})
                lat["submit"].append(time.perf_counter() - t0)
                assert r.status_code == 201, r.text

    threads = [threading.Thread(target=annotator, args=(k,)) for k in range(ANNOTATORS)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return {"lat": lat, "clash": clash, "wall": time.perf_counter() - t0}


def _print(rep: dict, items: int, seconds: float) -> None:
    def ms(v, q):
        return np.percentile(np.array(v) * 1e3, q) if v else float("nan")

    lat = rep["lat"]
    print(f"{ANNOTATORS} annotators for up to {seconds:g} s over {items} queued items "
          f"(ran {rep['wall']:.1f} s)")
    for name in ("health", "next", "submit"):
        print(f"{name:8s} {len(lat[name]):6d} requests  {len(lat[name]) / rep['wall']:7.1f}/s  "
              f"p50 {ms(lat[name], 50):6.1f} ms  p99 {ms(lat[name], 99):6.1f} ms")
    print(f"labels/s {len(lat['submit']) / rep['wall']:.1f}; next-item p99 vs health p99: "
          f"{ms(lat['next'], 99) / ms(lat['health'], 99):.1f}x; target p99 <= 50 ms; items held "
          f"by two annotators at once: {len(rep['clash'])}")


if __name__ == "__main__":
    main()
