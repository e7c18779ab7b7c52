import { api, csrfToken, waitJob } from "/api.js";
import { $, clear, el, fail } from "/dom.js";
import { page } from "/shell.js";

// The runs page: upload (drag and drop or the picker) with progress, then the ingest and
// detection jobs' progress, then the run's summary; the run list. Every user-supplied string
// goes into the page as text (textContent), never as HTML.

// a robot's name as the upload form lists it (its option), else its id
function robotName(robot) {
  const option = document.querySelector(`#upload-robot option[value="${CSS.escape(robot || "")}"]`);
  return option && robot ? option.textContent : robot || "Boston Dynamics Spot";
}

const state = { user: null };

// a lead's work list (an annotator sees the runs only: the counts show verdicts in aggregate)
async function workOf(user) {
  if (!user || user.role === "annotator") return null;
  const { runs } = await api("/api/worklist");
  return new Map(runs.map((w) => [w.run_id, w]));
}

function workCells(tr, w) {
  if (!w) {
    for (let k = 0; k < 7; k++) tr.append(el("td", {}, "–"));
    return;
  }
  tr.append(el("td", {}, w.items));
  // the team's counts, the audits under the reviewed items (a column of their own made the
  // table wider than its card at 1400 px)
  tr.append(el("td", {}, w.reviewed, el("br"),
    el("span", { class: "muted", dataset: { audits: "" } }, `audits ${w.audits_reviewed}/${w.audits}`)));
  tr.append(el("td", { dataset: { yours: String(w.left) } }, w.team_left));
  tr.append(el("td", {}, w.confirmed_slips));
  tr.append(el("td", {}, w.effort_reduction == null ? "–" : `${(w.effort_reduction * 100).toFixed(0)}%`));
  tr.append(el("td", {}, w.detection.state === "done" ? `done (${w.detection.detector})` : w.detection.state));
  const t = w.training;
  tr.append(el("td", {}, t.model ? `${t.model}${t.labels_since ? `, ${t.labels_since} labels since` : ", up to date"}`
    : (w.reviewed ? "none yet: train one" : "none yet")));
}

async function loadRuns() {
  const [{ runs }, work] = await Promise.all([api("/api/runs"), workOf(state.user)]);
  const tbody = $("#runs tbody");
  tbody.replaceChildren();
  for (const th of document.querySelectorAll("#runs th[data-work]")) th.hidden = !work;
  for (const run of runs) {
    const tr = document.createElement("tr");
    tr.dataset.runId = run.id;
    tr.append(el("td", {}, run.id));
    tr.append(el("td", {}, run.file_name));
    tr.append(el("td", {}, run.site ?? "—"));
    tr.append(el("td", {}, `${run.duration_s.toFixed(1)} s`));
    if (work) workCells(tr, work.get(run.id));
    tr.append(el("td", {}, `${run.format}, ${run.signals_present.length}/36 signals`, el("br"),
      `${robotName(run.robot)} (${run.robot_model})`));
    const left = work && work.get(run.id) ? work.get(run.id).left : null;
    const review = left === null ? "review this run" : left ? `Review ${left} item${left > 1 ? "s" : ""}` : "nothing left";
    // each link's accessible name says which run it opens (a screen reader lists them alone)
    const named = (text) => `${text}: run ${run.id}, ${run.file_name}`;
    tr.appendChild(el("td", { class: "links" },
      el("a", { href: `/review.html?queue_run=${run.id}`, dataset: { review: String(run.id) },
        "aria-label": named(review) }, review), el("br"),
      el("a", { href: `/runs/${run.id}?t=${run.start_ns}`, dataset: { signals: String(run.id) },
        "aria-label": named("signals and 3D") }, "signals and 3D"), el("br"),
      el("a", { href: `/run.html?run=${run.id}`, dataset: { deployment: String(run.id) },
        "aria-label": named("deployment and risk map") }, "deployment and risk map")));
    tbody.appendChild(tr);
  }
  $("#runs-empty").hidden = runs.length > 0;
  await primaryAction(work);
}

// the page's one primary action: review what the queue will serve this user
async function primaryAction(work) {
  const left = work ? [...work.values()].reduce((n, w) => n + w.left, 0)
    : (await api("/api/stats")).items_left;
  const a = $("#review-all");
  a.textContent = left ? `Review ${left} item${left > 1 ? "s" : ""}` : "Nothing left to review";
  a.dataset.left = String(left ?? 0);
}

function upload(file, site, robot) {
  // XMLHttpRequest, not fetch: only it reports upload progress.
  return new Promise((resolve, reject) => {
    const form = new FormData();
    form.append("file", file);
    if (site) form.append("site", site);
    if (robot) form.append("robot", robot);
    const xhr = new XMLHttpRequest();
    xhr.open("POST", "/api/runs");
    xhr.setRequestHeader("X-CSRF-Token", csrfToken());
    xhr.upload.onprogress = (e) => {
      if (e.lengthComputable) showProgress(e.loaded / e.total, "uploading");
    };
    xhr.onload = () => {
      const body = JSON.parse(xhr.responseText || "{}");
      if (xhr.status >= 400) reject(new Error(body.error ? body.error.message : xhr.statusText));
      else resolve(body);
    };
    xhr.onerror = () => reject(new Error("the upload failed: the server cannot be reached"));
    xhr.send(form);
  });
}

