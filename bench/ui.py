"""UI benchmark: the annotator's decision cycle in Debian Chromium, from the submit key to the
next item fully rendered (its plots painted and the 3D view's first WebGL frame after the
switch), median and p95 over 20 items, each labelled a slip with three slip spans marked
with the keyboard ([ and ] around two frame steps each). Target: median <= 500 ms, p95 <=
900 ms.

The cycle is timed on the browser's clock: from the Enter key's event to the later of the
page's ``review:ready`` mark (set two animation frames after the plots are drawn, so they
are painted) and the viser frame's first WebGL render after the switch's first websocket
message. Polling from Python over the DevTools protocol waits for the renderer's main
thread, which in software WebGL is busy ~75 ms per 3D frame, so the polled time (printed
too) is an upper bound that includes that wait.

Baseline in the same run: the same page opened by a fresh page load (``goto`` to the review
URL until the plots are painted and the replay has drawn the robot for the page), which is
what a page-per-item app would cost.
A real ``prepare serve`` on loopback over a simulated 30-minute walk (cached in bench/out).
Run: ``.venv/bin/python bench/ui.py``.

``--first-page`` (issue 42 item 8): a fresh browser's first review page, from navigation
start to its plots drawn (the ``review:ready`` mark) and to the robot drawn, then the cycle
over 10 items; first on a quiet server (the baseline), then while a fast-preset training runs
on the labels of a second simulated walk (seed 43, labelled from its ground truth). Targets:
plots within 5 s and the robot within 20 s under the training; the cycle's median at most
900 ms under it.
"""

from __future__ import annotations

import os
import shutil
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
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests" / "browser"))
sys.path.insert(0, str(ROOT / "tests"))
ITEMS = 20
# In every frame: when the Enter key went down, and when each message from the server came
# in (viser's client reads its websocket in a worker and posts each batch to the page).
CLOCKS = """
window.__wsIn = [];
addEventListener("keydown", (e) => {
  if (e.key === "Enter") window.__enterAt = performance.timeOrigin + e.timeStamp;
}, true);
const NativeWorker = window.Worker;
window.Worker = class extends NativeWorker {
  constructor(...args) {
    super(...args);
    this.addEventListener("message", () => {
      window.__wsIn.push(performance.timeOrigin + performance.now());
    });
  }
};
"""


def _serve(d: str):
    import httpx

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {
        **os.environ,
        "PREPARE_DATA_DIR": f"{d}/data",
        "PREPARE_DEMO": "false",
        "PREPARE_PORT": str(port),
        "PREPARE_RETRAIN_AFTER_LABELS": "0",
        "PREPARE_JOB_POLL_MS": "50",
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "prepare", "serve"], env=env, stdout=subprocess.DEVNULL
    )
    url = f"http://127.0.0.1:{port}"
    for _ in range(300):
        try:
            httpx.get(url + "/api/health")
            return proc, url
        except httpx.HTTPError:
            time.sleep(0.1)
    raise RuntimeError("prepare serve did not start")


def _queue(url: str) -> None:
    from browser_helpers import demo_client
    from detect import sim

    mcap = sim(30, 41)
    with open(mcap, "rb") as f, demo_client(url) as api:
        api.post("/api/runs", params={"wait": 120}, files={"file": (mcap.name, f)})
        while api.get("/api/stats").json()["overall"]["items"] < ITEMS + 1:
            time.sleep(0.3)


def _rendered(page, viser, shown: int, since: float) -> None:
    """Until the page has shown item number ``shown`` and viser drew a frame after ``since``."""
    while not page.evaluate(
        f"document.body.dataset.ready === 'true' && Number(document.body.dataset.shown) >= {shown}"
    ):
        time.sleep(0.005)
    while viser.evaluate(f"(window.__renderTimes || []).filter(t => t >= {since}).length") == 0:
        time.sleep(0.005)


def _step(page) -> None:
    before = page.evaluate("Number(document.querySelector('#plot').dataset.cursorNs)")
    page.keyboard.press("ArrowRight")
    while page.evaluate("Number(document.querySelector('#plot').dataset.cursorNs)") <= before:
        time.sleep(0.005)


def _three_spans(page) -> dict:
    """Three slips marked on the item shown, each with a leg (a span without legs is asked
    about once at Enter); the item's length and the spans counted."""
    page.keyboard.press("s")
    for k in range(3):
        _step(page)
        page.keyboard.press("[")
        _step(page)
        _step(page)
        page.keyboard.press("]")
        page.keyboard.press(str(k + 1))  # its leg
    return page.evaluate(
        "({spans: Number(document.querySelector('#spans').dataset.count), "
        "s: (replayState.item.end_ns - replayState.item.start_ns) / 1e9})"
    )


