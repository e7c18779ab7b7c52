"""The foot tracks the review page plots: each stance foot's ground speed over a range (the
stance detector's cue), with the stance of each foot and the slip speed drawn as a line.

"Foot cues" are the slip model's causal cues (:mod:`prepare.footcue`); these are what the
annotator reads. The API route keeps its path, ``/foot-cues``."""

from __future__ import annotations

import csv
import dataclasses
from typing import TextIO

import numpy as np
import sqlite_utils
from typing_extensions import TypedDict

from prepare.detect._contact import noise_floor, stance_ground_speed
from prepare.detect._imu import ATTITUDE_TAU_S, BodySensors
from prepare.detect._signals import run_signals
from prepare.ingest import StoredArrays, get_run, load_arrays
from prepare.records import Ns, record
from prepare.robot import LEGS
from prepare.robot.contact import LOW_WINDOW_S, SLIP_SPEED_MPS
from prepare.robot.joints import DEFAULT_ROBOT
from prepare.robot.spot import robot_geometry
from prepare.settings import Settings

IMU_LEAD_NS = int(5 * ATTITUDE_TAU_S * 1e9)


@record()
class FootTracks(TypedDict):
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
    # the range's resting level [m/s]: what planted feet exceed one sample in ten from sensor
    # noise alone (detection's noise floor, over the range); the mark key spans a slide
    # from its rise above this to its fall back
    rest_mps: float


@dataclasses.dataclass(frozen=True)
class RangeTracks:
    """Each raw sample's stance ground speed (N, 4) [m/s, 0 off stance] and stance (N, 4)
    over a range: the samples ``t_ns`` (N,) are the stored ones at ``index`` (a slice)."""

    index: slice
    t_ns: np.ndarray
    speed: np.ndarray
    stance: np.ndarray
    cue: dict[str, str]


def range_tracks(
    a: StoredArrays, start_ns: int, end_ns: int, robot: str = DEFAULT_ROBOT
) -> RangeTracks:
    """:class:`RangeTracks` of the raw samples in ``[start_ns, end_ns)``: the foot tracks the
    review page plots and the replay colours the feet by, with ``robot``'s kinematics."""
    t = np.asarray(a.raw_t_ns)
    # the stance test looks back LOW_WINDOW_S at each foot's height: start that much early
    lo = int(np.searchsorted(t, start_ns - int(LOW_WINDOW_S * 1e9)))
    first, hi = (int(v) for v in np.searchsorted(t, [start_ns, end_ns]))
    if hi <= first:
        empty = np.zeros((0, 4))
        return RangeTracks(slice(first, first), t[first:first], empty, empty > 0, {})
    base_t = np.asarray(a.base_t_ns)
    near = a.odometry_near(int(t[lo]), int(t[hi - 1]))
    twist = np.asarray(a.base_twist)
    speed, planted, how = stance_ground_speed(
        robot_geometry(robot),
        t[lo:hi],
        np.asarray(a.raw_values[lo:hi], float),
        base_t[near],
        np.asarray(a.base_pose[near]),
        twist[near] if len(twist) == len(base_t) else np.zeros((0, 6)),
        # the attitude filter settles over seconds: its IMU starts that much before the range
        BodySensors.of(a, int(t[lo]) - IMU_LEAD_NS, int(t[hi - 1])),
    )
    k = first - lo
    return RangeTracks(slice(first, hi), t[first:hi], speed[k:], planted[k:], how)


def write_tracks_csv(
    db: sqlite_utils.Database, settings: Settings, run_id: int, out: TextIO
) -> int:
    """Detection's foot tracks of run ``run_id`` as CSV, one row a tick of the tick clock, as
    detection pooled them (each foot's largest speed within the tick, planted at any sample of
    it): ``stamp_ns``, per foot ``<leg>_stance`` (0/1) and ``<leg>_speed`` [m/s] over the
    ground (empty in swing), and ``reference`` (odometry, imu or feet). Returns the rows."""
    run = get_run(db, run_id)
    arrays = load_arrays(settings.data_dir, run)
    sig = run_signals(arrays, robot_geometry(run.robot), run.model_clock_ns, frozenset({"stance"}))
    assert sig.stance is not None and sig.stance_speed is not None and sig.cue is not None
    reference = _REFERENCE_WORD[sig.cue["reference"].split(" (")[0]]
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(
        ["stamp_ns", *(f"{leg}_{k}" for leg in LEGS for k in ("stance", "speed"))] + ["reference"]
    )
    for t, on, speed in zip(sig.t_ns.tolist(), sig.stance.tolist(), sig.stance_speed.tolist()):
        cells = [c for j in range(4) for c in (int(on[j]), f"{speed[j]:.4f}" if on[j] else "")]
        writer.writerow([t, *cells, reference])
    return len(sig.t_ns)


_REFERENCE_WORD = {
    "odometry twist": "odometry",
    "imu gyro and accelerometer": "imu",
    "imu gyro": "imu",  # detections stored before the accelerometer's velocity
    "planted feet": "feet",
}


def _bin_starts(n: int, bins: int) -> np.ndarray:
    """Where each of ``bins`` near-equal bins of ``n`` samples starts (as np.array_split)."""
    q, r = divmod(n, bins)
    k = np.arange(bins)
    return k * q + np.minimum(k, r)


def foot_tracks(
    db: sqlite_utils.Database,
    settings: Settings,
    run_id: int,
    start_ns: int,
    end_ns: int,
    max_points: int = 1500,
) -> FootTracks:
    """The foot tracks of run ``run_id`` over ``[start_ns, end_ns)`` (see :class:`FootTracks`)."""
    run = get_run(db, run_id)
    c = range_tracks(load_arrays(settings.data_dir, run), start_ns, end_ns, run.robot)
    n = len(c.t_ns)
    if n == 0:
        return FootTracks(
            run_id=run_id,
            t_ns=[],
            speed={},
            stance={},
            slip_mps=SLIP_SPEED_MPS,
            cue={},
            rest_mps=0.0,
        )
    edges = _bin_starts(n, max(1, min(max_points, n)))
    top = np.maximum.reduceat(np.nan_to_num(c.speed), edges, axis=0)
    on = np.logical_or.reduceat(c.stance, edges, axis=0)
    return FootTracks(
        run_id=run_id,
        t_ns=c.t_ns[edges].tolist(),
        speed={leg: np.round(top[:, j], 4).tolist() for j, leg in enumerate(LEGS)},
        stance={leg: on[:, j].tolist() for j, leg in enumerate(LEGS)},
        slip_mps=SLIP_SPEED_MPS,
        cue=c.cue,
        rest_mps=round(noise_floor(np.nan_to_num(c.speed), c.stance), 4),
    )
