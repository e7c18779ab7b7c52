"""The model registry's records: a version in full, a version in a list, an experiment."""

from __future__ import annotations

from typing import Any, Literal

from typing_extensions import TypedDict

from prepare.records import Ns, Stamp, record
from prepare.settings import PresetName, SweepKind

_VERSION = {
    "id": 3,
    "version": "m0003",
    "job_id": 21,
    "preset": "fast",
    "history_ms": 3600,
    "lookahead_ms": 0,
    "params": {"max_iter": 150},
    "spec": {"clock_ns": 20_000_000, "history": 180},
    "label_snapshot": "a41c09",
    "runs": [1, 2],
    "rows": 5909,
    "train_seconds": 184.2,
    "code_version": "0.1.0+8f2f200",
    "files": {"onnx": {"name": "model.onnx", "bytes": 812_000, "sha256": "c0ffee"}},
    "active": True,
    "activated_at": "2026-12-16T11:00:00Z",
    "created_at": "2026-12-16T11:00:00Z",
    "activated_by": "auto",
    "activation_reason": None,
    "candidate_why": None,
    "verdict": {
        "usable": True,
        "text": "Usable: it catches 80% of slips in validation (40 of 50), with 1.2 false "
        "alarms a minute of walking.",
    },
}


class Verdict(TypedDict):
    """Usable or not yet, in words a lead reads (the rules: prepare/models/_verdict.py)."""

    usable: bool
    text: str


class _Version(TypedDict):
    id: int
    version: str
    job_id: int | None
    preset: PresetName
    history_ms: int
    lookahead_ms: int
    params: dict[str, Any]
    spec: dict[str, Any]
    label_snapshot: str
    runs: list[int]
    rows: int
    train_seconds: float
    code_version: str
    files: dict[str, dict[str, Any]]
    active: bool
    activated_at: Stamp | None
    created_at: Stamp
    activated_by: Literal["auto", "lead"] | None
    activation_reason: str | None  # a lead's, when the version activated was not usable
    candidate_why: str | None
    verdict: Verdict


@record(_VERSION | {"metrics": {"threshold": 0.88, "grouped": {}, "events": {}}})
class ModelVersion(_Version):
    """A model version with its whole record: ``metrics`` holds both validation splits,
    the event metrics, feature importance and the ablation, as the model card shows them."""

    metrics: dict[str, Any]


@record(
    _VERSION
    | {
        "summary": {
            "stratified": {"precision": 0.8, "recall": 0.7, "f": 0.75, "pr_auc": 0.8},
            "grouped": {"precision": 0.6, "recall": 0.6, "f": 0.6, "pr_auc": 0.6},
            "events": None,
        },
        "ablated": False,
    }
)
class ModelSummary(_Version):
    """A model version in a list: its metrics cut to the means of each split (and the event
    metrics; None for versions trained before them)."""

    summary: dict[str, Any]
    ablated: bool


@record(
    {
        "id": 1,
        "kind": "lookahead",
        "job_id": 30,
        "preset": "fast",
        "points": [{"value": 0, "f": 0.57}, {"value": 720, "f": 0.66}],
        "created_at": "2026-12-16T12:00:00Z",
    }
)
class Experiment(TypedDict):
    """A sweep of the history length or the look-ahead: one point per value trained."""

    id: int
    kind: SweepKind
    job_id: int | None
    preset: PresetName
    points: list[dict[str, Any]]
    created_at: Stamp


@record()
class PSlipTrace(TypedDict):
    """The active model's p_slip per model tick over a range (null: not enough history)."""

    version: str
    threshold: float
    lookahead_ms: int
    t_ns: list[Ns]
    p_slip: list[float | None]
