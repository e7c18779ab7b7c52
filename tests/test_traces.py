"""The review plots' traces: the stored per-tick anomaly score and the active model's p_slip."""

import numpy as np
import pytest
from helpers import local_client, token

from prepare.api import create_app
from prepare.features import embed, history_intact
from prepare.ingest import get_run, load_arrays
from prepare.models import get_model, load_model
from prepare.train import run_channels


def _client(settings):
    c = local_client(create_app(settings))
    c.headers["Authorization"] = f"Bearer {token(settings, 'annotator')}"
    return c


@pytest.mark.slow
def test_traces_give_the_score_and_the_models_p_slip_on_the_model_clock(with_model):
    settings, db = with_model
    run = get_run(db, 1)
    lo, hi = run.start_ns + 20_000_000_000, run.start_ns + 23_000_000_000
    r = _client(settings).get("/api/runs/1/traces", params={"start_ns": lo, "end_ns": hi})
    assert r.status_code == 200, r.text
    out = r.json()
    arrays = load_arrays(settings.data_dir, run.sha256)
    t = np.asarray(arrays.tick_t_ns)
    want_t = t[(t >= lo) & (t < hi)].tolist()
    assert out["anomaly"]["t_ns"] == want_t
    # the stored scores are the detector's: scoring the run again gives the same values
    from prepare.detect import get_detection, score_arrays

    _, scores = score_arrays(arrays, get_detection(db, 1).detector, run.model_clock_ns)
    want_s = scores[(t >= lo) & (t < hi)]
    got_s = np.array([np.nan if v is None else v for v in out["anomaly"]["score"]])
    assert np.allclose(got_s, want_s, atol=1e-5, equal_nan=True) and np.isfinite(got_s).any()
    p = out["p_slip"]
    assert p["version"] == "m0001" and p["t_ns"] == want_t
    # the same probabilities as the model over the whole run's features, calibrated as the
    # card says (the deployed predictor's p_slip)
    from prepare.calibration import from_card

    model = get_model(db, "active")
    est, spec = load_model(settings, model)
    tt, valid, chans = run_channels(spec, arrays)
    ends = np.flatnonzero((tt >= lo) & (tt < hi))
    rows = embed(spec, chans, ends).astype(np.float64)
    ok = history_intact(valid, spec.history)[ends] & ~np.isnan(rows).any(axis=1)
    want = from_card(model["metrics"])(est.predict_proba(rows[ok])[:, 1])
    got = np.array([v for v in p["p_slip"] if v is not None])
    assert len(got) == ok.sum() > 40 and np.allclose(got, want, atol=1e-4)


def test_traces_refuse_a_bad_range_and_say_none_without_a_model(labelled):
    settings, db = labelled
    c = _client(settings)
    run = get_run(db, 1)
    r = c.get("/api/runs/1/traces", params={"start_ns": run.end_ns, "end_ns": run.start_ns})
    assert r.status_code == 400 and "non-empty" in r.json()["error"]["message"]
    assert r.json()["error"]["code"] == "bad_request"
    r = c.get(
        "/api/runs/1/traces",
        params={"start_ns": run.start_ns, "end_ns": run.start_ns + 11 * 60 * 10**9},
    )
    assert r.status_code == 400 and "10 minutes" in r.json()["error"]["message"]
    r = c.get("/api/runs/9/traces", params={"start_ns": 0, "end_ns": 1})
    assert r.status_code == 404
    r = c.get(
        "/api/runs/1/traces", params={"start_ns": run.start_ns, "end_ns": run.start_ns + 10**9}
    )
    assert r.status_code == 200 and r.json()["p_slip"] is None
    assert len(r.json()["anomaly"]["score"]) > 10


@pytest.mark.slow
def test_foot_cues_show_the_true_slips_above_the_slip_speed(labelled, labelled_template):
    """The per-leg stance ground speed the review page plots: over 0.15 m/s during a true
    slip of the simulated walk on ice, 0 off stance, and the flagged score cutoff given."""
    from prepare.detect import SLIP_SPEED_MPS, events
    from prepare.simulate import load_truth

    settings, db = labelled
    truth = load_truth(next(labelled_template.parent.glob("*.truth.npz")))
    (a, b) = events(np.asarray(truth["stamp_ns"]), truth["slip"])[3]
    lo, hi = a - 1_000_000_000, b + 1_000_000_000
    c = _client(settings)
    r = c.get("/api/runs/1/foot-cues", params={"start_ns": lo, "end_ns": hi, "max_points": 200})
    assert r.status_code == 200, r.text
    cues = r.json()
    assert cues["slip_mps"] == SLIP_SPEED_MPS and set(cues["speed"]) == {"fl", "fr", "hl", "hr"}
    t = np.array(cues["t_ns"])
    assert len(t) <= 200 and np.all(np.diff(t) > 0) and t[0] >= lo and t[-1] < hi
    speed = np.array([cues["speed"][leg] for leg in ("fl", "fr", "hl", "hr")])
    stance = np.array([cues["stance"][leg] for leg in ("fl", "fr", "hl", "hr")])
    assert np.all(speed[~stance] == 0)
    during = (t >= a - 20_000_000) & (t <= b + 20_000_000)
    assert speed[:, during].max() > SLIP_SPEED_MPS
    lead = local_client(
        create_app(settings), headers={"Authorization": f"Bearer {token(settings, 'lead')}"}
    )
    trace = lead.get("/api/runs/1/traces", params={"start_ns": lo, "end_ns": hi}).json()
    assert trace["anomaly"]["cutoff"] is not None  # a lead sees what was flagged
    blind = c.get("/api/runs/1/traces", params={"start_ns": lo, "end_ns": hi}).json()
    assert blind["anomaly"]["cutoff"] is None  # an annotator does not: review is blind
    assert blind["anomaly"]["score"] == trace["anomaly"]["score"]
    # the score says what it is: a unit for the stance cue, and a sentence
    assert blind["anomaly"]["unit"] == "m/s" and "resting noise" in blind["anomaly"]["meaning"]
    assert 0 <= cues["rest_mps"] < SLIP_SPEED_MPS  # the range's resting level, for the mark key
    bad = c.get("/api/runs/1/foot-cues", params={"start_ns": hi, "end_ns": lo})
    assert bad.status_code == 400 and "non-empty" in bad.json()["error"]["message"]
