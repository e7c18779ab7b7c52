import { api } from "/api.js";
import { $ } from "/dom.js";
import { sameOriginPath } from "/shell.js";

const safeNext = sameOriginPath(new URLSearchParams(location.search).get("next"));
let oldPassword = "";

function fail(err) {
  $("#status").textContent = err.message;
  $("#status").classList.add("error");
}

$("#login").addEventListener("submit", async (e) => {
  e.preventDefault();
  try {
    oldPassword = $("#password").value;
    const { user } = await api("/api/auth/login", { method: "POST",
      body: JSON.stringify({ username: $("#username").value, password: oldPassword }) });
    if (user.must_change) {
      $("#login-section").hidden = true;
      $("#change-section").hidden = false;
      return;
    }
    location.href = safeNext;
  } catch (err) { fail(err); }
});

$("#change").addEventListener("submit", async (e) => {
  e.preventDefault();
  try {
    await api("/api/auth/password", { method: "POST",
      body: JSON.stringify({ old: oldPassword, new: $("#new-password").value }) });
    location.href = safeNext;
  } catch (err) { fail(err); }
});
