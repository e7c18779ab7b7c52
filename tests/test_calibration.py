"""Calibrated p_slip: the card's map is scikit-learn's isotonic fit, its reliability is
measured on ticks the map was not fitted on, and every path that shows p_slip applies it."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st
from sklearn.isotonic import IsotonicRegression

from prepare import calibration
from prepare.calibration import Calibration, threshold_rule


@hsettings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(20, 400))
def test_the_card_map_equals_scikit_learns_isotonic_fit(seed, n):
    rng = np.random.default_rng(seed)
    p = rng.random(n)
    y = (rng.random(n) < p**2).astype(int)
    cal = calibration.fit(p, y)
    iso = IsotonicRegression(y_min=0.0, y_max=1.0, out_of_bounds="clip").fit(p, y)
    q = np.concatenate([rng.uniform(-0.2, 1.2, 100), p, [0.0, 1.0]])
    want = iso.predict(q)
    assert np.allclose(cal(q), want, rtol=0, atol=1e-12)
    assert np.allclose([cal.one(float(v)) for v in q], want, rtol=0, atol=1e-12)
    assert Calibration.from_dict(json.loads(json.dumps(cal.to_dict()))) == cal
    assert np.all(np.diff(cal(np.linspace(0, 1, 50))) >= 0)  # monotone: ranks are kept


def test_an_overconfident_vote_share_is_calibrated_on_ticks_it_did_not_see():
    rng = np.random.default_rng(3)
    rate = rng.beta(0.3, 3.0, 40_000)  # mostly quiet ticks, a few risky ones
    share = np.sqrt(rate)  # a forest trained on balanced rows says more than it knows
    y = (rng.random(len(rate)) < rate).astype(int)
    fit_on, judge = slice(0, 20_000), slice(20_000, None)
    cal = calibration.fit(share[fit_on], y[fit_on])
    before = calibration.reliability(share[judge], y[judge])
    after = calibration.reliability(cal(share[judge]), y[judge])
    gap = lambda r: max(abs(b["predicted"] - b["observed"]) for b in r["bins"] if b["ticks"] >= 300)
    assert gap(before) > 0.15 and gap(after) < 0.05, (gap(before), gap(after))
    assert after["brier"] < before["brier"]
    assert sum(b["ticks"] for b in after["bins"]) == after["ticks"] == 20_000


def test_nan_stays_not_ready_and_bad_maps_are_refused():
    cal = Calibration((0.0, 0.5, 1.0), (0.0, 0.1, 0.9))
    assert np.isnan(cal(np.array([np.nan]))[0])
    assert cal.one(0.75) == pytest.approx(0.5) and cal.one(-1) == 0.0 and cal.one(2) == 0.9
    with pytest.raises(ValueError, match="non-decreasing"):
        Calibration((0.5, 0.1), (0.0, 1.0))
    with pytest.raises(ValueError, match="equal and non-empty"):
        Calibration((), ())


def test_the_threshold_rule_says_which_threshold_applies_and_what_p_slip_is():
    m = {
        "threshold": 0.34,
        "calibration": {"method": "isotonic"},
        "events": {"chosen_by": "best event F on grouped out-of-fold p_slip"},
    }
    rule = threshold_rule(m)
    assert rule.startswith("p_slip > 0.34, the card's recommendation (best event F")
    assert "the paper's is 0.5" in rule and rule.endswith("calibrated p_slip")
    assert "set by the operator (the card recommends 0.34)" in threshold_rule(m, 0.5)
    card = {"threshold": 0.9, "metrics": {"events": {"chosen_by": "x"}}}  # before calibration
    assert "(x;" in threshold_rule(card) and "vote share" in threshold_rule(card)


@pytest.mark.slow
def test_training_calibrates_and_reports_both_thresholds(with_model):
    from prepare import models
    from prepare.ingest import get_run

    s, db = with_model
    m = models.get_model(db, "active")
    cal = m["metrics"]["calibration"]
    assert cal["method"] == "isotonic" and "grouped out-of-fold" in cal["fit_on"]
    raw, after = cal["reliability"]["raw"], cal["reliability"]["calibrated"]
    assert raw["ticks"] == after["ticks"] > 1000
    assert after["brier"] < raw["brier"]  # the balanced forest's vote share is overconfident
    ev = m["metrics"]["events"]
    assert ev["at_paper_threshold"]["threshold"] == 0.5
    assert ev["threshold"] == m["metrics"]["threshold"]
    card = json.loads((models.model_dir(s, m["version"]) / "card.json").read_text())
    assert card["thresholds"] == {
        "recommended": m["metrics"]["threshold"],
        "recommended_by": ev["chosen_by"],
        "paper": 0.5,
    }
    assert card["calibration"]["x"] == cal["x"]
    # the review page's trace is calibrated too: every value is one of the map's levels or
    # between two of them, never the raw vote share above the map's top
    run = get_run(db, 1)
    trace = models.p_slip_trace(db, s, run, run.start_ns, run.start_ns + 20 * 10**9)
    vals = [v for v in trace["p_slip"] if v is not None]
    assert vals and max(vals) <= max(cal["y"]) + 1e-4 and min(vals) >= min(cal["y"]) - 1e-4
