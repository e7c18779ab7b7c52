import { api } from "/api.js";
import { $, clear, el, fail } from "/dom.js";
import { page } from "/shell.js";

// Users and the audit log, for admins.


async function users() {
  const { users: list } = await api("/api/users");
  $("#users tbody").replaceChildren(...list.map((u) => el("tr", { dataset: { user: u.username } },
    el("td", {}, u.username),
    el("td", {}, el("select", { "aria-label": `role of ${u.username}`, onchange: (e) => patch(u.id, { role: e.target.value }) },
      ["annotator", "lead", "admin"].map((r) => el("option", { selected: r === u.role }, r)))),
    el("td", {}, u.disabled ? "disabled" : u.must_change ? "must change password" : "active"),
    el("td", {}, u.created_at.slice(0, 16).replace("T", " ")),
    el("td", {}, el("button", { type: "button", onclick: () => patch(u.id, { disabled: !u.disabled }) },
      u.disabled ? "enable" : "disable")))));
}

async function patch(id, body) {
  try {
    await api(`/api/users/${id}`, { method: "PATCH", body: JSON.stringify(body) });
  } catch (err) { fail(err); }
  await users();
  await audit();
}

async function audit() {
  const { entries } = await api("/api/audit?limit=200");
  $("#audit tbody").replaceChildren(...entries.map((a) => el("tr", {},
    el("td", {}, a.at.slice(0, 19).replace("T", " ")), el("td", {}, a.actor), el("td", {}, a.action),
    el("td", {}, a.target), el("td", { class: "muted" }, JSON.stringify(a.detail)))));
  damage(entries.filter((a) => a.action === "database damaged"));
}

// The start-up check of the write-ahead log (backend/prepare/_wal.py) found committed work
// that SQLite could not replay: said at the top, not only as one line of the log.
function damage(found) {
  const box = $("#damage");
  box.hidden = !found.length;
  box.replaceChildren(...found.map((a) => el("p", {},
    `${a.at.slice(0, 19).replace("T", " ")} UTC: ${a.detail.why}. ${a.detail.lost_commits} ` +
    "committed transactions were lost at start-up (the damaged log is kept as " +
    `${a.detail.kept_copy}). To get them back, stop the app and its worker, then restore the latest backup with ` +
    "prepare restore.")));
}

$("#new-user").addEventListener("submit", async (e) => {
  e.preventDefault();
  clear();
  try {
    const r = await api("/api/users", { method: "POST", body: JSON.stringify({
      username: $("#new-username").value.trim(), role: $("#new-role").value }) });
    $("#new-username").value = "";
    try {
      await users();
      await audit();
    } finally {
      // Last, so that once it is on screen the tables list the new user; and whatever the
      // refresh did, for the server will never tell this password again.
      $("#once").textContent = `${r.user.username}: one-time password ${r.one_time_password} ` +
        "(shown once; they change it at first log-in)";
    }
  } catch (err) { fail(err); }
});

async function main() {
  if (!(await page({ role: "admin" }))) return;
  await users();
  await audit();
  document.body.dataset.ready = "true";
}

main().catch((err) => { fail(err); document.body.dataset.ready = "true"; });
