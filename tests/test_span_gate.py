"""Long slip spans narrowed by detection's cue (prepare.train._gate), and the careful
annotator of the test bed (tests/helpers.py): one span a slip, with a person's precision."""

import numpy as np
import pytest
from helpers import JITTER_NS, MERGE_NS, _careful
from hypothesis import given, settings
from hypothesis import strategies as st

from prepare.train import tick_labels
from prepare.train._dataset import build
from prepare.train._gate import GATE_MIN_NS, GATE_PAD_NS, gate_spans, speed_flags

CLOCK = 60_000_000
T = np.arange(100, dtype=np.int64) * CLOCK  # 6 s of ticks


def test_a_long_span_keeps_only_the_ticks_near_the_cues_flags():
    span = (10 * CLOCK, 40 * CLOCK)  # 1.8 s over two slides and the stance between them
    y = tick_labels(T, [], [span])
    flags = np.array([12 * CLOCK + 5, 35 * CLOCK])
    out, n = gate_spans(T, y, [span], flags, CLOCK)
    kept = np.flatnonzero(out == 1)
    # a tick t stands for (t - clock, t]; a flag within a pad of that keeps it
    near = [k for k in range(len(T)) if (y[k] == 1) and _near(T[k], flags)]
    assert kept.tolist() == near and 0 < len(near) < int((y == 1).sum())
    assert n == int((y == 1).sum()) - len(near) and set(out[y == 1]) == {1, -1}
    assert np.array_equal(out[y != 1], y[y != 1])  # nothing outside the span moves


def _near(t, flags):
    return any(t - CLOCK - GATE_PAD_NS < f <= t + GATE_PAD_NS for f in flags)


def test_short_spans_spans_the_cue_missed_and_runs_without_a_speed_cue_stay_whole():
    short = (10 * CLOCK, 10 * CLOCK + GATE_MIN_NS)
    blind = (50 * CLOCK, 80 * CLOCK)
    y = tick_labels(T, [], [short, blind])
    far = np.array([95 * CLOCK])  # a flag, but near neither span
    for flags in (far, None):
        out, n = gate_spans(T, y, [short, blind], flags, CLOCK)
        assert np.array_equal(out, y) and n == 0


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 90), st.integers(1, 40)), max_size=5),
    st.lists(st.integers(0, 99 * CLOCK), max_size=10),
)
def test_the_gate_only_leaves_slip_ticks_out(raw, flag_t):
    slips = [(a * CLOCK, (a + n) * CLOCK) for a, n in raw]
    y = tick_labels(T, [], slips)
    out, n = gate_spans(T, y, slips, np.sort(np.array(flag_t, np.int64)), CLOCK)
    changed = out != y
    assert np.all(y[changed] == 1) and np.all(out[changed] == -1) and n == changed.sum()
    for a, b in slips:  # every span keeps a slip tick: those near a flag, or all of them
        i, j = np.searchsorted(T, [a, b + CLOCK])
        if (y[i:j] == 1).any():
            assert (out[i:j] == 1).any()


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 5_000), st.integers(1, 600)), max_size=8),
    st.integers(0, 2**32),
)
def test_the_careful_annotator_gives_apart_spans_near_the_truth(raw, seed):
    slips, t = [], 0
    for gap, n in raw:  # sorted, apart slips [a, b) in ms
        a = t + gap
        slips.append((a * 1_000_000, (a + n) * 1_000_000))
        t = a + n
    lo, hi = -1_000_000_000, 10**13
    spans = _careful(slips, np.random.default_rng(seed), lo, hi)
    assert all(a < b for a, b in spans)
    assert all(b1 < a2 for (_, b1), (a2, _) in zip(spans, spans[1:]))
    for a, b in slips:  # each slip is in one span, give or take the jitter
        assert any(sa - JITTER_NS <= a and b <= sb + JITTER_NS for sa, sb in spans)
    assert len(spans) == bool(slips) + sum(
        a2 - b1 >= MERGE_NS for (_, b1), (a2, _) in zip(slips, slips[1:])
    )


@pytest.mark.slow
def test_training_with_the_gate_leaves_out_only_slip_ticks_the_cue_did_not_see(labelled):
    """On the simulated ice walk labelled one span an item: the detection's flags are ticks
    at or above its speed, and the gate leaves out slip rows, never others."""
    from prepare.detect import get_detection, load_scores
    from prepare.robot.spot import spot_geometry
    from prepare.train._pipeline import PRESETS, feature_spec

    s, db = labelled
    run_id = db.execute("SELECT id FROM runs").fetchone()[0]
    flags = speed_flags(db, s, run_id)
    _, t, score = load_scores(db, s, run_id)
    threshold = get_detection(db, run_id).params["threshold"]
    assert flags is not None and len(flags) and np.all(np.diff(flags) > 0)
    assert np.array_equal(flags, t[score >= threshold])
    spec = feature_spec(
        PRESETS["fast"], clock_ns=s.tick_ns, history=60, lookahead=0, geometry=spot_geometry()
    )
    plain = build(db, s, spec, max_rows=10**6)
    gated = build(db, s, spec, max_rows=10**6, span_gate=True)
    n = gated.counts["span_ticks_gated"]
    assert n > 0 and plain.counts["span_ticks_gated"] == 0
    assert plain.counts["negative"] == gated.counts["negative"]
    assert plain.counts["positive"] - gated.counts["positive"] == pytest.approx(n, abs=n * 0.05)


@pytest.mark.slow
def test_a_detection_at_a_share_of_ticks_flags_its_share_and_paper_flags_no_speed(labelled):
    """The flags are the detection's own (prepare.detect.flagged_ticks), whatever its
    operating point; a detector whose score is no speed narrows nothing."""
    from prepare.detect import detect_run, load_scores

    s, db = labelled
    run_id = db.execute("SELECT id FROM runs").fetchone()[0]
    detect_run(db, s, run_id, contamination=0.05)
    flags = speed_flags(db, s, run_id)
    _, t, score = load_scores(db, s, run_id)
    valid = np.isfinite(score)
    assert flags is not None and len(flags) == round(0.05 * valid.sum())
    assert np.array_equal(flags, t[score >= np.sort(score[valid])[-len(flags)]])
    detect_run(db, s, run_id, detector="paper")
    assert speed_flags(db, s, run_id) is None
