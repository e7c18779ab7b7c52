import { api, csrfToken, ensureLogin } from "/auth.js";

// The app shell: upload with progress, then the ingest job's progress, and the run list.
// Every user-supplied string goes into the page as text (textContent), never as HTML.

const $ = (sel) => document.querySelector(sel);


function cell(row, text) {
  const td = document.createElement("td");
  td.textContent = text;
  row.appendChild(td);
}

async function loadRuns() {
  const { runs } = await api("/api/runs");
  const tbody = $("#runs tbody");
  tbody.replaceChildren();
  for (const run of runs) {
    const tr = document.createElement("tr");
    tr.dataset.runId = run.id;
    cell(tr, run.id);
    const name = document.createElement("td");
    const link = document.createElement("a");
    link.href = `/run.html?run=${run.id}`;
    link.textContent = run.file_name;
    name.appendChild(link);
    tr.appendChild(name);
    cell(tr, run.format);
    cell(tr, run.site ?? "—");
    cell(tr, `${run.duration_s.toFixed(1)} s`);
    cell(tr, run.samples);
    cell(tr, run.signals_present.length);
    cell(tr, run.robot_model);
    tbody.appendChild(tr);
  }
  $("#runs-empty").hidden = runs.length > 0;
}

function upload(file, site) {
  // XMLHttpRequest, not fetch: only it reports upload progress.
  return new Promise((resolve, reject) => {
    const form = new FormData();
    form.append("file", file);
    if (site) form.append("site", site);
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

async function waitForJob(job) {
  while (!["done", "failed", "cancelled"].includes(job.status)) {
    showProgress(job.progress, `ingest: ${job.stage || job.status}`);
    await new Promise((r) => setTimeout(r, 300));
    job = await api(`/api/jobs/${job.id}`);
  }
  if (job.status === "failed") throw new Error(job.error.message);
  return job;
}

$("#upload-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const status = $("#upload-status");
  status.classList.remove("error");
  try {
    const { job } = await upload($("#upload-file").files[0], $("#upload-site").value.trim());
    const done = await waitForJob(job);
    const run = await api(`/api/runs/${done.result.run_id}`);
    showProgress(1, "done");
    status.textContent = `${done.result.existing ? "Already ingested as" : "Ingested as"} run ` +
      `${run.id}: ${run.duration_s.toFixed(1)} s, ${run.signals_present.length} signals`;
    await loadRuns();
  } catch (err) {
    status.classList.add("error");
    status.textContent = err.message;
  }
});

// Jobs still queued or running (the demo on first start, uploads): progress until they end.
async function pollJobs() {
  const { jobs } = await api("/api/jobs?limit=20");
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
  if (pollJobs.active > 0 && active.length === 0) await loadRuns();
  pollJobs.active = active.length;
  setTimeout(pollJobs, active.length ? 500 : 3000);
}
pollJobs.active = 0;

api("/api/health").then((h) => { $("#version").textContent = `v${h.version}`; });
ensureLogin().then((user) => {
  $("#whoami").textContent = `${user.username} (${user.role})`;
  pollJobs();
  return loadRuns();
}).then(() => { document.body.dataset.ready = "true"; }).catch(() => {});
