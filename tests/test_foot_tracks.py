"""The review page's foot tracks tell slips from steps: a stance foot's contact-point speed
crosses the 0.15 m/s slip line only where the simulator's truth has a slide (issue 31's
"at most 1 crossing a minute outside every slide"), on a log of seeds never used in
development, with noisy odometry (the hardest of the three conditions)."""

from __future__ import annotations

import numpy as np
import pytest

from prepare.detect._tracks import range_tracks
from prepare.ingest import ingest_file, load_arrays
from prepare.robot.contact import SLIP_SPEED_MPS
from prepare.simulate import load_truth, simulate
from prepare.train._events import segments

NEAR_NS = 100_000_000  # a crossing this close to a slide is that slide's


def crossings_outside_slides(cues, truth) -> tuple[int, int]:
    """(outside, all): runs of samples with a stance foot over the line, and those of them
    that no slide of the truth (any foot's slip speed over the line, however short) comes
    within NEAR_NS of."""
    stamp = np.asarray(truth["stamp_ns"])
    slide = (np.asarray(truth["foot_slip_speed"]) > SLIP_SPEED_MPS).any(axis=1)
    over = (cues.stance & (np.nan_to_num(cues.speed) > SLIP_SPEED_MPS)).any(axis=1)
    runs = segments(np.zeros(len(over), int), np.arange(len(over)), over)
    n = 0
    for _, a, b in runs:
        i, j = np.searchsorted(stamp, [cues.t_ns[a] - NEAR_NS, cues.t_ns[b - 1] + NEAR_NS])
        n += not slide[i:j].any()
    return n, len(runs)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["trot", "walk"])
def test_a_normal_step_stays_under_the_slip_line(db, settings, tmp_path, controller):
    log = simulate(
        minutes=2, seed=9401, out_dir=tmp_path, jobs=2, odometry="noisy", controller=controller
    )
    run = ingest_file(db, settings, log.mcap).run
    cues = range_tracks(load_arrays(settings.data_dir, run.sha256), run.start_ns, run.end_ns)
    minutes = (run.end_ns - run.start_ns) / 60e9
    outside, crossings = crossings_outside_slides(cues, load_truth(log.truth))
    assert crossings > 0  # the log's slides cross the line: the track is not flat
    assert outside / minutes <= 1.0, (outside, crossings, minutes)
