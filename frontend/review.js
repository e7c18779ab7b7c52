import { api, csrfToken, newKey } from "/api.js";
import { $, el, fail } from "/dom.js";
import { page } from "/shell.js";
import { crop, cuePeaks, fastestAt, nextPeak, slideAt, snapEdge, strongest } from "/cues.js";
import { Plots, plotToggles } from "/plots.js";
import { LEGS } from "/robot.js";
import { forTheReview, labelBody, Spans } from "/spans.js";
import { quietViewer, waitDrawn, webglRenderer } from "/viewer.js";

// The review view: an item's 36 signals, its anomaly score and p_slip beside the viser
// replay, one shared time cursor (the backend's websocket, both ways), keyboard first.
// Modes: the queue (no parameters: claim the next item, Enter submits and claims the next),
// one item (?item=ID), a deep link (/runs/ID?t=NS) or a range (?run=&start=&end=).

const params = new URLSearchParams(location.search);
const deep = location.pathname.match(/^\/runs\/(\d+)$/);
// a deep link or ?run=&start=&end= opens a free range of a run: the one mode whose Enter
// labels a range, not an item (sent as free_range, so an emptied queue can label nothing)
const freeRange = Boolean(deep) || (params.get("run") !== null && params.get("item") === null);
const SPEEDS = [0.1, 0.25, 0.5, 1, 1.5, 2];
const CONTEXT_NS = 2e9;             // a deep link shows t +- 2 s
// The page's one state, declared whole: what it shows (item, label, cursor, peaks), the
// replay it drives (session, socket, renderer), and what the address asked for.
const state = {
  user: null,                     // who is logged in (set once, at start)
  session: null, target: null,    // the replay session and the range it shows
  socket: null, seq: 0,           // the cursor websocket and its message counter
  renderer: null,                 // the WebGL renderer's name (for the page's tests)
  item: null, label: null,        // the item under review and the label being marked
  history: [],                    // the items reviewed before, for going back
  cursor: 0, playing: false, speed: 1,
  peaks: [], atPeak: null,        // the foot-cue peaks and the one the cursor sits on
  cues: null,                     // the foot cues shown (the mark key reads them)
  evidence: null,                 // the item's strongest foot-cue peak, or null
  busy: false, shown: 0,
  adjudicating: params.get("adjudicate") === "1" && params.get("item") !== null,
  queueRun: params.get("queue_run") === null ? null : Number(params.get("queue_run")),
};
window.replayState = state;          // for tests and the console

const plots = new Plots($("#plot"), {
  width: Math.max(420, Math.floor($("#plot").getBoundingClientRect().width || 700)),
  onPick: (t) => { state.atPeak = null; setCursor(t, true); },
  getState: () => ({ t0: state.item ? state.item.start_ns : state.session.start_ns,
    item: state.item && [state.item.start_ns, state.item.end_ns],
    spans: state.label ? state.label.spans.bands(state.cursor) : [] }),
});

window.reviewPlots = plots;          // for tests: the uPlot charts and their axes

function freshLabel() {
  return { verdict: null, spans: new Spans(), opened: performance.now(), askedLegs: false };
}

function secs(t) {
  return `${((t - (state.item ? state.item.start_ns : state.session.start_ns)) / 1e9).toFixed(2)} s`;
}

// One render for the page: a handler changes `state`, then calls render(). Each part is
// redrawn only when what it shows has changed: the cursor moves 30 times a second while
// playing, and the span list and the plots' shading need not follow it.
const drawn = new Map();            // part -> the key it was last drawn for

function render() {
  if (!state.session) return;
  part("cursor", state.cursor, drawCursor);
  part("playback", `${state.playing} ${state.speed}`, drawPlayback);
  part("evidence", state.evidence, drawEvidence);
  const l = state.label;
  if (l) {
    part("label", JSON.stringify([l.opened, l.verdict, l.spans.selected, [...l.spans.wholeLegs],
      l.spans.list.map((s) => [s.onset, s.offset, [...s.legs]])]), drawLabel);
  }
}

