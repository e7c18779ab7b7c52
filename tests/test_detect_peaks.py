"""Candidates at the cue's peaks, the stance operating point in m/s, and the migration that
voids the stance thresholds chosen in the old unit."""

import json

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from prepare.detect import flag, operating_point, peaks

MS = 1_000_000


@settings(max_examples=200, deadline=None)
@given(
    scores=st.lists(st.floats(0, 5), min_size=1, max_size=300),
    threshold=st.floats(0, 5),
    radius=st.sampled_from([0, 60 * MS, 500 * MS]),
)
def test_peaks_are_flagged_local_maxima_far_apart_that_cover_every_flagged_maximum(
    scores, threshold, radius
):
    s = np.asarray(scores)
    t = np.arange(len(s), dtype=np.int64) * 60 * MS
    flags = flag(s, np.ones(len(s), bool), threshold=threshold)
    kept = peaks(t, s, flags, radius)
    assert not (kept & ~flags).any()
    times = t[kept]
    assert (np.diff(times) > radius).all()  # non-maximum suppression over the radius
    left = np.concatenate([[-np.inf], np.where(flags, s, -np.inf)[:-1]])
    right = np.concatenate([np.where(flags, s, -np.inf)[1:], [-np.inf]])
    maxima = np.flatnonzero(flags & (s >= left) & (s > right))
    for i in maxima:  # each flagged local maximum lies within the radius of a kept one as high
        near = kept & (np.abs(t - t[i]) <= radius) & (s >= s[i])
        assert near.any()


def test_two_slides_half_a_second_apart_are_one_candidate_a_long_stretch_is_one_too():
    t = np.arange(100, dtype=np.int64) * 60 * MS
    s = np.zeros(100)
    s[[20, 26]] = [0.5, 0.4]  # 360 ms apart: one review window holds both
    s[60:80] = 0.3  # a long slide: a plateau, one candidate at its end, not twenty
    kept = peaks(t, s, s >= 0.2)
    assert np.flatnonzero(kept).tolist() == [20, 79]


def test_the_stance_default_is_a_speed_and_the_others_a_share(settings):
    assert operating_point(settings, "stance", None, None) == (None, settings.slip_cue_mps)
    assert operating_point(settings, "paper", None, None) == (settings.contamination, None)
    assert operating_point(settings, "stance", 0.05, None) == (0.05, None)  # for comparison


def test_a_detection_records_its_speed_and_unit(db, settings, tmp_path):
    from prepare.detect import detect_run
    from prepare.ingest import ingest_file
    from prepare.simulate import simulate

    log = simulate(minutes=0.3, seed=3, out_dir=tmp_path, jobs=1, terrain="ice")
    run = ingest_file(db, settings, log.mcap).run
    det = detect_run(db, settings, run.id)
    p = det.params
    assert det.detector == "stance" and p["threshold"] == settings.slip_cue_mps
    assert p["unit"] == "m/s" and p["peaks"] is True and p["contamination"] is None
    assert p["cue"]["point"] == "contact"
    higher = detect_run(db, settings, run.id, threshold=1.0)  # a quieter operating point
    assert higher.effort_reduction >= det.effort_reduction


def test_the_migration_voids_stance_thresholds_and_queues_detection(settings, tmp_path):
    from helpers import database_at

    from prepare.db import connect

    s = settings
    db = database_at(s, tmp_path, 11)
    db.execute(
        "INSERT INTO runs (id, sha256, file_name, format, samples, start_ns, end_ns, "
        "duration_ns, model_clock_ns, model_samples, signals_present, signals_derived, "
        "created_at) VALUES (1, 'x', 'a.mcap', 'mcap', 1, 0, 10, 10, 60000000, 1, '[]', '[]', "
        "'now')"
    )
    db.execute(
        "INSERT INTO detections (run_id, detector, params, frames, frames_in_items, active, "
        "created_at) VALUES (1, 'stance', '{}', 1, 0, 1, 'now')"
    )
    for detector, threshold in (("stance", 3.2), ("paper", 0.61)):
        db.execute(
            "INSERT INTO operating_points (site, detector, threshold, target_recall, slips, "
            "audited_slips, effective_n, why, created_at) VALUES (?, ?, ?, 0.98, 40, 30, 12, "
            "'chosen', 'now')",
            [detector, detector, threshold],
        )
    db.close()
    db = connect(s, migrate=True)
    newest = {
        r["site"]: r
        for r in db.query("SELECT * FROM operating_points ORDER BY id")  # the newest wins
    }
    assert newest["stance"]["threshold"] is None and "m/s" in newest["stance"]["why"]
    assert "3.2" in newest["stance"]["why"]
    assert newest["paper"]["threshold"] == 0.61  # another unit: untouched
    jobs = list(db.query("SELECT kind, status, params, stage FROM jobs"))
    assert [(j["kind"], j["status"], json.loads(j["params"])) for j in jobs] == [
        ("detect", "queued", {"run_id": 1})
    ]
    assert "migration 12" in jobs[0]["stage"]
