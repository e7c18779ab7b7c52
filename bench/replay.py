"""Replay benchmark: server-side pose updates per second and bytes per frame, and the
frame rate headless Chromium (software WebGL) draws while a review page plays an item.

Baseline in the same run: ``mj_kinematics`` alone for the same frames (the ceiling of
pose updates). Run: ``./dev bench`` or ``.venv/bin/python bench/replay.py``.
"""

from __future__ import annotations

import os
import shutil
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
# Counts the frames WebGL really draws: three.js clears the canvas once per render.
COUNT_RENDERS = """
window.__renders = 0;
window.__renderTimes = [];
const getContext = HTMLCanvasElement.prototype.getContext;
HTMLCanvasElement.prototype.getContext = function (kind, ...rest) {
  const ctx = getContext.call(this, kind, ...rest);
  if (ctx && kind.startsWith("webgl") && !ctx.__counted) {
    const clear = ctx.clear.bind(ctx);
    ctx.clear = (bits) => {
      window.__renders += 1;
      window.__renderTimes.push(performance.timeOrigin + performance.now());
      return clear(bits);
    };
    ctx.__counted = true;
  }
  return ctx;
};
"""


def server_side(frames: int = 600) -> None:
    import mujoco
    import viser

    from prepare.replay._scene import SpotScene
    from prepare.robot.spot import load_spot

    spot = load_spot()
    q = np.tile([0.0, 1.0, -1.6], 4) + 0.2 * np.sin(np.arange(frames)[:, None] / 10)
    data = mujoco.MjData(spot.model)
    t0 = time.perf_counter()
    for k in range(frames):
        data.qpos[spot.qpos_adr] = q[k]
        mujoco.mj_kinematics(spot.model, data)
    bare = frames / (time.perf_counter() - t0)
    server = viser.ViserServer(host="127.0.0.1", port=8190, verbose=False)
    scene = SpotScene(server.scene, spot)
    base = np.array([0.0, 0.0, 0.46, 1.0, 0.0, 0.0, 0.0])
    t0 = time.perf_counter()
    for k in range(frames):
        with server.atomic():
            scene.update(
                q[k],
                base,
                np.full(4, 0.1 * (k % 5)),
                effort=np.full(12, float(k % 7)),
                effort_scale=np.full(12, 6.0),
            )
    ours = frames / (time.perf_counter() - t0)
    server.stop()
    print(f"mj_kinematics alone                 {bare:8.0f} frames/s   1.00x")
    print(
        f"pose update of the viser scene      {ours:8.0f} frames/s   {ours / bare:.2f}x "
        "(13 body frames, 4 feet, 12 effort shades per frame; meshes are sent once)"
    )


