"""The feature definition shared by training and the predictor: the time-delay embedding."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from prepare.features import (
    DepartureStep,
    FeatureSpec,
    channels,
    embed,
    foot_departure,
    history_intact,
    last_row_index,
    log_lags,
)
from prepare.robot.kinematics import LegGeometry
from prepare.robot.spot import load_spot
from prepare.train import TimeDelayEmbedding, tick_labels

CLOCK = 60_000_000
SPOT = load_spot()


def test_each_column_is_its_channel_at_its_lag():
    seq = np.arange(10 * 36, dtype=float).reshape(10, 36)
    spec = FeatureSpec.full(clock_ns=CLOCK, history=4, lookahead=0, lags=[0, 3])
    rows = embed(spec, channels(spec, seq))
    assert rows.shape == (10, 72) and spec.column_names()[:2] == [
        "fl_hx.position@-0",
        "fl_hx.position@-3",
    ]
    assert np.isnan(rows[:3]).all()  # history incomplete
    assert rows[5, 0] == seq[5, 0] and rows[5, 1] == seq[2, 0] and rows[5, 3] == seq[2, 1]


@hsettings(max_examples=30, deadline=None)
@given(st.integers(0, 59), st.lists(st.integers(0, 99), max_size=5))
def test_a_row_never_spans_a_gap(history_minus_one, gaps):
    history = history_minus_one + 1
    valid = np.ones(100, bool)
    valid[gaps] = False
    ok = history_intact(valid, history)
    for t in range(100):
        window = valid[max(0, t - history + 1) : t + 1]
        assert ok[t] == (t >= history - 1 and window.all())


def test_the_transformer_is_the_embedding():
    rng = np.random.default_rng(0)
    seq = rng.normal(size=(50, 36))
    spec = FeatureSpec.full(
        clock_ns=CLOCK,
        history=8,
        lookahead=0,
        lags=log_lags(8, 4),
        kinematic=True,
        geometry=LegGeometry.from_model(load_spot()),
    )
    tde = TimeDelayEmbedding(spec).fit(seq)
    assert np.array_equal(tde.transform(seq), embed(spec, channels(spec, seq)), equal_nan=True)
    assert tde.transform(seq).shape == (50, 40 * len(log_lags(8, 4)))


def test_foot_departure_is_causal_and_zero_when_all_feet_move_together():
    geo = LegGeometry.from_model(load_spot())
    rng = np.random.default_rng(1)
    q = np.tile([0.0, 0.9, -1.6], 4) + 0.05 * rng.normal(size=(30, 12))
    base = foot_departure(geo, q, CLOCK)
    q2 = q.copy()
    q2[20:] += 0.3  # change the future only
    assert np.allclose(foot_departure(geo, q2, CLOCK)[:20], base[:20], equal_nan=True)
    assert np.isnan(base[0]).all()
    still = np.tile([0.0, 0.9, -1.6], (5, 4))
    assert np.allclose(foot_departure(geo, still, CLOCK)[1:], 0)


@hsettings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.lists(st.integers(0, 39), max_size=4))
def test_the_one_tick_departure_is_bit_identical_to_training(seed, gaps):
    """The predictor's scalar hot path must give the training features exactly."""
    geo = LegGeometry.from_model(SPOT)
    rng = np.random.default_rng(seed)
    q = np.tile([0.0, 0.9, -1.6], 4) + rng.normal(scale=rng.uniform(0.01, 2), size=(40, 12))
    q[gaps] = np.nan
    want = foot_departure(geo, q, CLOCK)
    step = DepartureStep(geo, CLOCK)
    got = np.array([step.step(row) for row in q])
    assert np.array_equal(got, want, equal_nan=True)


def test_the_last_row_index_takes_the_embedding_row():
    rng = np.random.default_rng(2)
    spec = FeatureSpec.full(
        clock_ns=CLOCK,
        history=8,
        lookahead=0,
        lags=log_lags(8, 4),
        kinematic=True,
        geometry=LegGeometry.from_model(SPOT),
    )
    chans = channels(spec, rng.normal(size=(9, 36)))
    idx = last_row_index(spec, len(chans))
    assert np.array_equal(chans.ravel()[idx].astype(np.float32), embed(spec, chans, [8])[0])
    with pytest.raises(ValueError, match="lag of 7 ticks"):
        last_row_index(spec, 7)


def test_spec_round_trips_and_refuses_another_signal_order():
    spec = FeatureSpec.full(clock_ns=CLOCK, history=60, lookahead=12)
    assert FeatureSpec.from_dict(spec.to_dict()) == spec
    bad = spec.to_dict() | {"signals": ["x"] * 36}
    with pytest.raises(ValueError, match="signal order"):
        FeatureSpec.from_dict(bad)
    assert len(spec.columns) == 2160  # the paper's 60 x 36


def test_tick_labels_follow_the_reviewed_verdicts():
    t = np.arange(0, 100, 10)
    items = [
        {"start_ns": 0, "end_ns": 30, "verdict": "slip"},
        {"start_ns": 40, "end_ns": 60, "verdict": "unsure"},
        {"start_ns": 70, "end_ns": 80, "verdict": None},
    ]
    slips = [(10, 20)]
    # ticks 10 and 20 stand for (0, 10] and (10, 20]: both overlap the slip [10, 20)
    assert tick_labels(t, items, slips).tolist() == [0, 1, 1, 0, -1, -1, 0, -1, 0, 0]
    short = [(12, 15)]
    assert tick_labels(t, items, short).tolist()[:4] == [0, 0, 1, 0]  # between two ticks
