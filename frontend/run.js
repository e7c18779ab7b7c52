import { api, waitJob } from "/api.js";
import { $, clear, el, fail } from "/dom.js";
import { page } from "/shell.js";
import uPlot from "/vendor/uPlot.esm.js";

// A run's page: its summary, the deployment replay (p_slip, safe mode, confirmed slips) and
// the slip-risk map. User strings go in as text only.

const runId = Number(new URLSearchParams(location.search).get("run"));



async function showDeployment() {
  const { deployments } = await api(`/api/runs/${runId}/deployments`);
  if (!deployments.length) return false;
  const dep = await api(`/api/runs/${runId}/deployment`);
  const { models } = await api("/api/models").catch(() => ({ models: [] }));
  const model = models.find((m) => m.version === dep.model);
  const warn = $("#deploy-warning");
  warn.hidden = !model || model.verdict.usable;
  if (model && !model.verdict.usable) {
    warn.textContent = `This replay ran ${model.version}, which is not usable: ${model.verdict.text} ` +
      "Its safe-mode figures below do not say that a robot would be kept safe.";
  }
  const counts = $("#counts");
  counts.replaceChildren();
  counts.append(el("li", {}, `model ${dep.model} (look-ahead ${dep.lookahead_ms} ms)`));
  counts.append(el("li", {}, `safe mode at ${dep.threshold_rule || `p_slip > ${dep.threshold}`}`));
  counts.append(el("li", {}, `${dep.slips_preceded_by_safe_mode} of ${dep.slips} confirmed slips began in safe mode; ` +
    `${dep.slips_in_safe_mode_by_their_end} were in safe mode by their end`));
  counts.append(el("li", {}, `safe mode ${(dep.safe_time_share * 100).toFixed(0)}% of the time`));
  const leads = dep.lead_ms.filter((v) => v !== null);
  if (leads.length) counts.append(el("li", {}, `warning lead times: ${leads.map((v) => `${(v / 1000).toFixed(1)} s`).join(", ")}`));
  const stamp = Date.now();
  $("#timeline").src = `/api/runs/${runId}/deployment.svg?t=${stamp}`;
  $("#timeline").hidden = false;
  const risk = $("#risk");
  risk.onerror = () => { risk.hidden = true; $("#risk-none").hidden = false; };
  risk.onload = () => { risk.hidden = false; $("#risk-none").hidden = true; };
  if (dep.risk) risk.src = `/api/runs/${runId}/risk-map?format=svg&t=${stamp}`;
  else { risk.hidden = true; $("#risk-none").hidden = false; }   // no odometry: no map to ask for
  document.body.dataset.deployment = "shown";
  return true;
}

async function deploy() {
  const bar = $("#deploy-progress");
  bar.hidden = false;
  const model = $("#deploy-model").value || "active";
  const { job } = await api(`/api/runs/${runId}/deployment`, { method: "POST",
    body: JSON.stringify({ model }) });
  try {
    await waitJob(job, (j) => {
      bar.value = j.progress;
      $("#status").textContent = `deployment replay: ${j.stage || j.status}`;
    });
  } finally {
    bar.hidden = true;
  }
  clear();
  await showDeployment();
}

// The detection in force: what flagged the items, and how the stance-foot speed was
// computed (the vertical, the velocity reference and the stance rule depend on what the log
// has: odometry, an IMU, contact sensors, efforts).
async function showDetection(dl) {
  let det;
  try {
    det = await api(`/api/runs/${runId}/detection`);
  } catch (err) {
    if (err.status === 404) return;          // not detected yet
    throw err;
  }
  const cue = det.params.cue;
  const p = det.params;
  const point = p.threshold != null
    ? `${p.threshold.toFixed(3)}${p.unit ? ` ${p.unit}` : ""}${p.peaks ? ", items centred on the cue's peaks" : ""}`
    : `the top ${((p.contamination || 0) * 100).toFixed(1)}% of ticks`;
  const rows = [["detector", det.detector], ["operating point", point],
    ["review items", det.items.length],
    ["effort reduction", `${(det.effort_reduction * 100).toFixed(0)}%`]];
  if (cue) {
    const where = cue.point === "contact" ? "contact point" : "foot centre";
    rows.push(["foot speed", `of the ${where}, vertical from ${cue.vertical}, reference ${cue.reference}`]);
    if (cue.stance) rows.push(["stance", cue.stance]);
    if (cue.meaning) rows.push(["what it means", cue.meaning]);
    if (cue.noise_floor_mps != null) {
      rows.push(["noise floor", `${cue.noise_floor_mps.toFixed(3)} m/s (what resting feet show one sample in ten; the score is the speed above it)`]);
    }
  }
  for (const [k, v] of rows) {
    const dt = document.createElement("dt"), dd = document.createElement("dd");
    dt.textContent = k;
    dd.textContent = v;
    dl.append(dt, dd);
  }
  showHeld(dl, det);
}