function part(name, key, draw) {
  if (drawn.has(name) && drawn.get(name) === key) return;
  drawn.set(name, key);
  draw();
}

function drawLabel() {
  const l = state.label;
  const v = $("#verdict");
  v.className = l.verdict ? `verdict-${l.verdict}` : "";
  v.textContent = l.verdict ? { slip: "slip", no_slip: "no slip", unsure: "unsure" }[l.verdict]
    : "none yet: S slip, N no slip, U unsure";
  drawSpans(l.spans);
  const legs = l.spans.legsShown();
  $("#legs").replaceChildren(...LEGS.map((leg, k) => el("span",
    { class: legs.has(leg) ? "on" : "", dataset: { leg } }, `${k + 1} ${leg.toUpperCase()}`)));
  document.body.dataset.verdict = l.verdict || "";
  plots.redrawShading();
}

function drawSpans(spans) {
  const rows = spans.list.map((s, k) => el("li", {
    class: k === spans.selected ? "selected" : "", dataset: { k: String(k) },
    onclick: () => { spans.select(k === spans.selected ? null : k); render(); },
  }, `${secs(s.onset)} – ${s.offset === null ? "open (])" : secs(s.offset)}`
    + (s.legs.size ? ` ${[...s.legs].join(" ").toUpperCase()}` : "")));
  $("#spans").replaceChildren(...(rows.length ? rows
    : [el("li", { class: "muted" }, "none: [ at a slip's start, ] at its end")]));
  $("#spans").dataset.count = String(spans.list.length);
  $("#spans").classList.toggle("unsent", state.label.verdict !== null && state.label.verdict !== "slip");
}

function drawPlayback() {
  $("#playback").textContent = `${state.playing ? "playing" : "paused"} ×${state.speed}`;
}

function drawCursor() {
  const t = state.cursor;
  plots.moveCursor(t);
  $("#plot").dataset.cursorNs = String(t);
  $("#readout").textContent = `t = ${secs(t)}`;
  $("#deeplink").href = `/runs/${state.session.run_id}?t=${t}`;
}

function setCursor(t, send) {
  state.cursor = t;
  render();
  if (send) sendControl({ t_ns: t });
}

function sendControl(msg) {
  if (state.socket && state.socket.readyState === WebSocket.OPEN) {
    state.socket.send(JSON.stringify({ ...msg, seq: ++state.seq }));
  }
}

$("#viewer").addEventListener("load", () => quietViewer($("#viewer")));

async function openSocket(s) {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  state.socket = new WebSocket(`${proto}://${location.host}/api/replay/sessions/${s.id}/cursor`);
  state.socket.onmessage = (e) => {
    const msg = JSON.parse(e.data);
    if (msg.closed && msg.closed.startsWith("paused")) {   // no user action for a while
      paused(msg.closed);
      return;
    }
    if (msg.closed) {                 // e.g. a newer page of this user took the replay over
      $("#status").textContent = `This page's replay was ${msg.closed}. Reload to review here.`;
      $("#status").classList.add("error");
      document.body.dataset.replay = "closed";
      return;
    }
    if (msg.source) setCursor(msg.t_ns, false);
    if (msg.ack !== undefined && typeof msg.playing === "boolean") {
      state.playing = msg.playing;
      state.speed = msg.speed;
      if (msg.t_ns !== undefined) state.cursor = msg.t_ns;
      render();
    }
  };
  await new Promise((resolve) => { state.socket.onopen = resolve; });
}

// The server ended an unused replay (PREPARE_REPLAY_IDLE_S): the page keeps its plots and
// label, and a click opens a replay of the same item again.
function paused(why) {
  state.session = null;
  state.socket?.close();
  document.body.dataset.replay = "paused";
  const button = $("#viewer-paused");
  button.title = why;
  button.hidden = false;
}

