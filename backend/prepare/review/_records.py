"""The review stage's records: a claimed item, a label event, an item with its outcome."""

from __future__ import annotations

from typing import Any, Literal, NotRequired, get_args

from typing_extensions import TypedDict

from prepare.records import Ns, Stamp, record
from prepare.robot.joints import Leg

Verdict = Literal["slip", "no_slip", "unsure"]  # the one declaration; VERDICTS its tuple
VERDICTS: tuple[str, ...] = get_args(Verdict)


@record(
    {
        "id": 12,
        "run_id": 1,
        "start_ns": 1_700_000_041_500_000_000,
        "end_ns": 1_700_000_043_000_000_000,
        "lease_expires_at": 1_765_880_000.0,
    }
)
class ClaimedItem(TypedDict):
    """A review item claimed for an annotator, with the end of its lease (unix seconds)."""

    id: int
    run_id: int
    start_ns: Ns
    end_ns: Ns
    lease_expires_at: float


@record(
    {"onset_ns": 1_700_000_042_100_000_000, "offset_ns": 1_700_000_042_400_000_000, "legs": ["hl"]}
)
class Span(TypedDict):
    """One slip of a slip label: ``[onset_ns, offset_ns)`` and the legs that slipped."""

    onset_ns: Ns
    offset_ns: Ns
    legs: list[Leg]


@record(
    {
        "id": 40,
        "run_id": 1,
        "item_id": 12,
        "start_ns": 1_700_000_041_500_000_000,
        "end_ns": 1_700_000_043_000_000_000,
        "verdict": "slip",
        "onset_ns": 1_700_000_042_100_000_000,
        "offset_ns": 1_700_000_042_400_000_000,
        "legs": ["hl"],
        "spans": [
            {
                "onset_ns": 1_700_000_042_100_000_000,
                "offset_ns": 1_700_000_042_400_000_000,
                "legs": ["hl"],
            }
        ],
        "comment": "",
        "annotator": "ana",
        "role": "annotator",
        "client_ms": 5200,
        "server_ms": 5400,
        "undoes": None,
        "idempotency_key": "3f1c",
        "created_at": "2026-12-16T10:05:00Z",
    }
)
class LabelEvent(TypedDict):
    """One append-only label event: a verdict on ``[start_ns, end_ns)`` of a run, or an
    undo (verdict ``undone``, ``undoes`` naming the event taken back). A slip verdict has
    one span per slip; ``onset_ns``, ``offset_ns`` and ``legs`` are their extent (the first
    onset, the last offset, every leg named)."""

    id: int
    run_id: int
    item_id: int | None
    start_ns: Ns
    end_ns: Ns
    verdict: Literal["slip", "no_slip", "unsure", "undone"]
    onset_ns: Ns | None
    offset_ns: Ns | None
    legs: list[Leg]
    spans: list[Span]
    comment: str
    annotator: str
    role: Literal["annotator", "lead", "import"]
    client_ms: int | None
    server_ms: int | None
    undoes: int | None
    idempotency_key: str | None
    created_at: Stamp
    provenance: dict[str, str] | None  # an import's: the role and time its export gave
    lease_override: NotRequired[str]


@record()
class ItemState(TypedDict):
    """An item with its labels' outcome: the verdict ("disputed" when its annotators
    disagree and no lead has decided), whether it is reviewed, and the labels on it."""

    id: int
    detection_id: int
    run_id: int
    start_ns: Ns
    end_ns: Ns
    score: float
    kind: Literal["anomaly", "audit"]
    needs_labels: int
    p_slip: float | None
    active: int
    sample_share: float | None
    site: str | None
    reviewed: bool
    verdict: str | None
    labels: list[dict[str, Any]]


@record({"rows": 120, "imported": 118})
class ImportResult(TypedDict):
    """Rows read from the CSV, and events added (a row imported before adds none)."""

    rows: int
    imported: int