// Candidates past the review budget wait out of the queue until a lead releases them.
function showHeld(dl, det) {
  const held = det.held || [];
  if (!held.length) return;
  const budget = det.params.budget || {};
  const dt = document.createElement("dt"), dd = document.createElement("dd");
  dt.textContent = "waiting";
  dd.id = "held";
  dd.textContent = `${held.length} more candidates wait: the review budget keeps at least ` +
    `${Math.round((budget.min_effort_reduction || 0) * 100)}% of the run out of review. `;
  const button = el("button", { type: "button", id: "release" }, `Release ${held.length} into the queue`);
  button.addEventListener("click", () => release(button).catch(fail));
  dd.append(button);
  dl.append(dt, dd);
}

async function release(button) {
  button.disabled = true;
  const det = await api(`/api/runs/${runId}/release`, { method: "POST" });
  $("#held").textContent = `released: ${det.items.length} items in the queue, effort reduction ` +
    `${(det.effort_reduction * 100).toFixed(0)}%`;
}

const SCORE_SPAN_NS = 10 * 60e9;     // the traces endpoint's most per request

// The detector's score over the run's first ten minutes with the flagged ticks marked: what
// made the items (a lead's view; blind review never shows the flags)
async function showScore(run) {
  const end = Math.min(run.end_ns, run.start_ns + SCORE_SPAN_NS);
  const { anomaly } = await api(`/api/runs/${runId}/traces?start_ns=${run.start_ns}&end_ns=${end}`);
  if (!anomaly || !anomaly.t_ns.length) {
    $("#score-note").textContent = "No score yet: the run has not been through detection.";
    return;
  }
  const x = anomaly.t_ns.map((t) => (t - run.start_ns) / 1e9);
  const flagged = anomaly.score.map((v) => (anomaly.cutoff != null && v != null && v >= anomaly.cutoff ? v : null));
  new uPlot({ width: Math.min(900, $("#score").clientWidth || 900), height: 220,
    scales: { x: { time: false } }, axes: [{ label: "s from the run's start" }, { label: "score" }],
    series: [{ label: "t [s]" }, { label: "anomaly score", stroke: "#5e3c99", width: 1.2 },
      { label: "flagged", stroke: "#c0392b", paths: () => null, points: { show: true, size: 5, fill: "#c0392b" } }] },
  [x, anomaly.score, flagged], $("#score"));
  $("#score").dataset.flagged = String(flagged.filter((v) => v != null).length);
  $("#score-note").textContent = `Red: ticks at or above the lowest flagged score ${anomaly.cutoff == null ? "–" : anomaly.cutoff.toFixed(3)}` +
    (end < run.end_ns ? "; the first ten minutes of the run." : ".");
}

// Any version can be replayed, not only the active one (a candidate, before promoting it).
async function listModels() {
  const { models } = await api("/api/models");
  const select = $("#deploy-model");
  select.replaceChildren(...models.map((m) => {
    const opt = document.createElement("option");
    opt.value = m.version;
    opt.textContent = `${m.version}${m.active ? " (active)" : " (candidate)"}`;
    opt.selected = m.active;
    return opt;
  }));
  $("#deploy").disabled = models.length === 0;
}

async function main() {
  const run = await api(`/api/runs/${runId}`);
  $("#what").textContent = `run ${run.id}`;
  const dl = $("#summary");
  for (const [k, v] of [["file", run.file_name], ["site", run.site ?? "—"],
    ["duration", `${run.duration_s.toFixed(1)} s`], ["signals", run.signals_present.length],
    ["robot", run.robot], ["odometry", run.has_base_pose ? "yes" : "no"]]) {
    const dt = document.createElement("dt"), dd = document.createElement("dd");
    dt.textContent = k;
    dd.textContent = v;
    dl.append(dt, dd);
  }
  await showDetection(dl);
  await showScore(run).catch(fail);
  await listModels();
  if (!(await showDeployment())) $("#risk-none").hidden = false;
  document.body.dataset.ready = "true";
}

$("#deploy").addEventListener("click", () => deploy().catch(fail));
page().then((user) => user && main()).catch(fail);
