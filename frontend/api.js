// The API client every page shares: JSON calls with the CSRF token, job polling, idempotency
// keys and logging in. The session cookie is HttpOnly; the CSRF token comes back in a
// readable cookie and goes out in X-CSRF-Token on every write.

export function csrfToken() {
  const m = document.cookie.match(/(?:^|; )prepare_csrf=([^;]*)/);
  return m ? decodeURIComponent(m[1]) : "";
}

export async function api(path, options = {}) {
  const headers = { "Content-Type": "application/json", ...(options.headers || {}) };
  if (options.method && options.method !== "GET") headers["X-CSRF-Token"] = csrfToken();
  const r = await fetch(path, { ...options, headers });
  const body = await r.json().catch(() => ({}));
  if (!r.ok) {
    const err = new Error(body.error ? body.error.message : `${r.status} ${r.statusText}`);
    err.status = r.status;
    throw err;
  }
  return body;
}

// A job's statuses once it has ended (the backend's jobs.TERMINAL).
export const FINISHED = ["done", "failed", "cancelled"];

// Poll a job until it ends; onProgress(job) on each look. Resolves to the finished job;
// a failed or cancelled one rejects with the backend's words.
export async function waitJob(job, onProgress = () => {}, everyMs = 300) {
  while (!FINISHED.includes(job.status)) {
    onProgress(job);
    await new Promise((r) => setTimeout(r, everyMs));
    job = await api(`/api/jobs/${job.id}`);
  }
  if (job.status === "failed") throw new Error(job.error.message);
  if (job.status === "cancelled") throw new Error(`job ${job.id} (${job.kind}) was cancelled`);
  return job;
}

// A random idempotency key. crypto.randomUUID exists only in secure contexts (https or
// localhost); getRandomValues exists everywhere, so plain http on a lab host works too.
export function newKey() {
  const b = crypto.getRandomValues(new Uint8Array(16));
  return Array.from(b, (x) => x.toString(16).padStart(2, "0")).join("");
}

// The user, logging in as the local demo lead where the server allows it (loopback only),
// else sending the browser to the log-in page. A demo log-in that failed (not refused: 403)
// is said on the page, not hidden behind a log-in form the user has no password for.
export async function ensureLogin() {
  const { user } = await api("/api/auth/me");
  if (user && !user.must_change) return user;
  if (!user) {
    try {
      return (await api("/api/auth/demo", { method: "POST" })).user;
    } catch (err) {
      if (err.status !== 403) throw new Error(`the demo log-in failed: ${err.message}`, { cause: err });
    }
  }
  location.href = `/login.html?next=${encodeURIComponent(location.pathname + location.search)}`;
  throw new Error("log in first");
}
