import { api } from "/api.js";
import { $, el, fail } from "/dom.js";
import { page } from "/shell.js";

// The lead's dashboard: effort reduction per run, per site and overall, review progress,
// confirmed slips, the audited detector recall with its 95% interval, annotator throughput
// and agreement, and the adjudication queue. Bars, not just numbers.

const pct = (v) => (v == null ? "–" : `${(v * 100).toFixed(1)}%`);

function card(label, value, note) {
  return el("div", { class: "card", dataset: { card: label } }, label, el("b", {}, value),
    note ? el("span", { class: "muted" }, note) : null);
}

const TRACK_PX = 300;

// a bar on a track of 0-100% (the scale above the rows says so)
function bar(label, fraction, text, color = "#0072b2") {
  const f = Math.max(0, Math.min(1, fraction || 0));
  return el("div", { class: "bar-row", dataset: { label } },
    el("span", { class: "bar-label" }, label),
    el("span", { class: "bar-track", style: `width:${TRACK_PX}px` },
      el("span", { class: "bar", style: `width:${Math.round(f * TRACK_PX)}px;background:${color}` })),
    el("span", { class: "muted" }, ` ${text}`));
}

function scale() {
  return el("div", { class: "bar-row bar-scale", "aria-hidden": "true" },
    el("span", { class: "bar-label" }, ""),
    el("span", { class: "bar-ticks", style: `width:${TRACK_PX}px` },
      ...[0, 25, 50, 75, 100].map((v) => el("span", { style: `left:${v * TRACK_PX / 100}px` }, `${v}%`))));
}

function recallText(r) {
  if (!r || r.estimate == null) return ["–", r && r.why ? r.why : "no audit yet"];
  const [lo, hi] = r.ci95;
  return [pct(r.estimate), `95% interval ${pct(lo)}–${pct(hi)}`];
}

function overall(o) {
  const [rec, recNote] = recallText(o.detector_recall);
  $("#overall").replaceChildren(
    card("effort reduction", pct(o.effort_reduction), `${o.frames} frames in ${o.runs} runs`),
    // the team's: the review page's "left for you" differs by design (leases, double labels)
    card("items reviewed (the team)", `${o.items_reviewed} / ${o.items}`, `${o.items_left} left for the team`),
    card("confirmed slips", o.confirmed_slips, `slip spans, in ${o.slip_items} items`),
    card("detector recall (audited)", rec, recNote),
    card("audits reviewed (the team)", `${o.audits.reviewed} / ${o.audits.drawn}`, "blind samples of normal time"),
    card("disputed", o.disputed));
}

function groups(st) {
  const rows = [scale(), bar("overall", st.overall.effort_reduction, pct(st.overall.effort_reduction), "#1b5e20")];
  for (const [site, g] of Object.entries(st.per_site)) {
    rows.push(bar(`site ${site}`, g.effort_reduction, pct(g.effort_reduction), "#5e3c99"));
  }
  for (const [id, g] of Object.entries(st.per_run)) {
    rows.push(bar(`run ${id}: ${g.file_name}`, g.effort_reduction, pct(g.effort_reduction)));
  }
  $("#effort").replaceChildren(...rows);
  $("#progress-bars").replaceChildren(scale(), ...Object.entries(st.per_run).map(([id, g]) =>
    bar(`run ${id}`, g.items ? g.items_reviewed / g.items : 0,
      `${g.items_reviewed} of ${g.items} anomaly items reviewed, ${g.confirmed_slips} slips`)));
}

function operating(st) {
  $("#operating").replaceChildren(...Object.entries(st.per_site).map(([site, g]) => {
    const op = g.operating_point || { rule: "default", default: "the detector's default", why: "" };
    const unit = op.unit ? ` ${op.unit}` : "";
    const text = op.rule === "recall"
      ? `threshold ${op.threshold.toFixed(3)}${unit} chosen by recall: ${pct(op.recall)} estimated, ` +
        `at least ${pct(op.recall_lower)} (target ${pct(op.target_recall)}) from ` +
        `${op.audited_slips} audited of ${op.slips} confirmed slips; ` +
        `${op.runs_redetected} runs detected again`
      : `the detector's default operating point, ${op.default} (${op.why})`;
    // the site's audited recall in the very words of the card above: one state, two places
    const [rec, note] = recallText(g.detector_recall);
    return el("li", { dataset: { site } }, el("b", {}, `site ${site}: `), text,
      el("span", { class: "site-recall" }, `; audited recall ${rec === "–" ? note : `${rec} (${note})`}`));
  }));
}

function people(st) {
  $("#annotators tbody").replaceChildren(...Object.entries(st.per_annotator).map(([name, a]) =>
    el("tr", {}, el("td", {}, name), el("td", {}, a.labels), el("td", {}, a.reviewed_today),
      el("td", {}, a.items_per_hour == null ? "–" : a.items_per_hour.toFixed(0)),
      el("td", {}, a.median_decision_s == null ? "–" : `${a.median_decision_s.toFixed(1)} s`))));
  $("#kappa").replaceChildren(...(st.kappa.length ? st.kappa.map((k) => el("li", {},
    `${k.annotators.join(" and ")}: κ = ${k.kappa == null ? "undefined" : k.kappa.toFixed(2)} over ${k.items} items`
    + (k.span_overlap == null ? "" : `; slip spans overlap ${pct(k.span_overlap)} (IoU) where both say slip (${k.both_slip} items)`)))
    : [el("li", { class: "muted" }, "no item labelled by two annotators yet")]));
}

// a slip span reaching into a neighbouring item labelled no slip: the slip wins on the
// shared ticks in training; a lead looks at both
function conflicts(st) {
  const rows = (st.conflicts || []).map((c) => el("li", {},
    el("a", { href: `/runs/${c.run_id}?t=${c.onset_ns}` }, `run ${c.run_id}`),
    `: a slip of label ${c.label_id} reaches ${(c.shared_ns / 1e6).toFixed(0)} ms into `,
    el("a", { href: `/review.html?item=${c.item_id}&adjudicate=1` }, `item ${c.item_id}`),
    " (labelled no slip)"));
  const more = (st.conflicts_total || 0) - rows.length;
  if (more > 0) rows.push(el("li", { class: "muted" }, `and ${more} more (the first ${rows.length} by run and time)`));
  $("#conflicts").replaceChildren(...rows);
  $("#conflicts-empty").hidden = rows.length > 0;
}

async function adjudication() {
  const { items } = await api("/api/adjudication");
  $("#adjudication").replaceChildren(...items.map((i) => el("li", {},
    el("a", { href: `/review.html?item=${i.id}&adjudicate=1` }, `item ${i.id}`), ` run ${i.run_id}: `,
    i.labels.map((l) => `${l.annotator} says ${l.verdict.replace("_", " ")}`).join(", "))));
  $("#adjudication-empty").hidden = items.length > 0;
}

async function main() {
  if (!(await page({ role: "lead" }))) return;
  const st = await api("/api/stats");
  overall(st.overall);
  groups(st);
  operating(st);
  people(st);
  conflicts(st);
  await adjudication();
  document.body.dataset.ready = "true";
}

main().catch((err) => { fail(err); document.body.dataset.ready = "true"; });
