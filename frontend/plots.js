import { el } from "/dom.js";
import { KINDS, LEGS } from "/robot.js";
import uPlot from "/vendor/uPlot.esm.js";

// The review page's plots (uPlot), the best slip cue first: each stance foot's ground speed
// per leg (the 0.15 m/s slip speed drawn, the leg's stance a light green strip at the foot of
// the track), the anomaly score and the model's p_slip (never the flagged ticks: they would
// tell a blind audit from an anomaly item), then position, velocity and effort (the knees by
// default, solid; the hip joints on a toggle). Every plot has at least three labelled y ticks
// with units, x in seconds from the item's start and a legend with the values under the
// cursor. The item's edges are black dashed lines, each marked slip a pink band (the selected
// one darker); the shared time cursor is a line moved over the plots, not a redraw, so
// following a 30 Hz replay costs the page almost nothing.

export const JOINTS = ["hx", "hy", "kn"];
// Okabe and Ito's colour-blind-safe hues, darkened to 4.5:1 on white
export const LEG_COLORS = { fl: "#0072b2", fr: "#b35900", hl: "#007a5a", hr: "#a8507f" };
export const JOINT_NAMES = { hx: "hip x", hy: "hip y", kn: "knee" };
const DASH = { hx: [6, 3], hy: [2, 2], kn: [] };
// the three marks, at least 3:1 from each other (tests/test_frontend.py measures them)
// the stance strip light, at least 3:1 from every leg colour (tests/test_frontend.py measures
// it): a dark one hid a track at 0 m/s
export const MARKS = { item: "#000000", stance: "#c7e9c0", slip: "#f4b6c2", slipSelected: "#e07a8c" };
const STRIP_SHARE = 0.1;  // of a foot track's height: the stance strip's band, below 0 m/s

// at least `least` round ticks over [min, max]: the largest 1-2-5 step that gives them
export function niceTicks(min, max, least = 3) {
  if (!(max > min)) return [min];
  for (let e = Math.ceil(Math.log10(max - min)); e > -9; e--) {
    for (const m of [5, 2, 1]) {
      const step = m * 10 ** e, first = Math.ceil(min / step - 1e-9);
      const ticks = [];
      for (let k = first; k * step <= max + step * 1e-9; k++) ticks.push(Number((k * step).toPrecision(12)));
      if (ticks.length >= least) return ticks;
    }
  }
  return [min, (min + max) / 2, max];
}

const yAxis = (label, extra = {}) => ({ label, size: 60, splits: (u, i, lo, hi) => niceTicks(lo, hi),
  values: (u, vals) => vals.map((v) => String(Number(v.toPrecision(4)))), ...extra });
const X_AXIS = { label: "s from the item's start", labelSize: 18, size: 40 };
const TIME = { label: "t [s]", value: (u, v) => (v == null ? "–" : v.toFixed(2)) };

function shade(getState) {
  return (u) => {
    const { item, spans, t0 } = getState();
    const pos = (t) => u.valToPos((t - t0) / 1e9, "x", true);
    // a foot track's stance strip lies below 0 m/s: the slip bands stop above it
    const y = u.scales.y, bottom = y && y.min < 0 ? u.valToPos(0, "y", true) : u.bbox.top + u.bbox.height;
    for (const s of spans || []) {
      u.ctx.fillStyle = s.selected ? MARKS.slipSelected : MARKS.slip;
      const [x0, w] = atLeast(pos(s.a), pos(s.b), MIN_SPAN_PX * devicePixelRatio);
      u.ctx.fillRect(x0, u.bbox.top, w, bottom - u.bbox.top);
    }
    spanMarks(u, spans || [], (t) => u.valToPos((t - t0) / 1e9, "x"));
    if (!item) return;
    u.ctx.save();
    u.ctx.strokeStyle = MARKS.item;
    u.ctx.lineWidth = 2 * devicePixelRatio;
    u.ctx.setLineDash([6 * devicePixelRatio, 4 * devicePixelRatio]);
    for (const t of item) {
      u.ctx.beginPath();
      u.ctx.moveTo(pos(t), u.bbox.top);
      u.ctx.lineTo(pos(t), u.bbox.top + u.bbox.height);
      u.ctx.stroke();
    }
    u.ctx.restore();
  };
}

