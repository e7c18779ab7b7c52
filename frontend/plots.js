import uPlot from "/vendor/uPlot.esm.js";

// The review page's plots (uPlot), the best slip cue first: each stance foot's ground speed
// per leg (the 0.15 m/s slip speed drawn, the leg's stance shaded green), the anomaly score
// with the flagged ticks marked and the model's p_slip, then position, velocity and effort
// (the knees by default; the hip joints on a toggle). x is seconds from the item's start. The
// item is shaded, each marked slip span too (the selected one darker); the shared time cursor is a line moved
// over the plots, not a redraw, so following a 30 Hz replay costs the page almost nothing.

export const LEGS = ["fl", "fr", "hl", "hr"];
export const JOINTS = ["hx", "hy", "kn"];
export const KINDS = [["position", "rad"], ["velocity", "rad/s"], ["effort", "N m"]];
const LEG_COLORS = { fl: "#1f77b4", fr: "#ff7f0e", hl: "#2ca02c", hr: "#d62728" };
const DASH = { hx: [], hy: [6, 3], kn: [2, 2] };

function shade(getState) {
  return (u) => {
    const { item, spans, t0 } = getState();
    const band = (a, b, color) => {
      const x0 = u.valToPos((a - t0) / 1e9, "x", true), x1 = u.valToPos((b - t0) / 1e9, "x", true);
      u.ctx.fillStyle = color;
      u.ctx.fillRect(x0, u.bbox.top, x1 - x0, u.bbox.height);
    };
    if (item) band(item[0], item[1], "#fff3d6");
    for (const s of spans || []) band(s.a, s.b, s.selected ? "#e8909c" : "#f6c9cf");
  };
}

// a light green band wherever the leg is in stance (the foot on the ground)
function stanceBand(x, stance) {
  return (u) => {
    u.ctx.fillStyle = "#dff3df";
    let k = 0;
    while (k < stance.length) {
      if (!stance[k]) { k++; continue; }
      let e = k;
      while (e + 1 < stance.length && stance[e + 1]) e++;
      const x0 = u.valToPos(x[k], "x", true), x1 = u.valToPos(x[Math.min(e + 1, x.length - 1)], "x", true);
      u.ctx.fillRect(x0, u.bbox.top, Math.max(1, x1 - x0), u.bbox.height);
      k = e + 1;
    }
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
    this.jointOn = { hx: false, hy: false, kn: true };   // compact: 4 lines a plot, not 12
  }

  // data: {t_ns, signals}, traces: {anomaly, p_slip}, cues: the foot cues (or null);
  // t0 the item's start [ns]
  show(data, traces, cues) {
    const { t0 } = this.getState();
    const x = data.t_ns.map((t) => (t - t0) / 1e9);
    this.destroy();
    if (cues && cues.t_ns.length) this._footCharts(cues, t0);
    this._traceChart(traces, t0);
    for (const [kind, unit] of KINDS) {
      const series = [{}], cols = [x];
      for (const leg of LEGS) {
        for (const j of JOINTS) {
          const name = `${leg}_${j}.${kind}`;
          series.push({ label: name, stroke: LEG_COLORS[leg], dash: DASH[j], width: 1.2,
            spanGaps: false, show: this.legOn[leg] && this.jointOn[j] });
          cols.push(data.signals[name] || x.map(() => null));
        }
      }
      this.charts[kind] = this._chart(kind, `${kind} [${unit}]`, series, cols, 120);
    }
    this.moveCursor(this.cursor ?? t0);
  }

  // one small track per leg: the stance foot's ground speed against the slip speed
  _footCharts(cues, t0) {
    const x = cues.t_ns.map((t) => (t - t0) / 1e9);
    const top = Math.max(0.4, ...LEGS.flatMap((leg) => cues.speed[leg] || []).map((v) => Math.min(v, 2)));
    for (const leg of LEGS) {
      const stance = cues.stance[leg] || [];
      const series = [{}, { label: `${leg.toUpperCase()} foot speed`, stroke: LEG_COLORS[leg], width: 1.5 },
        { label: `slip ${cues.slip_mps} m/s`, stroke: "#d62728", dash: [5, 4], width: 1, points: { show: false } }];
      const cols = [x, cues.speed[leg] || x.map(() => null), x.map(() => cues.slip_mps)];
      // no title and a slim x axis: the track's height goes to the speed itself
      this.charts[`foot-${leg}`] = this._chart(`foot-${leg}`, null, series, cols, 96, {
        scales: { x: { time: false }, y: { range: [0, top] } },
        axes: [{ size: 24 }, { label: `${leg.toUpperCase()} foot m/s`, size: 56, labelSize: 16 }],
        hooks: { drawClear: [shade(this.getState), stanceBand(x, stance)] } },
        `${leg.toUpperCase()} stance foot ground speed [m/s]`);
    }
  }

  _traceChart(traces, t0) {
    const a = traces && traces.anomaly, p = traces && traces.p_slip;
    if (!a && !p) return;
    const times = [...new Set([...(a ? a.t_ns : []), ...(p ? p.t_ns : [])])].sort((u, v) => u - v);
    const at = (tr, key) => { const m = new Map(tr.t_ns.map((t, i) => [t, tr[key][i]]));
      return times.map((t) => (m.has(t) ? m.get(t) : null)); };
    const series = [{}], cols = [times.map((t) => (t - t0) / 1e9)];
    if (a) {
      const score = at(a, "score");
      series.push({ label: "anomaly score", stroke: "#7b3294", scale: "score", width: 1.5 });
      cols.push(score);
      if (a.cutoff != null) {           // the flagged ticks, marked: the ones items are made of
        series.push({ label: "flagged", stroke: "#d62728", scale: "score", paths: () => null,
          points: { show: true, size: 6, fill: "#d62728" } });
        cols.push(score.map((v) => (v != null && v >= a.cutoff ? v : null)));
      }
    }
    if (p) { series.push({ label: `p_slip (${p.version})`, stroke: "#000", scale: "p", width: 2 }); cols.push(at(p, "p_slip")); }
    const axes = [{ label: "s from the item's start" }, { scale: a ? "score" : "p", label: a ? "score" : "p_slip" }];
    if (a && p) axes.push({ scale: "p", side: 1, label: "p_slip", grid: { show: false } });
    this.charts.traces = this._chart("traces", "anomaly score (flagged ticks red) and p_slip", series, cols, 160,
      { scales: { x: { time: false }, p: { range: [0, 1] } }, axes });
  }

  _chart(key, title, series, cols, height, extra = {}, label = title) {
    const box = document.createElement("div");
    box.className = "plot";
    box.dataset.plot = key;
    box.setAttribute("aria-label", label);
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
    this._showLines();
  }

  setJoint(joint, on) {
    this.jointOn[joint] = on;
    this._showLines();
  }

  _showLines() {
    for (const [kind] of KINDS) {
      const u = this.charts[kind];
      if (!u) continue;
      u.series.forEach((s, i) => {
        if (!i) return;
        const [leg, j] = s.label.split(".")[0].split("_");
        u.setSeries(i, { show: this.legOn[leg] && this.jointOn[j] });
      });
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
