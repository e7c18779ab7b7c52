"""The parameters of each job kind, one model each: what :func:`~prepare.jobs.enqueue`
takes, what the job's row stores as JSON, and what its handler reads (``ctx.params``),
checked by pydantic and typed for mypy. Each is registered with its handler
(``@handler(IngestParams)``)."""

from __future__ import annotations

from typing import Any, ClassVar

from prepare.jobs._queue import JobParams
from prepare.settings import HISTORY_MS, SweepKind


class IngestParams(JobParams):
    """An uploaded log to ingest (then detect); ``delete_after`` removes the upload."""

    KIND: ClassVar[str] = "ingest"
    path: str
    file_name: str | None = None
    site: str | None = None
    joint_map: dict[str, str] | None = None
    robot: str | None = None  # prepare.robot.ROBOTS; None: the site's, else the log's names
    delete_after: bool = False
    bytes: int | None = None
    LIMIT_S: ClassVar[float] = 900.0  # decoding, then the detection of the new run

    def time_limit_s(self) -> float:
        return self.LIMIT_S + 2.0 * (self.bytes or 0) / 1e6  # 2 s a MB: 2 GiB in 75 minutes


class DetectParams(JobParams):
    """Detection of a run again: the settings' detector and the site's operating point
    unless these say otherwise."""

    KIND: ClassVar[str] = "detect"
    LIMIT_S: ClassVar[float] = 1800.0
    run_id: int
    detector: str | None = None
    contamination: float | None = None
    threshold: float | None = None


class DemoParams(JobParams):
    """One part of the built-in demo: a simulated walk of ``minutes`` from ``seed``."""

    KIND: ClassVar[str] = "demo"
    minutes: float
    seed: int
    part: int = 0
    parts: int = 1

    def time_limit_s(self) -> float:
        return 600.0 + 60.0 * self.minutes  # simulating a minute takes seconds


class ImportLabelsParams(JobParams):
    """A label CSV the API received and saved at ``path``."""

    KIND: ClassVar[str] = "import_labels"
    path: str
    bytes: int

    def time_limit_s(self) -> float:
        return 600.0 + 10.0 * self.bytes / 1e6  # about 10k labels a MB


class DeployParams(JobParams):
    """A deployment replay of a run through a registered model."""

    KIND: ClassVar[str] = "deploy"
    LIMIT_S: ClassVar[float] = 1800.0
    run_id: int
    model: str = "active"


class TrainParams(JobParams):
    """A training (made by :func:`~prepare.jobs.train_params`, which checks them first);
    ``label_mark``: the label event an automatic retraining was queued at."""

    KIND: ClassVar[str] = "train"
    preset: str
    history_ms: int = HISTORY_MS
    lookahead_ms: int = 0
    reason: str = "on demand"
    grid: dict[str, list[Any]] | None = None
    label_mark: int | None = None
    robot: str | None = None  # None: the robot with the most labels (prepare.train.one_robot)

    def time_limit_s(self) -> float:
        return train_time_limit_s(self.preset)


def train_time_limit_s(preset: str, rows: int | None = None) -> float:
    """A training's wall-time limit: the preset's for up to 200k rows (the paper preset's
    full grid takes about an hour on 3 hours of logs, so it gets four), and in proportion
    past them; before the rows are known, the preset's."""
    base = 4 * 3600.0 if preset == "paper" else 3600.0
    return base * max(1.0, (rows or 0) / 200_000)


SWEEPS = {
    "history": [0, 600, 1200, 2400, 3600, 4800, 6000],
    "lookahead": [0, 120, 240, 480, 720, 960],
}


class SweepParams(JobParams):
    """A history or look-ahead sweep (its values, else :data:`~prepare.jobs.SWEEPS`')."""

    KIND: ClassVar[str] = "sweep"
    kind: SweepKind
    preset: str = "fast"
    values: list[int] | None = None
    grid: dict[str, list[Any]] | None = None

    def time_limit_s(self) -> float:
        return train_time_limit_s(self.preset) * len(self.values or SWEEPS[self.kind])


class OperatingPointParams(JobParams):
    """A site's threshold chosen again from its audited slips."""

    KIND: ClassVar[str] = "operating_point"
    LIMIT_S: ClassVar[float] = 600.0
    site: str