async function resume() {
  if (document.body.dataset.replay !== "paused") return;
  $("#viewer-paused").hidden = true;
  document.body.dataset.replay = "";
  const label = state.label, comment = $("#comment").value;
  await show(state.target, state.item, state.cursor);
  state.label = label;           // what was marked before the pause stays
  $("#comment").value = comment;
  render();
}
$("#viewer-paused").addEventListener("click", () => resume().catch(fail));

function plotData(runId, lo, hi) {
  const q = new URLSearchParams({ start_ns: lo, end_ns: hi, max_points: 1500 });
  const cues = new URLSearchParams({ start_ns: lo, end_ns: hi, max_points: 600 });
  return Promise.all([api(`/api/runs/${runId}/signals?${q}`),
    api(`/api/runs/${runId}/traces?start_ns=${lo}&end_ns=${hi}`),
    api(`/api/runs/${runId}/foot-cues?${cues}`)]);
}

// target: {item_id} or {run_id, start_ns, end_ns}; item: the item shown (or null)
async function show(target, item, cursorAt) {
  document.body.dataset.ready = "false";
  // An item whose range is known: its plots' data comes while the replay switches (the
  // same context either side as the replay's, which the server clips to the run).
  const early = item && item.start_ns !== undefined && item.run_id !== undefined
    ? plotData(item.run_id, item.start_ns - CONTEXT_NS, item.end_ns + CONTEXT_NS) : null;
  if (early) early.catch(() => {});   // awaited below; if the switch fails first, not "unhandled"
  const s = state.session
    ? await api(`/api/replay/sessions/${state.session.id}/item`, { method: "POST", body: JSON.stringify(target) })
    : await api("/api/replay/sessions", { method: "POST", body: JSON.stringify(target) });
  const first = !state.session;
  state.session = s;
  state.target = target;
  if (item && item.start_ns === undefined) Object.assign(item, s.item);
  state.item = item;
  state.label = freshLabel();
  document.querySelector(".review").hidden = false;   // an undo after the queue emptied
  document.body.dataset.empty = "false";
  $("#comment").value = "";
  state.playing = false;
  drawn.clear();                       // a new item: every part is drawn afresh
  if (first) {
    const gl = webglRenderer();
    state.renderer = gl.renderer;
    const dpr = gl.software ? "?fixedDpr=0.5" : "";          // software WebGL: half resolution
    $("#viewer").src = `${s.view}${dpr}`;        // viser, relayed on this origin
    waitDrawn(s.id).catch(() => {});
    await openSocket(s);
  }
  const [data, traces, cues] = await (early || plotData(s.run_id, s.start_ns, s.end_ns));
  plots.show(data, traces, cues);
  state.peaks = cuePeaks(cues);
  state.cues = cues;
  const [a, b] = item ? [item.start_ns, item.end_ns] : [-Infinity, Infinity];
  state.evidence = strongest(crop(cues, a, b));
  state.atPeak = null;
  setCursor(cursorAt ?? s.cursor_ns, cursorAt !== undefined);
  $("#what").textContent = item ? `run ${s.run_id}, item ${item.id}` : `run ${s.run_id}`;
  $("#status").textContent = s.has_odometry ? "" :
    "This log has no odometry: the robot's base is held at the nominal stance height.";
  $("#status").classList.remove("error");
  render();
  document.body.dataset.itemId = item ? String(item.id) : "";
  await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));  // painted
  performance.mark("review:ready");                          // bench/ui.py times to this
  document.body.dataset.ready = "true";
  document.body.dataset.shown = String(++state.shown);     // bench/ui.py counts items shown
}

// The item's strongest evidence in words, the same for every item (audits included), never
// beside the operating point: which foot, its peak contact-point speed, when. A click (or
// the next-peak key) moves the cursor there.
function drawEvidence() {
  const top = state.evidence;
  const box = $("#evidence");
  if (!top) {
    box.replaceChildren("Strongest evidence: no foot is in stance in this window.");
    return;
  }
  const line = state.cues ? state.cues.slip_mps : 0.15;
  const under = top.mps < line ? ` (under the ${line} m/s slip line)` : "";
  box.replaceChildren("Strongest evidence: ", el("button", { type: "button", id: "evidence-jump",
    dataset: { tNs: String(top.t_ns), leg: top.leg }, onclick: () => setCursor(top.t_ns, true) },
  `${top.leg.toUpperCase()} foot at ${top.mps.toFixed(3)} m/s over the ground${under}, ${secs(top.t_ns)}`),
  `. ${why(top)}`);
}

