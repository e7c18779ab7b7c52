"""The parameters of each job kind, one model each: what :func:`~prepare.jobs.enqueue`
takes, what the job's row stores as JSON, and what its handler reads (``ctx.params``),
checked by pydantic and typed for mypy. Each is registered with its handler
(``@handler(IngestParams)``)."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from prepare.jobs._queue import JobParams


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


class DetectParams(JobParams):
    """Detection of a run again: the settings' detector and the site's operating point
    unless these say otherwise."""

    KIND: ClassVar[str] = "detect"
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


class ImportLabelsParams(JobParams):
    """A label CSV the API received and saved at ``path``."""

    KIND: ClassVar[str] = "import_labels"
    path: str
    bytes: int


class DeployParams(JobParams):
    """A deployment replay of a run through a registered model."""

    KIND: ClassVar[str] = "deploy"
    run_id: int
    model: str = "active"


class TrainParams(JobParams):
    """A training (made by :func:`~prepare.jobs.train_params`, which checks them first);
    ``label_mark``: the label event an automatic retraining was queued at."""

    KIND: ClassVar[str] = "train"
    preset: str
    history_ms: int = 3600
    lookahead_ms: int = 0
    reason: str = "on demand"
    grid: dict[str, list[Any]] | None = None
    label_mark: int | None = None
    robot: str | None = None  # None: the robot with the most labels (prepare.train.one_robot)


class SweepParams(JobParams):
    """A history or look-ahead sweep (its values, else :data:`~prepare.jobs.SWEEPS`')."""

    KIND: ClassVar[str] = "sweep"
    kind: Literal["history", "lookahead"]
    preset: str = "fast"
    values: list[int] | None = None
    grid: dict[str, list[Any]] | None = None


class OperatingPointParams(JobParams):
    """A site's threshold chosen again from its audited slips."""

    KIND: ClassVar[str] = "operating_point"
    site: str
