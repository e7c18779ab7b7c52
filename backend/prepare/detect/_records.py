"""A detection as the stage stores it and the API shows it: one declaration for both."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, computed_field
from typing_extensions import TypedDict

from prepare.records import Ns, record


@record()
class ScoredItem(TypedDict):
    start_ns: Ns
    end_ns: Ns
    score: float


class Detection(BaseModel):
    """A run's active detection: the detector, its parameters (the operating point, the item
    cap, the trade-off curve), its ticks in and outside items (``frames``, as the API and the
    schema call them), and the anomaly items. One declaration for the stage and the API."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    id: int
    run_id: int
    detector: str
    params: dict[str, Any]
    frames: int
    frames_in_items: int
    items: list[ScoredItem]
    held: list[ScoredItem] = []  # the second tier: past the review budget, out of the queue

    @computed_field  # type: ignore[prop-decorator]  # pydantic's documented pattern
    @property
    def effort_reduction(self) -> float:
        return 1.0 - self.frames_in_items / self.frames if self.frames else 1.0

    @property
    def spans(self) -> list[tuple[int, int, float]]:
        """The items as ``(start_ns, end_ns, score)``."""
        return [(i["start_ns"], i["end_ns"], i["score"]) for i in self.items]

    def to_dict(self) -> dict[str, Any]:
        return self.model_dump()