// why the window is worth a look, in words: how far the foot slid above its resting noise
// and for how long (the same sentence for an audit, so it gives nothing away)
function why(top) {
  const rest = state.cues ? state.cues.rest_mps ?? 0 : 0;
  const slide = slideAt(state.cues, top.t_ns, top.leg);
  if (!slide || top.mps <= rest) return "No planted foot moved above its resting noise here.";
  const ms = Math.round((slide.to_ns - slide.from_ns) / 1e6);
  return `It slid ${(top.mps - rest).toFixed(3)} m/s above its resting noise (${rest.toFixed(3)} m/s) for ${ms} ms.`;
}

// "m": a slip span at the peak the cursor is on (else the stance foot fastest at the
// cursor), from that foot's rise above its resting level to its fall back, with its leg
function markSlide() {
  const at = state.atPeak || fastestAt(state.cues, state.cursor);
  const slide = at && slideAt(state.cues, at.t_ns, at.leg);
  if (!slide) { flash("No stance foot moves above its resting level here: [ and ] mark a slip by hand."); return; }
  editSpans((sp) => sp.mark(slide.from_ns, slide.to_ns, [slide.leg]));
  if (!state.label.verdict) setVerdict("slip");
}

function jumpPeak(dir) {
  const p = nextPeak(state.peaks, state.atPeak ? state.atPeak.t_ns : state.cursor, dir);
  state.atPeak = p;                     // [ and ] snap while the cursor stays on it
  if (p) setCursor(p.t_ns, true);
  else flash(dir > 0 ? "No later peak over the slip line" : "No earlier peak over the slip line");
}

// ?queue_run=ID: the queue of one run (the runs page's "review this run")

async function nextItem() {
  const body = state.queueRun === null ? {} : { run_id: state.queueRun };
  const { item } = await api("/api/queue/next", { method: "POST", body: JSON.stringify(body) });
  if (!item) {
    emptied();
    return;
  }
  await show({ item_id: item.id }, item);
}

// The queue is empty: the page shows that and the way back, and nothing of the last item
// (its plots and verdict would say there is still something to label).
function emptied() {
  state.item = null;
  state.label = null;
  state.target = null;
  document.body.dataset.itemId = "";
  $("#what").textContent = "nothing left";
  document.querySelector(".review").hidden = true;
  $("#evidence").replaceChildren();
  const back = el("a", { href: state.queueRun === null ? "/" : `/run.html?run=${state.queueRun}` },
    state.queueRun === null ? "back to the runs" : `back to run ${state.queueRun}`);
  $("#status").replaceChildren(state.queueRun === null
    ? "The queue is empty: every item has its labels. Thank you! "
    : `Run ${state.queueRun} has no item left for you: every one has its labels. Thank you! `, back,
  state.history.length ? " (Z undoes your last label.)" : "");
  document.body.dataset.ready = "true";
  document.body.dataset.empty = "true";
}

async function progress() {
  const st = await api(`/api/stats?annotator=${encodeURIComponent(state.user.username)}`);
  const own = st.own || {};
  $("#items-left").textContent = st.items_left ?? "–";
  $("#reviewed-today").textContent = own.reviewed_today ?? 0;
  $("#median-decision").textContent = own.median_decision_s == null ? "–"
    : `${own.median_decision_s.toFixed(1)} s`;
}