const MIN_SPAN_PX = 4;  // a 40 ms slip is a few pixels: drawn at least this wide

// [left, width] of the band [x0, x1], widened about its centre to at least ``least``
function atLeast(x0, x1, least) {
  const w = x1 - x0;
  return w >= least ? [x0, w] : [(x0 + x1) / 2 - least / 2, least];
}

// each span's outline over the plot, above the cursor line (a short span under the cursor
// would vanish otherwise); ``css`` maps a time to CSS pixels in the plot's overlay
function spanMarks(u, spans, css) {
  for (const old of u.over.querySelectorAll(".span-mark")) old.remove();
  for (const s of spans) {
    const [left, width] = atLeast(css(s.a), css(s.b), MIN_SPAN_PX);
    const mark = document.createElement("div");
    mark.className = "span-mark";
    mark.style.cssText = `position:absolute;top:0;bottom:0;left:${left}px;width:${width}px;` +
      `border:2px solid ${MARKS.slipSelected};box-sizing:border-box;pointer-events:none;z-index:2`;
    u.over.appendChild(mark);
  }
}

// a light green strip wherever the leg is in stance, in a band of its own below 0 m/s, so a
// track resting at 0 is drawn above it, not on it
function stanceBand(x, stance) {
  return (u) => {
    u.ctx.fillStyle = MARKS.stance;
    const y = u.valToPos(0, "y", true) + 2 * devicePixelRatio;
    const h = u.bbox.top + u.bbox.height - y;
    let k = 0;
    while (k < stance.length) {
      if (!stance[k]) { k++; continue; }
      let e = k;
      while (e + 1 < stance.length && stance[e + 1]) e++;
      const x0 = u.valToPos(x[k], "x", true), x1 = u.valToPos(x[Math.min(e + 1, x.length - 1)], "x", true);
      u.ctx.fillRect(x0, y, Math.max(1, x1 - x0), h);
      k = e + 1;
    }
  };
}

