import { api, waitJob } from "/api.js";
import { $, el, fail } from "/dom.js";
import { page } from "/shell.js";
import uPlot from "/vendor/uPlot.esm.js";

// Models for leads: versions with their metrics, the active one, downloads in each format,
// the PR curve, the feature-importance heatmap (signals x lags) and the sweeps' F curves.

const f2 = (v) => (v == null ? "–" : v.toFixed(2));
let pr = null;

async function list() {
  const { models } = await api("/api/models");
  $("#models tbody").replaceChildren(...models.map((m) => {
    // models trained before event metrics show their per-sample grouped figures
    const s = m.summary.events || m.summary.grouped;
    const state = m.active ? el("span", {}, el("b", {}, "active"), m.activation_reason
      ? el("div", { class: "muted why" }, `made active by a lead although not usable: ${m.activation_reason}`) : "")
      : el("span", {},
        el("button", { type: "button", onclick: () => promote(m) }, "make active"),
        m.candidate_why ? el("div", { class: "muted why" }, `a candidate: ${m.candidate_why}`) : "");
    return el("tr", { dataset: { version: m.version } },
      el("td", {}, el("a", { href: `#${m.version}`, onclick: () => detail(m.version) }, m.version)),
      el("td", {}, state),
      el("td", { class: m.verdict.usable ? "verdict-usable" : "verdict-not" }, m.verdict.text),
      el("td", {}, m.preset), el("td", {}, `${m.history_ms} ms`), el("td", {}, `${m.lookahead_ms} ms`),
      el("td", {}, f2(s.precision)), el("td", {}, f2(s.recall)),
      el("td", {}, f2(s.f), s.long ? el("div", { class: "muted" }, `≥100 ms: ${f2(s.long.f)}`) : ""),
      el("td", {}, m.summary.events ? f2(m.summary.events.threshold) : "0.50"),
      el("td", {}, m.created_at.slice(0, 16).replace("T", " ")),
      el("td", {}, el("a", { href: `/api/models/${m.version}/download/onnx`, download: "" }, "onnx")));
  }));
  $("#models-empty").hidden = models.length > 0;
  activeWarning(models.find((m) => m.active));
  return models;
}

// An active version that is not usable (one from before the rule, say) stays active, so
// that no robot loses its safe mode silently; in red until a lead chooses
function activeWarning(active) {
  const box = $("#active-warning");
  box.hidden = !active || active.verdict.usable || Boolean(active.activation_reason);
  if (box.hidden) return;
  box.replaceChildren(`${active.version} is active but not usable: ${active.verdict.text} ` +
    "It stays active so that no robot loses its safe mode. Make a usable version active, or ",
  el("button", { type: "button", onclick: () => promote(active) }, `keep ${active.version} with a reason`), ".");
}

// a version that is not usable needs the lead's reason (kept with it, shown on this page)
async function promote(m) {
  let reason = "";
  if (!m.verdict.usable) {
    reason = (window.prompt(`${m.version} is not usable: ${m.verdict.text}\n` +
      "It will drive the robots' safe mode. Why make it active anyway?") || "").trim();
    if (!reason) return;
  }
  try {
    await api(`/api/models/${m.version}/promote`, { method: "POST", body: JSON.stringify({ reason }) });
  } catch (err) { fail(err); }
  await list();
}

// what each split's figures mean, in a line: why a lead should trust the grouped ones
const SPLIT_WORDS = {
  stratified: "the paper's split: random ticks, so near-copies of a test tick are in training; it flatters the model",
  grouped: "whole runs or 20 s blocks held out: the model never saw anything near a test tick; trust these",
};

function metrics(m) {
  const cards = [el("p", { id: "verdict", class: m.verdict.usable ? "verdict-usable" : "verdict-not" }, m.verdict.text)];
  for (const split of ["stratified", "grouped"]) {
    const s = m.metrics[split];
    if (!s) continue;
    const row = [];
    for (const k of ["precision", "recall", "f"]) {
      row.push(el("div", { class: "card" }, `${k} (${split})`, el("b", {}, f2(s[k].mean)),
        el("span", { class: "muted" }, `± ${f2(s[k].std)} over folds`)));
    }
    cards.push(el("div", { class: "cards", dataset: { split } }, ...row),
      el("p", { class: "muted split-words" }, `per tick, ${split}: ${SPLIT_WORDS[split]}.`));
  }
  const v = m.metrics.validation;      // fewer folds or shorter blocks with few labels
  if (v) {
    cards.push(el("p", { class: v.why ? "why" : "muted", dataset: { validation: v.groups } },
      `validation: ${v.folds}-fold, grouped by ${v.groups}` + (v.why ? ` (${v.why})` : "")));
  }
  $("#metrics").replaceChildren(...cards);
}