async function submit() {
  const l = state.label;
  if (!l) return;                      // the queue is empty: nothing is shown, nothing to label
  if (!state.item && !freeRange) return;
  if (!l.verdict) { flash("Choose a verdict first: S slip, N no slip, U unsure."); return; }
  if (!state.item && state.user.role === "annotator") {
    // the server refuses it too: annotators label review items, not free ranges
    flash("View only: a time link or range is labelled by a lead; review items from the queue.");
    return;
  }
  const where = state.item ? { item_id: state.item.id } : { free_range: true,
    run_id: state.session.run_id, start_ns: state.session.start_ns, end_ns: state.session.end_ns };
  const bare = l.verdict === "slip" ? l.spans.withoutLegs() : 0;
  if (bare && !l.askedLegs) {          // asked once; a second Enter sends it as it is
    l.askedLegs = true;
    flash(`Slip ${bare} names no leg: press 1-4 for the legs that slipped, or Enter to send it without.`);
    return;
  }
  const body = labelBody(l, $("#comment").value.trim(), where, newKey());
  if (body.error) { flash(body.error); return; }
  // a lead opening a disputed item from the dashboard gives the final verdict
  const path = state.adjudicating ? `/api/adjudication/${state.item.id}` : "/api/labels";
  const event = await api(path, { method: "POST", body: JSON.stringify(body) });
  if (state.adjudicating) {
    state.adjudicating = false;
    $("#saved").textContent = `final verdict saved: ${body.verdict.replace("_", " ")}`;
    location.href = "/dashboard.html";
    return;
  }
  state.history.push({ event, item: state.item });
  $("#saved").textContent = `saved: ${body.verdict.replace("_", " ")} (event ${event.id})`;
  if (state.item || !deep) await nextItem();
  // The counters come after the next item is shown (their query would hold up its requests)
  // and outside the busy action: a key pressed on the new item must not be dropped.
  progress().catch(fail);
}

async function undo() {
  const last = state.history.pop();
  if (!last) { flash("Nothing to undo yet."); return; }
  await api(`/api/labels/${last.event.id}/undo`, { method: "POST",
    body: JSON.stringify({ idempotency_key: newKey() }) });
  if (state.item && (!last.item || state.item.id !== last.item.id)) {
    await api(`/api/items/${state.item.id}/release`, { method: "POST", body: "{}" }).catch(() => {});
  }
  $("#saved").textContent = `undone: event ${last.event.id}`;
  await progress();
  if (last.item) await show({ item_id: last.item.id }, last.item);
}

function flash(text) {
  $("#saved").textContent = text;
}

function setVerdict(v) {
  state.label.verdict = v;
  render();
  const n = state.label.spans.list.length;
  if (v !== "slip" && n) {            // kept, greyed, and said once: S sends them again
    flash(`${n} slip span${n > 1 ? "s are" : " is"} kept greyed and will not be sent with ` +
      `"${v.replace("_", " ")}"; S sends ${n > 1 ? "them" : "it"}.`);
  }
}

// a span edit; its refusal (an overlap, an end before the start) is shown, not applied
function editSpans(change, slip = true) {
  const why = change(state.label.spans);
  if (why) flash(why);
  else if (slip) state.label.verdict = "slip";
  render();
}

function setSpeed(dir) {
  const k = SPEEDS.indexOf(state.speed);
  const next = SPEEDS[Math.max(0, Math.min(SPEEDS.length - 1, (k < 0 ? 3 : k) + dir))];
  sendControl({ speed: next, playing: true });
}

