import uPlot from "/vendor/uPlot.esm.js";

// The review page's plots (uPlot): position, velocity and effort of the 12 joints, and a
// track of the anomaly score and the model's p_slip. x is seconds from the item's start. The
// item is shaded, a marked slip (onset..offset) too; the shared time cursor is a line moved
// over the plots, not a redraw, so following a 30 Hz replay costs the page almost nothing.

export const LEGS = ["fl", "fr", "hl", "hr"];
export const JOINTS = ["hx", "hy", "kn"];
export const KINDS = [["position", "rad"], ["velocity", "rad/s"], ["effort", "N m"]];
const LEG_COLORS = { fl: "#1f77b4", fr: "#ff7f0e", hl: "#2ca02c", hr: "#d62728" };
const DASH = { hx: [], hy: [6, 3], kn: [2, 2] };

function shade(getState) {
  return (u) => {
    const { item, slip, t0 } = getState();
    const band = (a, b, color) => {
      const x0 = u.valToPos((a - t0) / 1e9, "x", true), x1 = u.valToPos((b - t0) / 1e9, "x", true);
      u.ctx.fillStyle = color;
      u.ctx.fillRect(x0, u.bbox.top, x1 - x0, u.bbox.height);
    };
    if (item) band(item[0], item[1], "#fff3d6");
    if (slip) band(slip[0], slip[1], "#f6c9cf");
  };
}

function cursorLine(u) {
  const line = document.createElement("div");
  line.className = "cursor-line";
  line.style.cssText = "position:absolute;top:0;bottom:0;width:0;border-left:2px solid #000;pointer-events:none";
  u.over.appendChild(line);
  return line;
}

export class Plots {
  constructor(root, { width, onPick, getState }) {
    this.root = root;
    this.width = width;
    this.onPick = onPick;
    this.getState = getState;
    this.charts = {};
    this.lines = [];
    // the toggles outlive an item: the next item's plots are built with them
    this.legOn = Object.fromEntries(LEGS.map((leg) => [leg, true]));
    this.kindOn = Object.fromEntries(KINDS.map(([kind]) => [kind, true]));
  }

  // data: {t_ns, signals}, traces: {anomaly, p_slip}; t0 the item's start [ns]
  show(data, traces) {
    const { t0 } = this.getState();
    const x = data.t_ns.map((t) => (t - t0) / 1e9);
    this.destroy();
    for (const [kind, unit] of KINDS) {
      const series = [{}], cols = [x];
      for (const leg of LEGS) {
        for (const j of JOINTS) {
          const name = `${leg}_${j}.${kind}`;
          series.push({ label: name, stroke: LEG_COLORS[leg], dash: DASH[j], width: 1.2,
            spanGaps: false, show: this.legOn[leg] });
          cols.push(data.signals[name] || x.map(() => null));
        }
      }
      this.charts[kind] = this._chart(kind, `${kind} [${unit}]`, series, cols, 150);
    }
    this._traceChart(traces, t0);
    this.moveCursor(this.cursor ?? t0);
  }

  _traceChart(traces, t0) {
    const a = traces && traces.anomaly, p = traces && traces.p_slip;
    if (!a && !p) return;
    const times = [...new Set([...(a ? a.t_ns : []), ...(p ? p.t_ns : [])])].sort((u, v) => u - v);
    const at = (tr, key) => { const m = new Map(tr.t_ns.map((t, i) => [t, tr[key][i]]));
      return times.map((t) => (m.has(t) ? m.get(t) : null)); };
    const series = [{}], cols = [times.map((t) => (t - t0) / 1e9)];
    if (a) { series.push({ label: "anomaly score", stroke: "#7b3294", scale: "score", width: 1.5 }); cols.push(at(a, "score")); }
    if (p) { series.push({ label: `p_slip (${p.version})`, stroke: "#000", scale: "p", width: 2 }); cols.push(at(p, "p_slip")); }
    const axes = [{ label: "s from the item's start" }, { scale: a ? "score" : "p", label: a ? "score" : "p_slip" }];
    if (a && p) axes.push({ scale: "p", side: 1, label: "p_slip", grid: { show: false } });
    this.charts.traces = this._chart("traces", "anomaly score and p_slip", series, cols, 110,
      { scales: { x: { time: false }, p: { range: [0, 1] } }, axes });
  }

  _chart(key, title, series, cols, height, extra = {}) {
    const box = document.createElement("div");
    box.className = "plot";
    box.dataset.plot = key;
    box.hidden = this.kindOn[key] === false;
    this.root.appendChild(box);
    const u = new uPlot({
      title, width: this.width, height, series, legend: { show: key === "traces" },
      scales: { x: { time: false } }, cursor: { drag: { x: false, y: false } },
      axes: [{}, {}],
      hooks: { drawClear: [shade(this.getState)] }, ...extra,
    }, cols, box);
    u.over.addEventListener("mousedown", (e) => this._pick(u, e));
    u.over.addEventListener("mousemove", (e) => { if (e.buttons & 1) this._pick(u, e); });
    this.lines.push([u, cursorLine(u)]);
    return u;
  }

  _pick(u, e) {
    const { t0 } = this.getState();
    const left = e.clientX - u.over.getBoundingClientRect().left;
    this.onPick(Math.round(t0 + u.posToVal(left, "x") * 1e9));
  }

  moveCursor(t) {
    this.cursor = t;
    const { t0 } = this.getState();
    for (const [u, line] of this.lines) line.style.left = `${u.valToPos((t - t0) / 1e9, "x")}px`;
  }

  redrawShading() {
    for (const u of Object.values(this.charts)) u.redraw(false, false);
  }

  setLeg(leg, on) {
    this.legOn[leg] = on;
    for (const [kind] of KINDS) {
      const u = this.charts[kind];
      if (!u) continue;
      u.series.forEach((s, i) => { if (i && s.label.startsWith(`${leg}_`)) u.setSeries(i, { show: on }); });
    }
  }

  setKind(kind, on) {
    this.kindOn[kind] = on;
    const box = this.root.querySelector(`[data-plot="${kind}"]`);
    if (box) box.hidden = !on;
  }

  destroy() {
    for (const u of Object.values(this.charts)) u.destroy();
    this.root.replaceChildren();
    this.charts = {};
    this.lines = [];
  }
}
