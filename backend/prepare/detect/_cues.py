"""The foot cues the review page plots: each stance foot's ground speed over a range (the
stance detector's cue), with the stance of each foot and the slip speed drawn as a line."""

from __future__ import annotations

import functools

import numpy as np
import sqlite_utils
from typing_extensions import TypedDict

from prepare.detect._contact import stance_ground_speed
from prepare.ingest import get_run, load_arrays
from prepare.records import Ns, record
from prepare.robot import LEGS
from prepare.robot.contact import LOW_WINDOW_S
from prepare.settings import Settings

SLIP_SPEED_MPS = 0.15  # a stance foot moving faster than this over the ground slips


@record()
class FootCues(TypedDict):
    """Per leg, the ground speed of the foot while in stance [m/s] (0 off stance) and
    whether it is in stance, at the raw samples of a range (binned to at most
    ``max_points``: the fastest speed of a bin, stance if any sample was); ``cue`` says
    what the speed was measured against."""

    run_id: int
    t_ns: list[Ns]
    speed: dict[str, list[float]]
    stance: dict[str, list[bool]]
    slip_mps: float
    cue: dict[str, str]


@functools.lru_cache(maxsize=1)
def _geometry():
    # the review page asks for every item: compile the Spot model's legs once per process
    from prepare.robot.kinematics import LegGeometry
    from prepare.robot.spot import load_spot

    return LegGeometry.from_model(load_spot())


def foot_cues(
    db: sqlite_utils.Database,
    settings: Settings,
    run_id: int,
    start_ns: int,
    end_ns: int,
    max_points: int = 1500,
) -> FootCues:
    """The foot cues of run ``run_id`` over ``[start_ns, end_ns)`` (see :class:`FootCues`)."""
    run = get_run(db, run_id)
    a = load_arrays(settings.data_dir, run.sha256)
    t = np.asarray(a.raw_t_ns)
    # the stance test looks back LOW_WINDOW_S at each foot's height: start that much early
    lo = int(np.searchsorted(t, start_ns - int(LOW_WINDOW_S * 1e9)))
    first, hi = (int(v) for v in np.searchsorted(t, [start_ns, end_ns]))
    if hi <= first:
        return FootCues(
            run_id=run_id, t_ns=[], speed={}, stance={}, slip_mps=SLIP_SPEED_MPS, cue={}
        )
    speed, planted, how = stance_ground_speed(
        _geometry(),
        t[lo:hi],
        np.asarray(a.raw_values[lo:hi], float),
        np.asarray(a.base_t_ns),
        np.asarray(a.base_pose),
        np.asarray(a.base_twist),
    )
    k = first - lo
    bins = np.array_split(np.arange(hi - first), max(1, min(max_points, hi - first)))
    edges = [b[0] for b in bins]
    top = np.maximum.reduceat(np.nan_to_num(speed[k:]), edges, axis=0)
    on = np.logical_or.reduceat(planted[k:], edges, axis=0)
    return FootCues(
        run_id=run_id,
        t_ns=t[first:hi][edges].tolist(),
        speed={leg: np.round(top[:, j], 4).tolist() for j, leg in enumerate(LEGS)},
        stance={leg: on[:, j].tolist() for j, leg in enumerate(LEGS)},
        slip_mps=SLIP_SPEED_MPS,
        cue=how,
    )
