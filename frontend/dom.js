// DOM helpers every page shares: a query shorthand, an element builder that never parses
// HTML, and the status box's error and clear.

export const $ = (selector) => document.querySelector(selector);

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
