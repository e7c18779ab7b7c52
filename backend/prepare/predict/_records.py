"""The deployment replay's records: a replay kept, its list entry, and the slip-risk grid."""

from __future__ import annotations

from typing import NotRequired

from typing_extensions import TypedDict

from prepare.records import Ns, Stamp, record


@record(
    {
        "cell_m": 0.5,
        "origin": [-1.0, -2.5],
        "shape": [2, 2],
        "mean_p": [[0.1, None], [0.7, 0.2]],
        "samples": [[40, 0], [25, 31]],
        "slips": [[0, 0], [2, 0]],
    }
)
class RiskGrid(TypedDict):
    """Mean p_slip and confirmed slips per ground cell of the odometry frame: row i, column
    j is the cell at ``origin + (i, j) * cell_m`` metres (null: never visited)."""

    cell_m: float
    origin: list[float]
    shape: list[int]
    mean_p: list[list[float | None]]
    samples: list[list[int]]
    slips: list[list[int]]


@record()
class Timeline(TypedDict):
    t_ns: list[Ns]
    p_slip: list[float | None]


@record()
class Walked(TypedDict):
    """The base's path in the odometry frame (metres) at some of the model ticks."""

    t_ns: list[Ns]
    xy: list[list[float]]


@record()
class Deployment(TypedDict):
    """What the predictor would have done on a run: p_slip per model tick (every second
    tick), the safe-mode intervals, the confirmed slips beside them, and the risk grid (null
    without odometry)."""

    run_id: int
    model: str
    lookahead_ms: int
    threshold: float
    threshold_rule: NotRequired[str]  # which threshold applies, in words (not in old replays)
    slips: int
    slips_preceded_by_safe_mode: int
    slips_in_safe_mode_by_their_end: int
    safe_time_share: float
    lead_ms: list[float]
    safe_intervals: list[list[Ns]]
    slips_ns: list[list[Ns]]
    timeline: Timeline
    risk: RiskGrid | None
    path: NotRequired[Walked | None]


@record()
class DeploymentRef(TypedDict):
    """A replay kept: which model, by which job, when."""

    id: int
    job_id: int | None
    model: str
    finished_at: Stamp