// a lead time in words: negative means the alarm came after the slip began
function leadWords(ms) {
  if (ms == null) return "no slip caught";
  if (ms > 0) return "the alarm came before the slip began";
  if (ms < 0) return "negative: the alarm came after the slip began";
  return "the alarm came as the slip began";
}

function eventCards(ev, title) {
  const lead = ev.median_lead_ms == null ? "–" : `${Math.round(ev.median_lead_ms)} ms`;
  return el("div", { class: "cards", dataset: { threshold: String(ev.threshold) } },
    el("div", { class: "card" }, title, el("b", {}, `p_slip > ${f2(ev.threshold)}`),
      el("span", { class: "muted" }, `event F ${f2(ev.f)}`)),
    el("div", { class: "card" }, "slip events caught", el("b", {}, `${ev.caught} of ${ev.events}`),
      el("span", { class: "muted" }, `recall ${f2(ev.recall)}`)),
    el("div", { class: "card" }, "alarms that caught a slip", el("b", {}, `${ev.alarms - ev.false_alarms} of ${ev.alarms}`),
      el("span", { class: "muted" }, `precision ${f2(ev.precision)}`)),
    el("div", { class: "card" }, "false alarms per minute", el("b", {}, f2(ev.false_alarms_per_min)),
      el("span", { class: "muted" }, `over ${f2(ev.minutes)} min`)),
    el("div", { class: "card" }, "median warning lead", el("b", {}, lead),
      el("span", { class: "muted lead-words" }, leadWords(ev.median_lead_ms))));
}

function events(ev) {
  const box = $("#events");
  if (!ev) {
    box.replaceChildren(el("p", { class: "muted" }, "This model was trained before event metrics."));
    return;
  }
  const rows = [eventCards(ev, "recommended threshold, all slip events")];
  // the slides of 100 ms or more alone: what a replay shows; the misses are mostly shorter
  if (ev.long) {
    rows.push(eventCards(ev.long, "recommended threshold, slip events of 100 ms or more"),
      el("p", { class: "muted long-words" }, `${ev.long.short_events_left_out} shorter slip events, ` +
        "and the alarms on them alone, are left out of these figures."));
  }
  // models trained before calibration have no figures at the paper's 0.5
  if (ev.at_paper_threshold) rows.push(eventCards(ev.at_paper_threshold, "the paper's threshold"));
  box.replaceChildren(...rows);
}

let rel = null;

function reliability(cal) {
  if (rel) rel.destroy();
  rel = null;
  const note = $("#reliability-note");
  $("#reliability").replaceChildren();
  if (!cal || !cal.method) {
    note.textContent = cal && cal.why ? `Not calibrated: ${cal.why}.`
      : "This model was trained before calibration: its p_slip is the forest's vote share, not a probability.";
    return;
  }
  // one x axis for both curves (uPlot's rule): each bin's predicted p, the other curve null there
  const pts = (c, k) => c.bins.map((b) => [b.predicted, b.observed, k]);
  const all = [...pts(cal.reliability.raw, 1), ...pts(cal.reliability.calibrated, 2)].sort((a, b) => a[0] - b[0]);
  const xs = all.map((p) => p[0]);
  const ys = (k) => all.map((p) => (p[2] === k ? p[1] : null));
  rel = new uPlot({ width: 520, height: 260, scales: { x: { time: false, range: [0, 1] }, y: { range: [0, 1] } },
    axes: [{ label: "predicted p_slip" }, { label: "observed slip rate" }],
    series: [{ label: "predicted p_slip", value: X_VALUE },
      { label: "vote share (before)", stroke: "#999", width: 2, spanGaps: true, value: nearest },
      { label: "calibrated p_slip", stroke: "#0072b2", width: 2, spanGaps: true, value: nearest }] },
  [xs, ys(1), ys(2)], $("#reliability"));
  const b = (r) => (r.brier == null ? "–" : r.brier.toFixed(4));
  note.textContent = `Each point is a bin of ticks: a calibrated model lies on the diagonal, so p_slip 0.5 ` +
    `means even odds. Measured on ${cal.reliability.calibrated.ticks} grouped out-of-fold ticks, each fold ` +
    `calibrated on the others. Brier score ${b(cal.reliability.raw)} before, ${b(cal.reliability.calibrated)} after.`;
}