function cursorLine(u) {
  const line = document.createElement("div");
  line.className = "cursor-line";
  line.style.cssText = "position:absolute;top:0;bottom:0;width:0;border-left:2px solid #000;pointer-events:none;z-index:1";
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
      const series = [TIME], cols = [x];
      for (const leg of LEGS) {
        for (const j of JOINTS) {
          const name = `${leg}_${j}.${kind}`;
          series.push({ label: `${leg.toUpperCase()} ${JOINT_NAMES[j]}`, stroke: LEG_COLORS[leg], dash: DASH[j],
            width: 1.5, spanGaps: false, show: this.legOn[leg] && this.jointOn[j], key: [leg, j] });
          cols.push(data.signals[name] || x.map(() => null));
        }
      }
      this.charts[kind] = this._chart(kind, `${kind} [${unit}]`, series, cols, 170,
        { axes: [X_AXIS, yAxis(`${kind} [${unit}]`)] });
    }
    this.moveCursor(this.cursor ?? t0);
  }

  // one small track per leg: the stance foot's ground speed against the slip speed
  _footCharts(cues, t0) {
    const x = cues.t_ns.map((t) => (t - t0) / 1e9);
    const top = Math.max(0.4, ...LEGS.flatMap((leg) => cues.speed[leg] || []).map((v) => Math.min(v, 2)));
    for (const leg of LEGS) {
      const stance = cues.stance[leg] || [];
      const series = [TIME, { label: `${leg.toUpperCase()} foot speed [m/s]`, stroke: LEG_COLORS[leg], width: 1.5 },
        { label: `slip ${cues.slip_mps} m/s`, stroke: "#d62728", dash: [5, 4], width: 1, points: { show: false } }];
      const cols = [x, cues.speed[leg] || x.map(() => null), x.map(() => cues.slip_mps)];
      // no title and a slim x axis: the track's height goes to the speed itself
      this.charts[`foot-${leg}`] = this._chart(`foot-${leg}`, null, series, cols, 150, {
        scales: { x: { time: false }, y: { range: [-STRIP_SHARE * top, top] } },
        axes: [X_AXIS, yAxis(`${leg.toUpperCase()} foot [m/s]`, { labelSize: 18,
          splits: (u, i, lo, hi) => niceTicks(0, hi) })],  // no ticks in the strip's band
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
    const series = [TIME], cols = [times.map((t) => (t - t0) / 1e9)];
    if (a) {
      series.push({ label: `anomaly score${a.unit ? ` [${a.unit}]` : ""}`, stroke: "#5e3c99", scale: "score", width: 1.5 });
      cols.push(at(a, "score"));
    }
    if (p) { series.push({ label: `p_slip (${p.version})`, stroke: "#000", scale: "p", width: 2 }); cols.push(at(p, "p_slip")); }
    const axes = [X_AXIS, yAxis(a ? "anomaly score" : "p_slip", { scale: a ? "score" : "p" })];
    if (a && p) axes.push(yAxis("p_slip", { scale: "p", side: 1, grid: { show: false } }));
    this.charts.traces = this._chart("traces", a ? "anomaly score and p_slip" : "p_slip", series, cols, 170,
      { scales: { x: { time: false }, p: { range: [0, 1] } }, axes });
    if (a && a.meaning) {        // the score in words: what its number is
      const note = document.createElement("p");
      note.className = "muted score-meaning";
      note.textContent = `The anomaly score is ${a.meaning}.`;
      this.root.querySelector('[data-plot="traces"]').appendChild(note);
    }
  }

  _chart(key, title, series, cols, height, extra = {}, label = title) {
    const box = document.createElement("div");
    box.className = "plot";
    box.dataset.plot = key;
    box.setAttribute("aria-label", label);
    box.hidden = this.kindOn[key] === false;
    this.root.appendChild(box);
    const u = new uPlot({
      title, width: this.width, height, series, legend: { show: true, live: true },
      scales: { x: { time: false } }, cursor: { drag: { x: false, y: false } },
      axes: [{}, {}],
      hooks: { drawClear: [shade(this.getState)] }, ...extra,
    }, cols, box);
    u.over.addEventListener("mousedown", (e) => this._pick(u, e));
    u.over.addEventListener("mousemove", (e) => { if (e.buttons & 1) this._pick(u, e); });
    // the mouse leaving a plot gives its legend back to the shared cursor, not to "--"
    u.over.addEventListener("mouseleave", () => requestAnimationFrame(() => this._legendAt(u)));
    this.lines.push([u, cursorLine(u)]);
    return u;
  }

  _pick(u, e) {
    const { t0 } = this.getState();
    const left = e.clientX - u.over.getBoundingClientRect().left;
    this.onPick(Math.round(t0 + u.posToVal(left, "x") * 1e9));
  }

  // one cursor, moved by mouse or key: its line on every plot, and every legend read there
  moveCursor(t) {
    this.cursor = t;
    const { t0 } = this.getState();
    for (const [u, line] of this.lines) {
      line.style.left = `${u.valToPos((t - t0) / 1e9, "x")}px`;
      this._legendAt(u);
    }
  }

  _legendAt(u) {
    if (this.cursor == null) return;
    const { t0 } = this.getState();
    const left = u.valToPos((this.cursor - t0) / 1e9, "x");
    if (Number.isFinite(left)) u.setCursor({ left, top: u.over.clientHeight / 2 }, false);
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
        const [leg, j] = s.key;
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

// the checkboxes over the plots: which kinds, joints and legs they draw
export function plotToggles(box, plots) {
  box.append("plots: ");
  for (const [kind] of KINDS) {
    box.append(el("label", {}, el("input", { type: "checkbox", checked: true, dataset: { kind },
      onchange: (e) => plots.setKind(kind, e.target.checked) }), ` ${kind}`));
  }
  box.append(" joints: ");
  for (const [j, name] of Object.entries(JOINT_NAMES)) {
    box.append(el("label", {}, el("input", { type: "checkbox", checked: plots.jointOn[j], dataset: { joint: j },
      onchange: (e) => plots.setJoint(j, e.target.checked) }), ` ${name}`));
  }
  box.append(" legs: ");
  for (const leg of LEGS) {
    box.append(el("label", {}, el("input", { type: "checkbox", checked: true, dataset: { leg },
      onchange: (e) => plots.setLeg(leg, e.target.checked) }), ` ${leg.toUpperCase()}`));
  }
}