def _in_browser(page, viser) -> float:
    """The last cycle on the browser's clock [s]: Enter -> plots painted and 3D switched."""
    enter = page.evaluate("window.__enterAt")
    ready = page.evaluate(
        "performance.timeOrigin + performance.getEntriesByName('review:ready').at(-1).startTime"
    )
    drawn = viser.evaluate(
        f"(() => {{ const m = window.__wsIn.find(t => t >= {enter});"
        "return m === undefined ? null : window.__renderTimes.find(t => t >= m) ?? null; })()"
    )
    for _ in range(2000):  # the switch's frame may still be on its way
        if drawn is not None:
            break
        time.sleep(0.005)
        drawn = viser.evaluate(
            f"(() => {{ const m = window.__wsIn.find(t => t >= {enter});"
            "return m === undefined ? null : window.__renderTimes.find(t => t >= m) ?? null; })()"
        )
    if drawn is None:
        raise RuntimeError("the 3D view drew no frame after the switch's message within 10 s")
    return (max(ready, drawn) - enter) / 1e3


def cycles(page, viser, n: int = ITEMS) -> tuple[list[float], list[float], list[dict]]:
    """Per item: the cycle on the browser's clock and as polled from here [s]; the marks."""
    clock, polled, marked = [], [], []
    for _ in range(n):
        time.sleep(0.3)  # the annotator looks, then decides
        marked.append(_three_spans(page))
        shown = int(page.evaluate("Number(document.body.dataset.shown)"))
        t0 = page.evaluate("performance.timeOrigin + performance.now()")
        start = time.perf_counter()
        page.keyboard.press("Enter")
        _rendered(page, viser, shown + 1, t0)
        polled.append(time.perf_counter() - start)
        clock.append(_in_browser(page, viser))
    return clock, polled, marked


def reloads(page, url: str, n: int = 5) -> list[float]:
    out = []
    for _ in range(n):
        start = time.perf_counter()
        page.goto(f"{url}/review.html")
        viser = _viser_frame(page)
        _rendered(page, viser, 1, 0)
        _robot_drawn(page, viser)
        out.append(time.perf_counter() - start)
    return out


def _robot_drawn(page, viser) -> None:
    """Until the replay drew the robot for this page's client and WebGL rendered it."""
    from browser_helpers import robot_drawn

    robot_drawn(page, timeout=90.0)
    since = page.evaluate("performance.timeOrigin + performance.now()")
    while viser.evaluate(f"(window.__renderTimes || []).filter(t => t >= {since}).length") == 0:
        time.sleep(0.005)


def _viser_frame(page, timeout_s: float = 90.0):
    """The 3D view's frame once viser's client shows its (minimised) panel bar."""
    page.frame_locator("#viewer").locator("text=Connected").wait_for(timeout=timeout_s * 1000)
    return next(f for f in page.frames if f != page.main_frame)


def _label_second_walk(d: str, url: str) -> None:
    """A second simulated walk (seed 43), uploaded and labelled from its ground truth, so
    that a training has labels while the first walk's queue stays unreviewed."""
    from browser_helpers import demo_client
    from detect import sim
    from helpers import label_from_truth

    from prepare.db import connect
    from prepare.settings import Settings

    mcap = sim(30, 43)
    with open(mcap, "rb") as f, demo_client(url) as api:
        run = api.post("/api/runs", params={"wait": 300}, files={"file": (mcap.name, f)}).json()
    run_id = run["run"]["id"] if "run" in run else run["job"]["result"]["run_id"]
    db = connect(Settings(data_dir=Path(d) / "data"))
    while not db.execute("SELECT 1 FROM items WHERE run_id = ?", [run_id]).fetchone():
        time.sleep(0.5)
    label_from_truth(db, run_id, mcap.parent / f"{mcap.stem}.truth.npz")
    db.close()


def _first_page(browser, url: str) -> dict[str, float]:
    """A fresh browser context's first review page: plots and robot [s] after navigation
    start, then the median cycle over 10 items [s]."""
    from replay import COUNT_RENDERS

    ctx = browser.new_context(viewport={"width": 1500, "height": 950})
    page = ctx.new_page()
    page.add_init_script(COUNT_RENDERS + CLOCKS)
    start = time.perf_counter()
    page.goto(f"{url}/review.html")
    viser = _viser_frame(page)
    _rendered(page, viser, 1, 0)
    plots = page.evaluate("performance.getEntriesByName('review:ready')[0].startTime") / 1e3
    _robot_drawn(page, viser)
    robot = time.perf_counter() - start
    global ITEMS
    kept, ITEMS = ITEMS, 10
    try:
        ours, _, _ = cycles(page, viser)
    finally:
        ITEMS = kept
    ctx.close()
    return {
        "plots": plots,
        "robot": robot,
        "cycle": float(np.median(ours)),
        "p95": float(np.percentile(ours, 95)),
    }


