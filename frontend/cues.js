// The foot cue's evidence in an item, as the annotator reads it: the stance feet's peaks of
// contact-point speed over the slip line, and the strongest of all. Pure functions of the
// /foot-cues answer ({t_ns, speed: {leg: [m/s]}, stance: {leg: [bool]}, slip_mps}), so the
// review page shows the same elements for an anomaly item and for a blind audit.

import { LEGS } from "/robot.js";

// one peak per run of stance ticks faster than the slip line, per leg: its top and the
// line's crossings around it (where [ and ] snap), sorted by time
export function cuePeaks(cues) {
  if (!cues || !cues.t_ns || !cues.t_ns.length) return [];
  const t = cues.t_ns, line = cues.slip_mps, out = [];
  for (const leg of LEGS) {
    const v = cues.speed[leg] || [], st = cues.stance[leg] || [];
    let k = 0;
    while (k < t.length) {
      if (!(st[k] && v[k] > line)) { k++; continue; }
      let e = k, top = k;
      while (e + 1 < t.length && st[e + 1] && v[e + 1] > line) { e++; if (v[e] > v[top]) top = e; }
      out.push({ leg, t_ns: t[top], mps: v[top], from_ns: t[k], to_ns: e + 1 < t.length ? t[e + 1] : t[e] });
      k = e + 1;
    }
  }
  return out.sort((a, b) => a.t_ns - b.t_ns);
}

// the fastest stance-foot sample of the window, over the line or not (null: no foot in stance)
export function strongest(cues) {
  if (!cues || !cues.t_ns) return null;
  let best = null;
  for (const leg of LEGS) {
    const v = cues.speed[leg] || [], st = cues.stance[leg] || [];
    v.forEach((s, k) => {
      if (st[k] && s != null && (!best || s > best.mps)) best = { leg, mps: s, t_ns: cues.t_ns[k] };
    });
  }
  return best;
}

// the next (dir 1) or previous (dir -1) peak from t_ns, or null
export function nextPeak(peaks, t_ns, dir) {
  if (dir > 0) return peaks.find((p) => p.t_ns > t_ns) || null;
  return [...peaks].reverse().find((p) => p.t_ns < t_ns) || null;
}

// where [ (edge "start") or ] (edge "end") puts a span's edge: the line's crossing when the
// cursor was put on a peak by the peak keys (``peak``), else the cursor itself
export function snapEdge(peak, t_ns, edge) {
  if (!peak) return t_ns;
  return edge === "start" ? peak.from_ns : peak.to_ns;
}

// the cues of [a, b) only
export function crop(cues, a, b) {
  if (!cues || !cues.t_ns) return cues;
  const keep = cues.t_ns.map((t) => t >= a && t < b);
  const pick = (xs) => (xs || []).filter((_, k) => keep[k]);
  return { ...cues, t_ns: pick(cues.t_ns),
    speed: Object.fromEntries(Object.entries(cues.speed).map(([leg, v]) => [leg, pick(v)])),
    stance: Object.fromEntries(Object.entries(cues.stance).map(([leg, v]) => [leg, pick(v)])) };
}

// the span a slip at ``t_ns`` on ``leg`` covers: from where that foot's speed rose above its
// resting level (``rest_mps``, the range's noise floor) to where it fell back, within one
// run of stance ticks, half-open [from_ns, to_ns); null where the foot rests at ``t_ns``
export function slideAt(cues, t_ns, leg) {
  if (!cues || !cues.t_ns || !cues.t_ns.length) return null;
  const t = cues.t_ns, v = cues.speed[leg] || [], st = cues.stance[leg] || [];
  const rest = cues.rest_mps ?? 0;
  let k = t.findIndex((x) => x >= t_ns);
  if (k < 0) k = t.length - 1;
  if (k > 0 && t_ns - t[k - 1] < t[k] - t_ns) k--;
  const up = (i) => st[i] && v[i] > rest;
  if (!up(k)) return null;
  let a = k, b = k;
  while (a > 0 && up(a - 1)) a--;
  while (b + 1 < t.length && up(b + 1)) b++;
  return { leg, from_ns: t[a], to_ns: b + 1 < t.length ? t[b + 1] : t[b] + (t[b] - t[Math.max(b - 1, 0)]) };
}

// the stance foot fastest at ``t_ns`` (the sample nearest it), or null
export function fastestAt(cues, t_ns) {
  if (!cues || !cues.t_ns || !cues.t_ns.length) return null;
  const t = cues.t_ns;
  let k = t.findIndex((x) => x >= t_ns);
  if (k < 0) k = t.length - 1;
  let best = null;
  for (const leg of LEGS) {
    const v = cues.speed[leg] || [], st = cues.stance[leg] || [];
    if (st[k] && v[k] != null && (!best || v[k] > best.mps)) best = { leg, mps: v[k], t_ns: t[k] };
  }
  return best;
}