// a legend value under the mouse on a curve put on a union x axis: the point nearest the
// mouse's index that the curve has (its own x is another), to 3 decimals
function nearest(u, raw, si, idx) {
  const ys = u.data[si];
  if (idx == null || !ys) return "–";
  for (let d = 0; d < ys.length; d++) {
    for (const k of [idx - d, idx + d]) if (k >= 0 && k < ys.length && ys[k] != null) return ys[k].toFixed(3);
  }
  return "–";
}
const X_VALUE = (u, v) => (v == null ? "–" : v.toFixed(3));

function prCurve(points, ev) {
  if (pr) pr.destroy();
  $("#pr").replaceChildren();
  $("#pr-note").textContent = "";
  if (!points || !points.length) return;
  // two curves on one recall axis: uPlot wants one x array, so each is put on the union
  const sample = [...points].sort((a, b) => a[0] - b[0]);
  const evPts = ev && ev.curve ? ev.curve.map((c) => [c.recall, c.precision]).sort((a, b) => a[0] - b[0]) : [];
  const xs = [...new Set([...sample.map((p) => p[0]), ...evPts.map((p) => p[0])])].sort((a, b) => a - b);
  const at = (pts) => xs.map((x) => { const p = pts.find((q) => q[0] === x); return p ? p[1] : null; });
  pr = new uPlot({ width: 520, height: 260, scales: { x: { time: false, range: [0, 1] }, y: { range: [0, 1] } },
    axes: [{ label: "recall" }, { label: "precision" }],
    series: [{ label: "recall", value: X_VALUE },
      { label: "per sample", stroke: "#0072b2", width: 2.5, spanGaps: true, value: nearest },
      { label: "per event", stroke: "#b35900", width: 3, spanGaps: true, points: { show: true, size: 6 }, value: nearest }] },
  [xs, at(sample), at(evPts)], $("#pr"));
  if (ev) {
    $("#pr-note").textContent = `The threshold ${f2(ev.threshold)} (${ev.chosen_by}) sits at event recall ` +
      `${f2(ev.recall)}, precision ${f2(ev.precision)}.`;
  }
}

// viridis at five stops: a sequential, colour-blind-safe scale, dark for little
const VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
function viridis(f) {
  const x = Math.max(0, Math.min(1, f)) * (VIRIDIS.length - 1), k = Math.min(Math.floor(x), VIRIDIS.length - 2);
  const c = VIRIDIS[k].map((v, i) => Math.round(v + (VIRIDIS[k + 1][i] - v) * (x - k)));
  return `rgb(${c.join(",")})`;
}

const KIND_WORDS = { position: "joint positions", velocity: "joint velocities", effort: "joint efforts",
  departure: "foot departure speed", slide_max: "foot slide (max)", slide_mean: "foot slide (mean)",
  load_max: "foot load (max)", friction_max: "foot friction use (max)" };

// a feature's name in words: "FL knee velocity"
function featureName(channel) {
  const [sig, kind] = channel.split(".");
  const [leg, joint] = sig.split("_");
  const part = { hx: "hip x", hy: "hip y", kn: "knee", foot: "foot" }[joint] || joint;
  return `${leg.toUpperCase()} ${part} ${kind.replace("_", " ")}`;
}

