import { api, ensureLogin } from "/api.js";
import { el } from "/dom.js";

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

// A damaged database is said on every page, with what to do (health says it; the API
// answers 503 where a damaged page is read)
async function damageBanner() {
  const h = await api("/api/health").catch(() => null);
  if (!h || h.status !== "damaged" || document.querySelector("#damage-banner")) return;
  document.querySelector("header").after(el("div", { id: "damage-banner", role: "alert" },
    el("strong", {}, "The database is damaged. "),
    `${h.damage.problem} (found by ${h.damage.by}). To repair it, ${h.damage.what_to_do}.`));
}

// Log in, draw the header, check the role; resolves to the user or null when refused.
export async function page({ role = "annotator" } = {}) {
  const user = await ensureLogin();
  header(user);
  await damageBanner();
  if (!allowed(user, role)) {
    document.querySelector("main").replaceChildren(el("section", { id: "refused" },
      el("h2", {}, "Not for your role"),
      el("p", {}, `This page is for ${role}s; you are logged in as ${user.role}.`)));
    document.body.dataset.ready = "true";
    return null;
  }
  return user;
}

// Where to go after logging in: a path of this origin only. The URL parser decides, as the
// browser will ("/\\evil.test/" is "//evil.test/" to it), so no prefix test can be fooled.
export function sameOriginPath(next) {
  // resolved against the app's origin and normalised; a path whose second character is / or
  // \ would be read as another host ("/.//evil" resolves to the path "//evil")
  try {
    const url = new URL(next || "/", location.origin);
    const path = url.pathname + url.search + url.hash;
    if (url.origin !== location.origin || !path.startsWith("/") || /^.[/\\]/.test(path)) return "/";
    return path;
  } catch {
    return "/";
  }
}