function showProgress(fraction, stage) {
  const bar = $("#upload-progress");
  bar.hidden = false;
  bar.value = fraction;
  $("#upload-status").textContent = `${stage} ${(fraction * 100).toFixed(0)}%`;
}

function waitForJob(job, what) {
  return waitJob(job, (j) => showProgress(j.progress, `${what}: ${j.stage || j.status}`));
}

async function summary(run, detectJob) {
  const box = $("#summary");
  const rows = [["run", `${run.id}: ${run.file_name}`], ["duration", `${run.duration_s.toFixed(1)} s`],
    ["signals present", `${run.signals_present.length} of 36`], ["Spot model", run.robot_model]];
  if (detectJob) {
    const det = await api(`/api/runs/${run.id}/detection`);
    rows.push(["items queued", det.items.length],
      ["effort reduction", `${(det.effort_reduction * 100).toFixed(1)}% of frames need no look`]);
  }
  const { models } = await api("/api/models");
  const active = models.find((m) => m.active);
  rows.push(["slip model in use", active ? active.version : "none yet (train one from labels)"]);
  box.replaceChildren(...rows.flatMap(([k, v]) => [el("dt", {}, k), el("dd", { dataset: { key: k } }, v)]));
  box.hidden = false;
}

async function handle(file) {
  const status = $("#upload-status");
  clear("#upload-status");
  $("#summary").hidden = true;
  try {
    const { job } = await upload(file, $("#upload-site").value.trim(), $("#upload-robot").value);
    const done = await waitForJob(job, "ingest");
    const run = await api(`/api/runs/${done.result.run_id}`);
    let detect = null;
    if (done.result.detect_job) {
      detect = await waitForJob(await api(`/api/jobs/${done.result.detect_job}`), "detection");
    }
    await Promise.all([summary(run, detect), loadRuns()]);
    // the words last: once they show, the summary and the run list are there too
    showProgress(1, "done");
    status.textContent = `${done.result.existing ? "Already ingested as" : "Ingested as"} run ` +
      `${run.id}: ${run.duration_s.toFixed(1)} s, ${run.signals_present.length} signals`;
  } catch (err) {
    fail(err, "#upload-status");
  }
}

$("#upload-form").addEventListener("submit", (event) => {
  event.preventDefault();
  handle($("#upload-file").files[0]);
});

const drop = $("#drop");
drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (e) => {
  e.preventDefault();
  drop.classList.remove("over");
  if (e.dataTransfer.files.length) handle(e.dataTransfer.files[0]);
});

// Jobs still queued or running (the demo on first start, uploads): progress until they end.
// A failed look is shown and tried again, more slowly: the list must not freeze in silence.
async function pollJobs() {
  let jobs;
  try {
    ({ jobs } = await api("/api/jobs?limit=20"));
    clear();
  } catch (err) {
    fail(new Error(`the job list cannot be loaded: ${err.message}`));
    setTimeout(pollJobs, 5000);
    return;
  }
  const active = jobs.filter((j) => j.status === "queued" || j.status === "running");
  const list = $("#jobs");
  list.replaceChildren();
  for (const job of active) {
    const li = document.createElement("li");
    li.dataset.jobId = job.id;
    li.textContent = `job ${job.id} (${job.kind}): ${job.stage || job.status} ` +
      `${(job.progress * 100).toFixed(0)}%`;
    list.appendChild(li);
  }
  $("#jobs-section").hidden = active.length === 0;
  await showWorker();
  if (pollJobs.active > 0 && active.length === 0) await loadRuns();
  pollJobs.active = active.length;
  setTimeout(pollJobs, active.length ? 500 : 3000);
}
pollJobs.active = 0;

// A worker that died runs no job: the queue would wait in silence. Say so while it restarts.
async function showWorker() {
  const h = await api("/api/health").catch(() => null);
  const w = h && h.worker;
  const box = $("#worker-status");
  const down = w && (w.state === "restarting" || w.state === "dead");
  box.hidden = !down;
  if (!down) return;
  box.textContent = w.state === "dead"
    ? "The job worker is not running: queued jobs wait until the app is started again."
    : `The job worker ${w.last_exit}; restarting it in ${w.retry_in_s} s ` +
      `(${w.restarts} restarts). Queued jobs wait until it is back.`;
}

api("/api/health").then((h) => { document.title = `PrePARE Annotator v${h.version}`; }).catch(fail);
page().then((user) => {
  if (!user) return;
  state.user = user;
  $("#upload-section").hidden = user.role === "annotator";      // uploads are for leads
  pollJobs();
  return loadRuns();
}).then(() => { document.body.dataset.ready = "true"; }).catch((err) => {
  fail(err);
  document.body.dataset.ready = "true";
});