def _first_page_on(busy: bool) -> dict[str, float | str]:
    """A fresh server (and browser) over the queue; with ``busy``, a fast-preset training on
    the second walk's labels runs from before the page opens. The job's state when the
    measurement ended says whether it ran throughout."""
    from browser_helpers import CHROMIUM_ARGS, demo_client
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as d:
        proc, url = _serve(d)
        try:
            _queue(url)
            _label_second_walk(d, url)
            with demo_client(url) as api:
                job = None
                if busy:
                    job = api.post("/api/train", json={"preset": "fast"}).json()["job"]
                    while api.get(f"/api/jobs/{job['id']}").json()["status"] == "queued":
                        time.sleep(0.2)
                with sync_playwright() as p:
                    b = p.chromium.launch(
                        executable_path=shutil.which("chromium"), args=CHROMIUM_ARGS
                    )
                    out: dict[str, float | str] = dict(_first_page(b, url))
                    b.close()
                out["training"] = (
                    "none" if job is None else api.get(f"/api/jobs/{job['id']}").json()["status"]
                )
        finally:
            proc.terminate()
            proc.wait(timeout=15)
    return out


def first_page() -> None:
    """The first page on a quiet server, then on another while a fast training runs."""
    quiet, busy = _first_page_on(False), _first_page_on(True)
    print("first review page, a fresh server and browser each:")
    for name, m in (("quiet (baseline)", quiet), ("a fast training beside it", busy)):
        print(
            f"  {name}: plots drawn {m['plots']:.1f} s after navigation start, robot drawn "
            f"{m['robot']:.1f} s, then the cycle over 10 items median {m['cycle'] * 1e3:.0f} ms "
            f"(p95 {m['p95'] * 1e3:.0f} ms); the training job at the end: {m['training']}"
        )
    print(
        f"  ratio, plots under training / quiet: {busy['plots'] / quiet['plots']:.1f}x "
        "(targets under training: plots <= 5 s, robot <= 20 s, cycle median <= 900 ms)"
    )


def main() -> None:
    if "--first-page" in sys.argv:
        return first_page()
    chromium = shutil.which("chromium")
    if not chromium:
        print("ui: skipped, Chromium is not installed (apt-get install chromium)")
        return
    from browser_helpers import CHROMIUM_ARGS
    from playwright.sync_api import sync_playwright
    from replay import COUNT_RENDERS

    with tempfile.TemporaryDirectory() as d:
        proc, url = _serve(d)
        try:
            _queue(url)
            with sync_playwright() as p:
                b = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
                page = b.new_page(viewport={"width": 1500, "height": 950})
                page.add_init_script(COUNT_RENDERS + CLOCKS)
                page.goto(f"{url}/review.html")
                viser = _viser_frame(page)
                _rendered(page, viser, 1, 0)
                _robot_drawn(page, viser)
                ours, polled, marked = cycles(page, viser)
                base = reloads(page, url)
                b.close()
        finally:
            proc.terminate()
            proc.wait(timeout=15)
    ms = np.array(ours) * 1e3
    pms = np.array(polled) * 1e3
    bms = np.array(base) * 1e3
    lengths = np.array([m["s"] for m in marked])
    print(
        f"items: {len(marked)}, slip spans marked on each: {sorted({m['spans'] for m in marked})}, "
        f"item length median {np.median(lengths):.1f} s (max {lengths.max():.1f} s), "
        f"{(lengths >= 2.9).sum()} of 3 s"
    )
    print(
        f"decision cycle, submit key -> next item rendered (plots + 3D), browser clock, "
        f"{len(ms)} items: median {np.median(ms):.0f} ms, p95 {np.percentile(ms, 95):.0f} ms, "
        f"max {ms.max():.0f} ms (target median <= 500 ms, p95 <= 900 ms)"
    )
    print(
        f"the same, polled over DevTools (upper bound): median {np.median(pms):.0f} ms, "
        f"p95 {np.percentile(pms, 95):.0f} ms"
    )
    print(
        f"baseline, a fresh page load of the review page, {len(bms)} loads: median "
        f"{np.median(bms):.0f} ms, p95 {np.percentile(bms, 95):.0f} ms"
    )
    print(f"ratio: {np.median(bms) / np.median(ms):.1f}x faster than reloading the page")


if __name__ == "__main__":
    main()
