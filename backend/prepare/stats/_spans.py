"""Slips counted as spans, how well two annotators' spans overlap, and the conflicts of a
slip span with a neighbouring item labelled no slip."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from prepare.review import LabelEvent, Span, deciding_label


def slips_of(item: Mapping[str, Any], spans: Mapping[int, list[Span]]) -> int:
    """The slips an item with a slip verdict holds: the spans of its deciding label (the
    newest final one, else the newest slip label of an annotator)."""
    if item["verdict"] != "slip":
        return 0
    deciding = deciding_label(item)
    if deciding is None:  # agreed without a slip label of its own: one slip
        return 1
    return max(1, len(spans.get(deciding["id"], [])))


def overlap(a: Sequence[Span], b: Sequence[Span]) -> float:
    """Intersection over union of the time two span lists cover (1.0: the same slips)."""
    both = sum(
        max(0, min(x["offset_ns"], y["offset_ns"]) - max(x["onset_ns"], y["onset_ns"]))
        for x in a
        for y in b
    )
    total = sum(s["offset_ns"] - s["onset_ns"] for s in (*a, *b)) - both
    return both / total if total > 0 else 1.0


def conflicts(items: Sequence[Mapping[str, Any]], slips: Sequence[LabelEvent]) -> list[dict]:
    """Each confirmed slip span that reaches into an item whose verdict is no slip: the
    slip wins on the ticks they share, and a lead should look at both."""
    out = []
    no_slip = [i for i in items if i["verdict"] == "no_slip"]
    for lab in slips:
        for span in lab["spans"]:
            for item in no_slip:
                shared = min(span["offset_ns"], item["end_ns"]) - max(
                    span["onset_ns"], item["start_ns"]
                )
                if item["run_id"] == lab["run_id"] and shared > 0:
                    out.append(
                        {
                            "run_id": lab["run_id"],
                            "label_id": lab["id"],
                            "item_id": item["id"],
                            "onset_ns": span["onset_ns"],
                            "offset_ns": span["offset_ns"],
                            "shared_ns": shared,
                        }
                    )
    return out