// the importance summed by signal kind (rows) and lag (columns), a colour scale, and the
// ten most important single features named
function heatmap(imp) {
  const c = $("#importance"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  $("#importance-top").replaceChildren();
  if (!imp) return;
  const kinds = [...new Set(imp.channels.map((n) => n.split(".")[1]))];
  const grid = kinds.map(() => imp.lags.map(() => 0));
  imp.channels.forEach((name, r) => imp.values[r].forEach((v, k) => {
    if (v != null) grid[kinds.indexOf(name.split(".")[1])][k] += v;
  }));
  const left = 170, top = 10, bottom = 44, right = 90, cols = imp.lags.length;
  const w = (c.width - left - right) / cols, h = (c.height - top - bottom) / kinds.length;
  const max = Math.max(...grid.flat(), 1e-12);
  g.font = "12px sans-serif";
  g.textBaseline = "middle";
  kinds.forEach((kind, r) => {
    g.fillStyle = "#222";
    g.fillText(KIND_WORDS[kind] || kind, 4, top + (r + 0.5) * h);
    grid[r].forEach((v, k) => {
      g.fillStyle = viridis(v / max);
      g.fillRect(left + k * w, top + r * h, w - 1, h - 1);
    });
  });
  g.fillStyle = "#222";
  g.textBaseline = "top";
  const every = Math.ceil(cols / 12);
  imp.lag_ms.forEach((ms, k) => { if (k % every === 0) g.fillText(ms ? `-${ms}` : "0", left + k * w, c.height - bottom + 4); });
  g.fillText("lag before the predicted tick [ms]", left, c.height - 18);
  const x0 = c.width - right + 20;   // the colour scale: share of the model's total importance
  for (let y = 0; y < c.height - top - bottom; y++) {
    g.fillStyle = viridis(1 - y / (c.height - top - bottom));
    g.fillRect(x0, top + y, 16, 1);
  }
  g.fillStyle = "#222";
  g.textBaseline = "middle";
  g.fillText(max.toFixed(3), x0 + 20, top + 6);
  g.fillText("0", x0 + 20, c.height - bottom - 6);
  c.dataset.channels = String(imp.channels.length);
  c.dataset.kinds = String(kinds.length);
  const flat = imp.channels.flatMap((name, r) => imp.values[r].map((v, k) => ({ name, ms: imp.lag_ms[k], v })))
    .filter((f) => f.v != null).sort((a, b) => b.v - a.v).slice(0, 10);
  $("#importance-top").replaceChildren(...flat.map((f) =>
    el("li", {}, `${featureName(f.name)}, ${f.ms} ms before: ${(f.v * 100).toFixed(1)}% of the importance`)));
}

async function detail(version) {
  const m = await api(`/api/models/${version}`);
  $("#detail").hidden = false;
  $("#detail-title").textContent = `${m.version}${m.active ? " (active)" : ""}: ${m.preset} preset, ` +
    `history ${m.history_ms} ms, look-ahead ${m.lookahead_ms} ms`;
  $("#downloads").replaceChildren(...["onnx", "skops", "card"].map((fmt) =>
    el("a", { href: `/api/models/${m.version}/download/${fmt}`, download: "", dataset: { fmt },
      style: "margin-right:1em" }, fmt === "card" ? "model card (json)" : fmt)));
  metrics(m);
  cardView(m);
  events(m.metrics.events);
  prCurve(m.metrics.pr_curve, m.metrics.events);
  reliability(m.metrics.calibration);
  heatmap(m.metrics.importance);
}

// how slip spans became rows (models trained before the gate say nothing)
function spanRule(l) {
  if (!l) return "";
  return l.span_gate_min_ms
    ? `; slip spans longer than ${l.span_gate_min_ms / 1000} s kept only near the detection's own slip flags (${l.span_ticks_gated} ticks left out)`
    : "; slip spans as labelled";
}

// the model card as a page: what a lead checks before deploying, the JSON one click away
function cardView(m) {
  const th = m.metrics.events ? m.metrics.threshold : 0.5;
  const cal = m.metrics.calibration;
  const rows = [
    ["version", `${m.version}${m.active ? " (active)" : ""}`],
    ["may drive the robot", m.verdict.usable ? "yes: its verdict is usable"
      : m.activation_reason ? `made active by a lead although not usable: ${m.activation_reason}`
        : "no: not usable, so it never becomes active by itself"],
    ["trained", `${m.created_at.slice(0, 16).replace("T", " ")} on runs ${m.runs.join(", ")}, ${m.rows} rows, in ${Math.round(m.train_seconds)} s`],
    ["preset", `${m.preset}: history ${m.history_ms} ms, look-ahead ${m.lookahead_ms} ms`],
    ["recommended safe-mode threshold", `p_slip > ${f2(th)} (the paper's: 0.5)`],
    ["p_slip", cal && cal.method ? `calibrated (${cal.method}, ${cal.fit_on})` : "the forest's vote share (not calibrated)"],
    ["labels", `snapshot ${m.label_snapshot}${spanRule(m.metrics.labels)}`],
    ["code", m.code_version],
    ...Object.entries(m.files).map(([fmt, f]) => [`${fmt} file`, `${f.name}, ${f.bytes} bytes, sha256 ${f.sha256}`]),
  ];
  $("#card").replaceChildren(el("table", {}, el("tbody", {}, ...rows.map(([k, v]) =>
    el("tr", {}, el("th", { scope: "row" }, k), el("td", {}, v))))),
  el("p", {}, el("a", { href: `/api/models/${m.version}/download/card`, dataset: { fmt: "card" } },
    "the card as JSON")));
}

const sweepCharts = [];

async function sweeps() {
  const { experiments } = await api("/api/experiments");
  sweepCharts.splice(0).forEach((u) => u.destroy());
  $("#sweeps").replaceChildren();
  for (const x of experiments) {
    const pts = [...x.points].sort((a, b) => a.x_ms - b.x_ms);
    const fig = el("figure", { dataset: { experiment: x.kind } },
      el("figcaption", {}, `sweep ${x.id}: precision, recall and F (grouped CV) against ` +
        `${x.kind === "lookahead" ? "look-ahead" : "history length"} [ms] `,
        el("a", { href: `/api/experiments/${x.id}/plot.svg` }, "(as SVG)")));
    $("#sweeps").append(fig);
    const col = (k) => pts.map((p) => p.full.grouped[k]);
    sweepCharts.push(new uPlot({ width: 560, height: 240,
      scales: { x: { time: false }, y: { range: [0, 1] } }, axes: [{ label: `${x.kind} [ms]` }, {}],
      series: [{}, { label: "precision", stroke: "#1f77b4", width: 2, points: { show: true } },
        { label: "recall", stroke: "#ff7f0e", width: 2, points: { show: true } },
        { label: "F", stroke: "#000", width: 2.5, points: { show: true } }] },
    [pts.map((p) => p.x_ms), col("precision"), col("recall"), col("f")], fig));
  }
}

async function follow(job, box) {
  const done = await waitJob(job, (j) => {
    box.textContent = `job ${j.id}: ${j.stage || j.status} ${(j.progress * 100).toFixed(0)}%`;
  }, 1000);
  box.textContent = `job ${done.id}: done`;
}

$("#train").addEventListener("click", async () => {
  try {
    const { job, note } = await api("/api/train", { method: "POST", body: "{}" });
    watching.add(job.id);
    if (note) $("#train-note").textContent = note;   // joined or queued behind another
    await follow(job, $("#train-status"));
    await trainings();
  } catch (err) { $("#train-status").textContent = err.message; }
});
for (const b of document.querySelectorAll("[data-sweep]")) {
  b.addEventListener("click", async () => {
    try {
      const { job } = await api("/api/experiments", { method: "POST", body: JSON.stringify({ kind: b.dataset.sweep }) });
      await follow(job, $("#sweep-status"));
      await sweeps();
    } catch (err) { $("#sweep-status").textContent = err.message; }
  });
}

// Trainings in view: every queued or running training (a lead's or an automatic one) with
// its progress; when one lands, the list is read again and its version opened.
const watching = new Set();

async function trainings() {
  const { jobs } = await api("/api/jobs?limit=50");
  const open = jobs.filter((j) => j.kind === "train" && (j.status === "queued" || j.status === "running"));
  $("#trainings").replaceChildren(...open.map((j) => el("li", { dataset: { job: String(j.id) } },
    `job ${j.id} (${j.created_by ? `by ${j.created_by}` : "automatic retraining"}): ${j.status} ` +
    `${Math.round(j.progress * 100)}%${j.stage ? `, ${j.stage}` : ""}`)));
  $("#trainings-none").hidden = open.length > 0;
  const landed = [...watching].filter((id) => !open.some((j) => j.id === id));
  open.forEach((j) => watching.add(j.id));
  if (landed.length) {
    landed.forEach((id) => watching.delete(id));
    const models = await list();
    const fresh = models.find((m) => landed.includes(m.job_id));
    if (fresh) await detail(fresh.version);
  }
}

function pollTrainings() {
  trainings().catch(() => {}).finally(() => setTimeout(pollTrainings, watching.size ? 1500 : 5000));
}

async function main() {
  if (!(await page({ role: "lead" }))) return;
  const models = await list();
  const active = models.find((m) => m.active) || models[0];
  if (active) await detail(active.version);
  await trainings();
  await sweeps();
  document.body.dataset.ready = "true";
  setTimeout(pollTrainings, watching.size ? 1500 : 5000);
}

main().catch((err) => { fail(err); document.body.dataset.ready = "true"; });