def browser_fps() -> None:
    chromium = shutil.which("chromium")
    if not chromium:
        print("browser frame rate: skipped, Chromium is not installed (apt-get install chromium)")
        return
    sys.path.insert(0, str(ROOT / "tests"))
    sys.path.insert(0, str(ROOT / "tests" / "browser"))
    from browser_helpers import CHROMIUM_ARGS
    from playwright.sync_api import sync_playwright

    from prepare.simulate import simulate

    with tempfile.TemporaryDirectory() as d:
        log = simulate(minutes=0.3, seed=8, out_dir=d, jobs=1)
        env = {
            **os.environ,
            "PREPARE_DATA_DIR": f"{d}/data",
            "PREPARE_DEMO": "false",
            "PREPARE_PORT": "8191",
        }
        proc = subprocess.Popen(
            [sys.executable, "-m", "prepare", "serve"], env=env, stdout=subprocess.DEVNULL
        )
        try:
            import httpx

            for _ in range(100):
                try:
                    httpx.get("http://127.0.0.1:8191/api/health")
                    break
                except httpx.HTTPError:
                    time.sleep(0.1)
            from browser_helpers import demo_client

            with open(log.mcap, "rb") as f, demo_client("http://127.0.0.1:8191") as api:
                run = api.post(
                    "/api/runs", params={"wait": 60}, files={"file": ("a.mcap", f)}
                ).json()["run"]
            with sync_playwright() as p:
                b = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
                page = b.new_page(viewport={"width": 1400, "height": 800})
                page.add_init_script(COUNT_RENDERS)
                start = run["start_ns"] + 2_000_000_000
                t0 = time.perf_counter()
                page.goto(
                    f"http://127.0.0.1:8191/review.html?run={run['id']}&start={start}"
                    f"&end={start + 6_000_000_000}"
                )
                page.wait_for_selector("body[data-ready=true]", timeout=30_000)
                frame = page.frame_locator("#viewer")
                frame.locator("text=Connected").wait_for(timeout=30_000)
                opened = time.perf_counter() - t0
                received = []
                page.on(
                    "websocket",
                    lambda ws: ws.on(
                        "framereceived", lambda p: received.append((time.perf_counter(), len(p)))
                    ),
                )
                page.reload()
                page.wait_for_selector("body[data-ready=true]", timeout=30_000)
                frame.locator("text=Connected").wait_for(timeout=30_000)
                time.sleep(2)
                frame.locator("button:has-text('Play / pause')").click()
                play_t0 = time.perf_counter()
                viser_frame = next(f for f in page.frames if f != page.main_frame)
                fps, renders = viser_frame.evaluate("""() => new Promise((done) => {
                    let n = 0; const t0 = performance.now(); const r0 = window.__renders;
                    const tick = () => { n += 1;
                      const s = (performance.now() - t0) / 1000;
                      if (s < 3) requestAnimationFrame(tick);
                      else done([n / s, (window.__renders - r0) / s]); };
                    requestAnimationFrame(tick); })""")
                window = time.perf_counter() - play_t0
                frame.locator("button:has-text('Play / pause')").click()
                switches = _switch_times(page, viser_frame, run, start)
                sent = sum(n for t, n in received if t >= play_t0)
                b.close()
        finally:
            proc.terminate()
            proc.wait(timeout=15)
    print(f"review page opened, viser connected  {opened:8.2f} s (page load to 'Connected')")
    print(
        f"playback in headless Chromium        {fps:8.1f} frames/s (requestAnimationFrame, "
        "swiftshader, 1400x800 page; target 30)"
    )
    print(
        f"WebGL frames drawn while playing     {renders:8.1f} frames/s (three.js clears per "
        "second; viser draws on demand, once per pose update)"
    )
    print(
        f"first frame of another item          {np.median(switches) * 1e3:8.0f} ms median "
        f"(max {max(switches) * 1e3:.0f} ms over {len(switches)} switches of the open replay; "
        "target 300)"
    )
    print(
        f"websocket bytes while playing        {sent / (window * 30):8.0f} bytes per pose update "
        f"(30 updates/s; both sockets: viser and the cursor)"
    )


def _switch_times(page, viser_frame, run: dict, start: int) -> list[float]:
    """Seconds from asking the open replay for another item to the first WebGL frame after.

    Playback is paused, so the only other frames are viser's 1 Hz heartbeat: the median over
    the switches is the figure.
    """
    out = []
    sid = page.evaluate("window.replayState.session.id")
    for k in range(7):
        time.sleep(1.2)
        a = start + (k % 2) * 8_000_000_000
        t0 = page.evaluate(
            """async ([sid, body]) => {
            const t0 = performance.timeOrigin + performance.now();
            const csrf = document.cookie.match(/prepare_csrf=([^;]*)/)[1];
            await fetch(`/api/replay/sessions/${sid}/item`, { method: "POST",
              headers: { "Content-Type": "application/json", "X-CSRF-Token": csrf },
              body: JSON.stringify(body) });
            return t0; }""",
            [sid, {"run_id": run["id"], "start_ns": a, "end_ns": a + 1_000_000_000}],
        )
        time.sleep(0.6)
        times = viser_frame.evaluate("window.__renderTimes")
        after = [t for t in times if t >= t0]
        out.append((after[0] - t0) / 1e3 if after else float("inf"))
    return out


if __name__ == "__main__":
    server_side()
    browser_fps()
