import { api } from "/api.js";
import { $ } from "/dom.js";

// The review page's 3D view around viser's own page: whether WebGL runs in software (the
// view then renders at half resolution), "loading the robot" until the replay has drawn it,
// and viser's software-WebGL notice shown once per browser.

// the WebGL renderer's name, and whether it is a software one
export function webglRenderer() {
  const gl = document.createElement("canvas").getContext("webgl");
  if (!gl) return { renderer: "", software: true };
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const renderer = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
  const lose = gl.getExtension("WEBGL_lose_context");
  if (lose) lose.loseContext();
  return { renderer, software: /swiftshader|llvmpipe|software/i.test(renderer) };
}

// "loading the robot" over the 3D view until the session has sent the robot to a viewer
// (software WebGL takes tens of seconds on a first load)
export async function waitDrawn(id) {
  $("#viewer-loading").hidden = false;
  for (;;) {
    const s = await api(`/api/replay/sessions/${id}`);
    if (s.framing.length) break;
    await new Promise((r) => setTimeout(r, 1000));
  }
  $("#viewer-loading").hidden = true;
  document.body.dataset.robot = "drawn";
}

// viser's notice that WebGL runs in software covers the top-left of the view on every load:
// a browser shows it once, and closes it as it appears after that
export function quietViewer(frame) {
  const doc = frame.contentDocument;
  if (!doc || !doc.body) return;
  const seen = localStorage.getItem("prepare.webglNotice") === "seen";
  const close = () => {
    for (const n of doc.querySelectorAll(".mantine-Notification-root")) {
      if (!/WebGL/.test(n.textContent)) continue;
      if (!seen) localStorage.setItem("prepare.webglNotice", "seen");
      else n.querySelector("button")?.click();
    }
  };
  new MutationObserver(close).observe(doc.body, { childList: true, subtree: true });
}