const KEYS = {
  " ": () => sendControl({ playing: !state.playing }),
  s: () => setVerdict("slip"), n: () => setVerdict("no_slip"), u: () => setVerdict("unsure"),
  "[": () => editSpans((sp) => sp.start(snapEdge(state.atPeak, state.cursor, "start"))),
  "]": () => editSpans((sp) => sp.close(snapEdge(state.atPeak, state.cursor, "end"))),
  ",": () => jumpPeak(-1), ".": () => jumpPeak(1),
  m: () => markSlide(),
  e: () => editSpans((sp) => sp.next(), false),       // Tab moves focus, as everywhere
  Delete: () => editSpans((sp) => sp.remove(), false),
  Backspace: () => editSpans((sp) => sp.remove(), false),
  z: () => run(undo), Enter: () => run(submit),
  c: () => $("#comment").focus(),
  ArrowLeft: () => sendControl({ step: -1 }), ArrowRight: () => sendControl({ step: 1 }),
  j: () => setSpeed(-1), k: () => sendControl({ playing: false }), l: () => setSpeed(1),
  "?": () => { $("#help").hidden = !$("#help").hidden; },
  Escape: () => { $("#help").hidden = true; editSpans((sp) => sp.select(null), false); },
};
LEGS.forEach((leg, i) => {
  KEYS[String(i + 1)] = () => editSpans((sp) => sp.toggleLeg(leg), false);
});

// one action at a time: a second Enter while the first submit is in flight does nothing
async function run(action) {
  if (state.busy) return;
  state.busy = true;
  try { await action(); } catch (err) { fail(err); } finally { state.busy = false; }
}

document.addEventListener("keydown", (e) => {
  // in the comment box Enter submits and Esc leaves it; every other key is text
  if (e.target.id === "comment" && (e.key === "Escape" || (e.key === "Enter" && !e.shiftKey))) {
    e.preventDefault();
    e.target.blur();
    if (e.key === "Enter") run(submit);
    return;
  }
  if (!forTheReview(e)) return;
  const arrow = { ArrowLeft: -5, ArrowRight: 5 }[e.key];
  const f = e.shiftKey && arrow ? () => sendControl({ step: arrow }) // 100 ms
    : KEYS[e.key] || KEYS[e.key.toLowerCase()];
  const undoing = e.key.toLowerCase() === "z" && state.history.length > 0;  // also once emptied
  if (!f || !state.session || (!state.label && !undoing)) return;
  e.preventDefault();
  if (!"[],.".includes(e.key)) state.atPeak = null;  // the cursor leaves the peak
  f();
});

// the playback controls under the 3D view (viser's own panel stays collapsed)
const PLAYER = {
  back: () => sendControl({ step: -1 }), forward: () => sendControl({ step: 1 }),
  play: () => sendControl({ playing: !state.playing }),
  slower: () => setSpeed(-1), faster: () => setSpeed(1),
  start: () => state.item && setCursor(state.item.start_ns, true),
};
for (const b of document.querySelectorAll("#player [data-control]")) {
  b.addEventListener("click", () => { if (state.session) PLAYER[b.dataset.control](); b.blur(); });
}

// leaving the page closes its replay session (each is a viser server; a user may hold 3)
addEventListener("pagehide", () => {
  if (!state.session) return;
  fetch(`/api/replay/sessions/${state.session.id}`,
    { method: "DELETE", keepalive: true, headers: { "X-CSRF-Token": csrfToken() } }).catch(() => {});
});

$("#submit").addEventListener("click", () => run(submit));
$("#undo").addEventListener("click", () => run(undo));
$("#help").addEventListener("click", () => { $("#help").hidden = true; });

async function start() {
  state.user = await page();
  if (!state.user) return;
  plotToggles($("#toggles"), plots);
  await progress();
  if (deep) {
    const run = await api(`/api/runs/${deep[1]}`);
    const t = Number(params.get("t") || run.start_ns);
    const lo = Math.max(run.start_ns, t - CONTEXT_NS), hi = Math.min(run.end_ns, t + CONTEXT_NS);
    await show({ run_id: run.id, start_ns: lo, end_ns: hi }, null, t);
  } else if (params.get("item")) {
    const id = Number(params.get("item"));
    await show({ item_id: id }, { id });
    if (state.adjudicating) $("#what").textContent += " (adjudication: your verdict is final)";
  } else if (params.get("run")) {
    await show({ run_id: Number(params.get("run")), start_ns: Number(params.get("start")),
      end_ns: Number(params.get("end")) }, null);
  } else {
    await nextItem();
  }
}

start().catch((err) => { fail(err); document.body.dataset.ready = "true"; });
