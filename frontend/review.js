import { api, csrfToken, ensureLogin } from "/auth.js";

// The minimal review page: an item's signals beside the embedded viser replay,
// sharing one time cursor through the backend's websocket both ways.

const $ = (s) => document.querySelector(s);
const params = new URLSearchParams(location.search);
const SIGNALS = ["fl_kn.position", "fr_kn.position", "hl_kn.position", "hr_kn.position",
  "fl_hy.position", "hr_hy.position"];
const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"];


const state = { session: null, data: null, cursor: 0, socket: null, seq: 0 };
window.replayState = state;          // for tests and the console

// The signals are drawn once into an offscreen canvas; a cursor move only copies it and
// draws one line, so following a 30 Hz replay costs the page almost nothing.
let background = null;

function drawSignals(c, s, d) {
  background = document.createElement("canvas");
  background.width = c.width;
  background.height = c.height;
  const g = background.getContext("2d");
  const x = (t) => ((t - s.start_ns) / (s.end_ns - s.start_ns)) * c.width;
  g.fillStyle = "#fff3d6";
  g.fillRect(x(s.item.start_ns), 0, x(s.item.end_ns) - x(s.item.start_ns), c.height);
  SIGNALS.forEach((name, k) => {
    const ys = d.signals[name].filter((v) => v !== null);
    const lo = Math.min(...ys), hi = Math.max(...ys);
    const band = c.height / SIGNALS.length;
    g.strokeStyle = COLORS[k];
    g.beginPath();
    d.t_ns.forEach((t, i) => {
      const v = d.signals[name][i];
      if (v === null) return;
      const y = band * (k + 1) - ((v - lo) / (hi - lo || 1)) * band * 0.9;
      i ? g.lineTo(x(t), y) : g.moveTo(x(t), y);
    });
    g.stroke();
    g.fillStyle = COLORS[k];
    g.fillText(name, 4, band * k + 12);
  });
}

function draw() {
  const c = $("#plot"), g = c.getContext("2d"), s = state.session, d = state.data;
  if (!s || !d) return;
  if (!background) drawSignals(c, s, d);
  const x = (t) => ((t - s.start_ns) / (s.end_ns - s.start_ns)) * c.width;
  g.clearRect(0, 0, c.width, c.height);
  g.drawImage(background, 0, 0);
  g.strokeStyle = "#000";
  g.beginPath();
  g.moveTo(x(state.cursor), 0);
  g.lineTo(x(state.cursor), c.height);
  g.stroke();
  $("#readout").textContent = `t = ${((state.cursor - s.start_ns) / 1e9).toFixed(2)} s`;
  c.dataset.cursorNs = String(state.cursor);
}

function setCursor(t, send) {
  state.cursor = t;
  draw();
  if (send && state.socket && state.socket.readyState === WebSocket.OPEN) {
    state.socket.send(JSON.stringify({ t_ns: t, seq: ++state.seq }));
  }
}

function plotTime(event) {
  const c = $("#plot"), r = c.getBoundingClientRect(), s = state.session;
  const f = Math.min(1, Math.max(0, (event.clientX - r.left) / r.width));
  return Math.round(s.start_ns + f * (s.end_ns - s.start_ns));
}

function softwareWebGL() {
  const gl = document.createElement("canvas").getContext("webgl");
  if (!gl) return true;
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const renderer = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
  const lose = gl.getExtension("WEBGL_lose_context");
  if (lose) lose.loseContext();
  state.renderer = renderer;
  return /swiftshader|llvmpipe|software/i.test(renderer);
}

async function open() {
  let item = params.get("item");
  const body = item ? { item_id: Number(item) } : {
    run_id: Number(params.get("run")), start_ns: Number(params.get("start")),
    end_ns: Number(params.get("end")) };
  const s = await api("/api/replay/sessions", { method: "POST", body: JSON.stringify(body) });
  state.session = s;
  state.cursor = s.cursor_ns;
  $("#what").textContent = `run ${s.run_id}` + (item ? `, item ${item}` : "");
  // Software WebGL (no GPU, e.g. a VM or headless) cannot fill a full-resolution canvas 30
  // times a second: draw the 3D view at half resolution there.
  const dpr = softwareWebGL() ? "?fixedDpr=0.5" : "";
  $("#viewer").src = `http://${location.hostname}:${s.port}/${dpr}`;
  const q = new URLSearchParams({ start_ns: s.start_ns, end_ns: s.end_ns,
    names: SIGNALS.join(","), max_points: 3000 });
  state.data = await api(`/api/runs/${s.run_id}/signals?${q}`);
  const proto = location.protocol === "https:" ? "wss" : "ws";
  state.socket = new WebSocket(`${proto}://${location.host}/api/replay/sessions/${s.id}/cursor`);
  state.socket.onmessage = (e) => {
    const msg = JSON.parse(e.data);
    if (msg.source) { state.lastRemote = performance.now(); setCursor(msg.t_ns, false); }
  };
  await new Promise((resolve) => { state.socket.onopen = resolve; });
  draw();
  $("#status").textContent = s.has_odometry ? "" :
    "This log has no odometry: the robot's base is held at the nominal stance height.";
  document.body.dataset.ready = "true";
}

let dragging = false;
$("#plot").addEventListener("mousedown", (e) => { dragging = true; setCursor(plotTime(e), true); });
$("#plot").addEventListener("mousemove", (e) => { if (dragging) setCursor(plotTime(e), true); });
window.addEventListener("mouseup", () => { dragging = false; });
ensureLogin().then(open).catch((err) => { $("#status").textContent = err.message; $("#status").classList.add("error"); });
