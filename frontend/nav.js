import { api, ensureLogin } from "/auth.js";

// The header every page shares: links by role, who is logged in, log out. A page for leads
// (or admins) calls page({ role: "lead" }): others see why they cannot use it, and the API
// refuses them anyway.

const LINKS = [
  ["/", "Runs", "annotator"], ["/review.html", "Review", "annotator"],
  ["/dashboard.html", "Dashboard", "lead"], ["/models.html", "Models", "lead"],
  ["/admin.html", "Users", "admin"],
];
const RANK = { annotator: 0, lead: 1, admin: 2 };

export function allowed(user, role) {
  return RANK[user.role] >= RANK[role];
}

export function el(tag, attrs = {}, ...children) {
  // every string goes in as text: nothing a user typed is ever parsed as HTML
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") node.className = v;
    else if (k === "dataset") Object.assign(node.dataset, v);
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else if (v !== undefined && v !== null && v !== false) node.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) {
    if (c !== null && c !== undefined) node.append(c instanceof Node ? c : String(c));
  }
  return node;
}

function header(user) {
  const nav = el("nav", { "aria-label": "main" }, LINKS.filter(([, , r]) => allowed(user, r))
    .map(([href, text]) => el("a", { href, "aria-current": location.pathname === href ? "page" : null }, text)));
  const out = el("button", { type: "button", class: "link", onclick: async () => {
    await api("/api/auth/logout", { method: "POST" }).catch(() => {});
    location.href = "/login.html";
  } }, "log out");
  const who = el("span", { id: "whoami", class: "muted" }, `${user.username} (${user.role})`);
  let h = document.querySelector("header");
  if (!h) { h = el("header"); document.body.prepend(h); }
  h.replaceChildren(el("h1", {}, el("a", { href: "/" }, "PrePARE Annotator")), nav, who, out);
}

export function fail(err, where = "#status") {
  const box = document.querySelector(where);
  if (!box) return;
  box.textContent = err.message;
  box.classList.add("error");
}

// Empty a status box that fail() may have filled, as a new attempt starts.
export function clear(where = "#status") {
  const box = document.querySelector(where);
  if (!box) return;
  box.textContent = "";
  box.classList.remove("error");
}

// Log in, draw the header, check the role; resolves to the user or null when refused.
export async function page({ role = "annotator" } = {}) {
  const user = await ensureLogin();
  header(user);
  if (!allowed(user, role)) {
    document.querySelector("main").replaceChildren(el("section", { id: "refused" },
      el("h2", {}, "Not for your role"),
      el("p", {}, `This page is for ${role}s; you are logged in as ${user.role}.`)));
    document.body.dataset.ready = "true";
    return null;
  }
  return user;
}
