"""The slip model's stance-foot cues: causal, pooled per tick, the same one sample at a time."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from prepare.footcue import CueStream, causal_min, cue_names, tick_cues


def test_causal_min_is_the_minimum_over_the_past_window():
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.integers(5, 30, 300)).astype(np.int64)
    z = rng.normal(size=(300, 4))
    got = causal_min(z, t, 100)
    for k in range(300):
        inside = (t > t[k] - 100) & (t <= t[k])
        assert np.array_equal(got[k], z[inside].min(axis=0))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(1, 50), min_size=1, max_size=120), st.integers(1, 200))
def test_causal_min_property(gaps, window):
    t = np.cumsum(gaps).astype(np.int64)
    z = np.sin(np.arange(len(t)) * 1.7)[:, None]
    got = causal_min(z, t, window)[:, 0]
    want = [z[(t > s - window) & (t <= s), 0].min() for s in t]
    assert np.array_equal(got, want)


@pytest.mark.parametrize("version", [1, 2, 3])
def test_the_stream_pools_exactly_what_the_batch_pools(labelled, version):
    from prepare.ingest import get_run, load_arrays
    from prepare.robot.kinematics import LegGeometry
    from prepare.robot.spot import load_spot

    s, db = labelled
    a = load_arrays(s.data_dir, get_run(db, 1).sha256)
    geo, clock = LegGeometry.from_model(load_spot()), s.tick_ns
    raw_t, raw = np.asarray(a.raw_t_ns)[:3000], np.asarray(a.raw_values)[:3000]
    ticks = np.asarray(a.tick_t_ns)
    ticks = ticks[ticks <= raw_t[-1]]
    batch = tick_cues(geo, raw_t, raw, ticks, clock, version)
    assert batch.shape == (len(ticks), len(cue_names(version))) and (batch[:, :8] >= 0).all()
    assert batch[:, :4].max() > 0.15 and batch[:, 8:12].max() > 100  # slides and loads
    if version >= 3:  # a planted foot uses some friction, within what a ground could give
        assert (batch[:, 12:] >= 0).all() and 0.1 < batch[:, 12:].max() < 5
    stream, got, k = CueStream(geo, clock, version), [], 0
    for tk in ticks:  # every raw sample in (tk - clock, tk], then take
        while k < len(raw_t) and raw_t[k] <= tk:
            stream.push(int(raw_t[k]), raw[k])
            k += 1
        got.append(stream.take())
    assert np.array_equal(np.array(got), batch)
    part = tick_cues(geo, raw_t, raw, ticks[400:], clock, version)  # a part: the same numbers
    assert np.array_equal(part, batch[400:])


def test_a_spec_stored_before_cue_versions_keeps_the_centre_cue_and_new_specs_read_the_contact():
    from prepare.features import FeatureSpec
    from prepare.footcue import CUE_VERSION
    from prepare.robot.kinematics import LegGeometry
    from prepare.robot.spot import load_spot

    geo = LegGeometry.from_model(load_spot())
    new = FeatureSpec.full(
        clock_ns=60_000_000, history=2, lookahead=0, geometry=geo, foot_cues=True
    )
    assert new.cue_version == CUE_VERSION == 3
    old = new.to_dict()
    del old["cue_version"]  # what a card exported before the contact-point cue holds
    assert FeatureSpec.from_dict(old).cue_version == 1
    assert FeatureSpec.from_dict(new.to_dict()) == new
    with pytest.raises(ValueError, match="foot-cue version 7"):
        FeatureSpec.from_dict({**new.to_dict(), "cue_version": 7})
    v2 = FeatureSpec.full(
        clock_ns=60_000_000, history=2, lookahead=0, geometry=geo, foot_cues=True, cue_version=2
    )
    names = new.channel_names()  # version 3 adds each foot's friction use
    assert len(names) == len(v2.channel_names()) + 4 and names[-1] == "hr_foot.friction_max"
    assert FeatureSpec.from_dict(v2.to_dict()) == v2
