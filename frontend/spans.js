// The slips of one label, edited from the keyboard: [ starts a span at the cursor and ]
// closes it; with a span selected (Tab, or a click in the list), [ and ] move its ends, the
// leg keys toggle its legs and Delete removes it. Times are ns on the log's clock; a span
// is half-open [onset, offset) as the server keeps it. Below the class: what a label posts
// (labelBody), and which key presses are the review's rather than typing (forTheReview).

export const MIN_SLIP_NS = 30e6;  // the slip definition's shortest slip; the server refuses less

export class Spans {
  constructor() {
    this.list = [];          // {onset, offset (null while open), legs: Set}
    this.selected = null;    // an index into list, or null
    this.wholeLegs = new Set();  // legs of a slip marked without spans (the whole item)
  }

  get open() { return this.list.findIndex((s) => s.offset === null); }

  // the reason an edit is refused, or null when the spans are consistent
  _check(k) {
    const s = this.list[k];
    if (s.offset !== null && s.offset <= s.onset) return "A slip's end must come after its start.";
    if (s.offset !== null && s.offset - s.onset < MIN_SLIP_NS) {
      return "A slip lasts at least 30 ms: put its end later.";
    }
    const other = this.list.findIndex((o, i) => i !== k && o.onset < (s.offset ?? s.onset + 1)
      && (o.offset ?? o.onset + 1) > s.onset);
    return other < 0 ? null : `That would overlap slip ${other + 1}: one slip is one span.`;
  }

  _sort(keep) {
    this.list.sort((a, b) => a.onset - b.onset);
    this.selected = keep ? this.list.indexOf(keep) : null;
  }

  // "[": a new span at t (none selected), or the selected one's start moved to t
  start(t) {
    if (this.selected !== null) return this._move(this.selected, "onset", t);
    if (this.open >= 0) return "Close the open slip with ] first.";
    const span = { onset: t, offset: null, legs: new Set() };
    this.list.push(span);
    const why = this._check(this.list.length - 1);
    if (why) { this.list.pop(); return why; }
    this._sort(span);
    return null;
  }

  // "]": the open span closed at t (then none is selected: [ starts the next), or the
  // selected one's end moved to t
  close(t) {
    const k = this.selected !== null ? this.selected : this.open;
    if (k < 0) return "Press [ at the slip's start first.";
    const wasOpen = this.list[k].offset === null;
    const why = this._move(k, "offset", t);
    if (!why && wasOpen) this.selected = null;
    return why;
  }

  _move(k, end, t) {
    const span = this.list[k], before = span[end];
    span[end] = t;
    const why = this._check(k);
    if (why) { span[end] = before; return why; }
    this._sort(this.selected !== null ? span : null);
    return null;
  }

  // "m": a whole span [onset, offset) with its legs; it becomes the selected one, so [ ] and
  // the leg keys adjust it
  mark(onset, offset, legs) {
    if (this.open >= 0) return "Close the open slip with ] first.";
    // a slide seen for one tick still lasted the slip definition's 30 ms
    const span = { onset, offset: Math.max(offset, onset + MIN_SLIP_NS), legs: new Set(legs) };
    this.list.push(span);
    const why = this._check(this.list.length - 1);
    if (why) { this.list.pop(); return why; }
    this._sort(span);
    return null;
  }

  // the first span (1-based) that names no leg, or 0
  withoutLegs() {
    return this.list.findIndex((s) => !s.legs.size) + 1;
  }

  select(k) { this.selected = k === null || k < 0 || k >= this.list.length ? null : k; }

  next() { this.select(this.list.length ? ((this.selected ?? -1) + 1) % this.list.length : null); }

  remove() {
    if (this.selected === null) return "Select a slip first (Tab).";
    this.list.splice(this.selected, 1);
    this.selected = null;
    return null;
  }

  toggleLeg(leg) {
    const k = this.selected !== null ? this.selected : this.list.length - 1;
    const legs = k >= 0 ? this.list[k].legs : this.wholeLegs;
    legs.has(leg) ? legs.delete(leg) : legs.add(leg);
  }

  legsShown() {
    const k = this.selected !== null ? this.selected : this.list.length - 1;
    return k >= 0 ? this.list[k].legs : this.wholeLegs;
  }

  // the body's slip fields: spans, or the legs of a slip over the whole item
  body() {
    if (this.open >= 0) return { error: `Close slip ${this.open + 1} with ] before submitting.` };
    if (!this.list.length) return { legs: [...this.wholeLegs] };
    return { spans: this.list.map((s) => ({ onset_ns: s.onset, offset_ns: s.offset, legs: [...s.legs] })) };
  }

  // [onset, offset] pairs to shade; an open span reaches to the cursor
  bands(cursor) {
    return this.list.map((s, k) => ({ a: s.onset, b: s.offset ?? Math.max(cursor, s.onset), selected: k === this.selected }));
  }
}

// The POST body of a label: its verdict, a slip's spans (no slip and unsure send none: the
// page keeps them), the comment (why unsure, or anything worth keeping) and ``where`` (an
// item, or a run's range); or {error} when the spans cannot be sent.
export function labelBody(label, comment, where, key) {
  const body = { verdict: label.verdict, client_ms: Math.round(performance.now() - label.opened),
    idempotency_key: key };
  if (comment) body.comment = comment;
  if (label.verdict === "slip") {
    const slips = label.spans.body();
    if (slips.error) return slips;
    Object.assign(body, slips);
  }
  return Object.assign(body, where);
}

// Text fields take every key, and on a focused button or checkbox Space and Enter keep their
// usual meaning; every other review key works whatever has focus.
const TEXT = "textarea, select, input:not([type=checkbox]):not([type=radio]):not([type=button])";

export function forTheReview(e) {
  if (e.target.closest(TEXT) || e.ctrlKey || e.metaKey || e.altKey) return false;
  return !((e.key === " " || e.key === "Enter") && e.target.closest("button, a, input"));
}
