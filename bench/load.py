"""Load benchmark: 20 simulated annotators pull items and submit labels for a fixed time
against a real `prepare serve` on loopback; throughput and p50/p99 latency of next-item and
submit, and a check that no item was ever held by two annotators at once.

Each annotator claims an item, looks at it for ``--think`` seconds (uniform in 0.5-1.5 times
that, seeded; default 1 s, several times faster than a person replaying a 1 s window), and
submits. ``--think 0`` is the saturation run: every client sends as fast as answers come,
so latency there is queueing, and throughput the server's capacity. The queue: two simulated
30-minute runs (cached in bench/out), several hundred items.
Baseline in the same run: ``GET /api/health`` (the server's floor per request).

``--import-rows N`` (issue 30 item 6): the same annotators while a lead imports a label CSV
of N rows (``POST /api/labels/import``, a job in the worker, which runs here): the latencies
during the import, the import's own time, then one ``/api/stats``, ``/api/worklist`` and page
of ``/api/labels`` over all those labels. Target: p99 under 200 ms for health and next item.
``--login-spray N`` (issue 43 item 5): health's latency while N wrong log-ins with made-up
names come at once from N addresses (a trusted proxy's X-Forwarded-For), beside health alone
on the same server. Target: p99 under 200 ms with N = 100.
Run: ``.venv/bin/python bench/load.py [--seconds 30] [--think 1] [--import-rows 900000]``,
``.venv/bin/python bench/load.py --login-spray 100``,
``.venv/bin/python bench/load.py --labels 1000000`` (issue 43 item 2: one cold /api/stats over
that many labels, with health's latency meanwhile).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import random
import socket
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
ANNOTATORS = 20


def _setup(d: Path):
    from helpers import token

    from prepare.db import connect
    from prepare.ingest import ingest_file
    from prepare.jobs import detect_and_queue
    from prepare.settings import Settings

    sys.path.insert(0, str(ROOT / "bench"))
    from detect import sim

    s = Settings(data_dir=d / "data")
    db = connect(s, migrate=True)
    for seed in (41, 43):
        run = ingest_file(db, s, sim(30, seed)).run
        detect_and_queue(db, s, run.id)
    items = db.execute("SELECT COUNT(*) FROM items").fetchone()[0]
    return s, token(s), items


def main() -> None:

    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--think", type=float, default=1.0, help="seconds per decision (mean)")
    ap.add_argument("--import-rows", type=int, default=0, help="rows of a label import meanwhile")
    ap.add_argument("--login-spray", type=int, default=0, help="concurrent made-up log-ins")
    ap.add_argument("--labels", type=int, default=0, help="a cold /api/stats over this many")
    args = ap.parse_args()
    if args.login_spray:
        return login_spray(args.login_spray)
    if args.labels:
        return million_labels(args.labels)
    with tempfile.TemporaryDirectory() as tmp:
        s, tok, items = _setup(Path(tmp))
        worker = bool(args.import_rows)  # the import is a job; the annotators need none
        with _server(s.data_dir, worker=worker, PREPARE_RETRAIN_AFTER_LABELS="0") as url:
            importing = _start_import(url, tok, args.import_rows) if args.import_rows else None
            report = _run(url, tok, args.seconds, args.think)
            if importing is not None:
                report["import"] = _finish_import(url, tok, importing)
    _print(report, items, args.seconds, args.think)


def _start_import(url: str, tok: str, rows: int) -> tuple[int, float]:
    """Post an import of ``rows`` labels (wait 0): 1 s no-slip labels of 50 annotators spread
    evenly over every run, as a lab's years of labels would be: (job id, start time)."""
    import httpx

    head = {"Authorization": f"Bearer {tok}"}
    runs = httpx.get(url + "/api/runs", headers=head).json()["runs"]
    lines = []
    for k in range(rows):
        run = runs[k % len(runs)]
        step = (run["end_ns"] - run["start_ns"] - 10**9) * len(runs) // rows
        a = run["start_ns"] + (k // len(runs)) * step
        lines.append(f"{run['id']},{a},{a + 10**9},no_slip,imported{k % 50}\n")
    csv = "run_id,start_ns,end_ns,verdict,annotator\n" + "".join(lines)
    t0 = time.perf_counter()
    r = httpx.post(url + "/api/labels/import?wait=0", content=csv, headers=head, timeout=600)
    assert r.status_code == 202, r.text
    took = time.perf_counter() - t0
    print(f"import of {rows} rows ({len(csv) / 1e6:.1f} MB) queued in {took:.1f} s")
    return r.json()["job"]["id"], t0


def _finish_import(url: str, tok: str, importing: tuple[int, float]) -> dict:
    import httpx

    job_id, t0 = importing
    head = {"Authorization": f"Bearer {tok}"}
    while (job := httpx.get(f"{url}/api/jobs/{job_id}", headers=head).json())["status"] not in (
        "done",
        "failed",
    ):
        time.sleep(0.2)
    out = {
        "status": job["status"],
        "seconds": time.perf_counter() - t0,
        "result": job.get("result"),
    }
    for name, path in (
        ("stats", "/api/stats"),
        ("worklist", "/api/worklist"),
        ("labels page", "/api/labels?run_id=1"),
    ):
        t1 = time.perf_counter()
        r = httpx.get(url + path, headers=head, timeout=600)
        out[name] = (time.perf_counter() - t1, len(r.content), r.status_code)
    return out


def _run(url: str, tok: str, seconds: float, think: float) -> dict:
    """The annotators as asyncio tasks in one thread: 20 client threads fighting over the
    GIL on a 2-core machine added their own queueing to the latencies measured."""
    import asyncio

    import httpx

    lat: dict[str, list[float]] = {"health": [], "next": [], "submit": []}
    when: dict[str, list[float]] = {k: [] for k in lat}  # each request's start, from t0
    held: dict[int, str] = {}
    clash = []
    stop = time.monotonic() + seconds

    start = time.perf_counter()

    async def timed(kind: str, call):
        t0 = time.perf_counter()
        r = await call
        lat[kind].append(time.perf_counter() - t0)
        when[kind].append(t0 - start)
        return r

    async def annotator(k: int, h: httpx.AsyncClient) -> None:
        name = f"annotator{k}"
        rng = random.Random(k)
        await asyncio.sleep(think * rng.random())  # people do not all start in the same ms
        async with h:
            while time.monotonic() < stop:
                await timed("health", h.get("/api/health"))
                r = await timed("next", h.post("/api/queue/next", json={"annotator": name}))
                item = r.json()["item"]
                if item is None:
                    break
                if item["id"] in held:
                    clash.append(item["id"])
                held[item["id"]] = name
                await asyncio.sleep(think * rng.uniform(0.5, 1.5))
                held.pop(item["id"], None)  # given back as the submit leaves
                r = await timed(
                    "submit",
                    h.post(
                        "/api/labels",
                        json={"annotator": name, "item_id": item["id"], "verdict": "no_slip"},
                    ),
                )
                assert r.status_code == 201, r.text

    async def everyone() -> None:
        # clients made before any request: making one builds an SSL context (tens of ms),
        # which blocked this loop and showed up as server latency
        clients = [
            httpx.AsyncClient(base_url=url, timeout=30, headers={"Authorization": f"Bearer {tok}"})
            for _ in range(ANNOTATORS)
        ]
        await asyncio.gather(*(annotator(k, h) for k, h in enumerate(clients)))

    t0 = time.perf_counter()
    asyncio.run(everyone())
    return {"lat": lat, "when": when, "clash": clash, "wall": time.perf_counter() - t0}


def _print(rep: dict, items: int, seconds: float, think: float) -> None:
    def ms(v, q):
        return np.percentile(np.array(v) * 1e3, q) if v else float("nan")

    lat = rep["lat"]
    print(
        f"{ANNOTATORS} annotators, {think:g} s per decision, for up to {seconds:g} s over "
        f"{items} queued items (ran {rep['wall']:.1f} s)"
    )
    for name in ("health", "next", "submit"):
        print(
            f"{name:8s} {len(lat[name]):6d} requests  {len(lat[name]) / rep['wall']:7.1f}/s  "
            f"p50 {ms(lat[name], 50):6.1f} ms  p99 {ms(lat[name], 99):6.1f} ms"
        )
    print(
        f"labels/s {len(lat['submit']) / rep['wall']:.1f}; next-item p99 vs health p99: "
        f"{ms(lat['next'], 99) / ms(lat['health'], 99):.1f}x; target p99 <= 50 ms; items held "
        f"by two annotators at once: {len(rep['clash'])}"
    )
    when, nxt = np.array(rep["when"]["next"]), np.array(lat["next"]) * 1e3
    bins = [
        f"{lo:.0f}-{lo + 10:.0f} s {np.percentile(nxt[(when >= lo) & (when < lo + 10)], 99):.0f}"
        for lo in np.arange(0, seconds, 10)
        if np.any((when >= lo) & (when < lo + 10))
    ]
    print("next-item p99 by 10 s of the run (ms): " + ", ".join(bins))
    if "import" in rep:
        imp = rep["import"]
        print(f"import: {imp['status']} in {imp['seconds']:.1f} s, {imp['result']}")
        for name in ("stats", "worklist", "labels page"):
            secs, size, code = imp[name]
            print(f"  then {name}: {secs * 1e3:.0f} ms, {size / 1e6:.2f} MB, HTTP {code}")


def _health_while(url: str, work) -> list[float]:
    """Health's latencies, one look every 20 ms, while ``work()`` runs (none: for 2 s)."""
    import threading

    import httpx

    took, stop = [], threading.Event()
    with httpx.Client(base_url=url) as h:

        def poll():
            while not stop.is_set():
                t0 = time.perf_counter()
                h.get("/api/health")
                took.append(time.perf_counter() - t0)
                time.sleep(0.02)

        poller = threading.Thread(target=poll)
        poller.start()
        work() if work else time.sleep(2.0)
        stop.set()
        poller.join()
    return sorted(took)


@contextlib.contextmanager
def _server(data_dir: Path, *, worker: bool = False, **extra: str):
    """`prepare serve` (without its worker unless ``worker``) on a free loopback port over
    ``data_dir``: its URL."""
    import httpx

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    env = {
        **os.environ,
        "PREPARE_DATA_DIR": str(data_dir),
        "PREPARE_PORT": str(port),
        "PREPARE_DEMO": "false",
        **extra,
    }
    cmd = [sys.executable, "-m", "prepare", "serve", *([] if worker else ["--no-worker"])]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(600):
            try:
                httpx.get(url + "/api/health", timeout=1)
                break
            except httpx.HTTPError:
                time.sleep(0.1)
        yield url
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def _ms(xs: list[float], q: float) -> float:
    return 1000 * xs[int(q * (len(xs) - 1))]


def login_spray(n: int) -> None:
    """Health alone, then during ``n`` concurrent made-up log-ins from ``n`` addresses."""
    from concurrent.futures import ThreadPoolExecutor

    import httpx

    codes: list[int] = []
    with (
        tempfile.TemporaryDirectory() as tmp,
        _server(Path(tmp) / "data", PREPARE_TRUSTED_PROXIES="127.0.0.1") as url,
    ):
        sprayer = httpx.Client(base_url=url, timeout=300, limits=httpx.Limits(max_connections=n))

        def one(k: int) -> int:
            head = {"X-Forwarded-For": f"10.2.{k // 250}.{k % 250 + 1}"}
            body = {"username": f"made-up-{k}", "password": "not the password at all"}
            return sprayer.post("/api/auth/login", json=body, headers=head).status_code

        def spray():
            with ThreadPoolExecutor(n) as pool:
                codes.extend(pool.map(one, range(n)))

        alone = _health_while(url, None)
        t0 = time.perf_counter()
        during = _health_while(url, spray)
        spent = time.perf_counter() - t0
        sprayer.close()
    print(f"login spray: {n} made-up log-ins from {n} addresses, all answered in {spent:.2f} s")
    print(f"  answers: {dict((c, codes.count(c)) for c in sorted(set(codes)))}")
    _say(alone, during, "the spray")


def _say(alone: list[float], during: list[float], what: str) -> None:
    print(f"  health alone (baseline): p50 {_ms(alone, 0.5):.1f} ms, p99 {_ms(alone, 0.99):.1f} ms")
    print(
        f"  health during {what}: p50 {_ms(during, 0.5):.1f} ms, p99 {_ms(during, 0.99):.1f} ms "
        f"({len(during)} looks; {_ms(during, 0.99) / max(_ms(alone, 0.99), 1e-9):.1f}x the "
        "baseline; target p99 under 200 ms)"
    )


def million_labels(n: int) -> None:
    """One cold ``/api/stats`` over ``n`` labels, and health's latency meanwhile."""
    import httpx
    from helpers import many_labels, token

    from prepare.settings import Settings

    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(data_dir=Path(tmp) / "data", backup_every_h=0)
        t0 = time.perf_counter()
        many_labels(settings, n)
        made = time.perf_counter() - t0
        head = {"Authorization": f"Bearer {token(settings, 'lead')}"}
        took: dict[str, float] = {}
        with _server(settings.data_dir) as url:

            def stats():
                t1 = time.perf_counter()
                r = httpx.get(url + "/api/stats", headers=head, timeout=600)
                took["stats"] = time.perf_counter() - t1
                took["bytes"] = len(r.content)
                t1 = time.perf_counter()
                httpx.get(url + "/api/worklist", headers=head, timeout=600).raise_for_status()
                took["worklist"] = time.perf_counter() - t1

            alone = _health_while(url, None)
            during = _health_while(url, stats)
    print(
        f"{n} labels (made in {made:.0f} s): a cold /api/stats in {took['stats']:.2f} s "
        f"({took['bytes'] / 1e3:.0f} kB; target 5 s), then /api/worklist in "
        f"{took['worklist']:.2f} s"
    )
    _say(alone, during, "the stats call")


if __name__ == "__main__":
    main()
