"""Review: the annotation queue, label events, audits, double labelling, import and export.

Labels belong to time ranges on the log's clock, not to item ids, so they
survive re-detection. Label events are append-only; undo is a new event.
"""

from prepare.review._confirmed import Covering, confirmed_slips, confirmed_spans
from prepare.review._estimate import (
    RecallEstimate,
    Stratum,
    StratumCounts,
    sampled_strata,
    stratified_recall,
)
from prepare.review._io import EXPORT_FORMATS, Format, export, import_csv
from prepare.review._labels import (
    VERDICTS,
    BadLabel,
    LabelIn,
    current_labels,
    get_event,
    submit,
    undo,
)
from prepare.review._queue import (
    ORDERS,
    Order,
    adjudication_queue,
    get_item,
    items_left,
    next_item,
    release,
)
from prepare.review._recall import (
    OperatingPoint,
    ScoredSlip,
    choose,
    current_operating_point,
    deciding_label,
    recall_at,
    run_strata,
    scored_slips,
    store_operating_point,
    wilson,
)
from prepare.review._records import ClaimedItem, ImportResult, ItemState, LabelEvent, Span
from prepare.review._sampling import add_audits_and_doubles, normal_windows
from prepare.review._spans import SpanIn, SpanLimits, over_bounds, spans_of
from prepare.review._states import item_states

__all__ = [
    "EXPORT_FORMATS",
    "Format",
    "ORDERS",
    "Order",
    "VERDICTS",
    "BadLabel",
    "ClaimedItem",
    "ImportResult",
    "ItemState",
    "LabelEvent",
    "LabelIn",
    "Span",
    "SpanIn",
    "SpanLimits",
    "OperatingPoint",
    "RecallEstimate",
    "ScoredSlip",
    "Stratum",
    "StratumCounts",
    "add_audits_and_doubles",
    "adjudication_queue",
    "choose",
    "current_operating_point",
    "Covering",
    "confirmed_slips",
    "confirmed_spans",
    "current_labels",
    "deciding_label",
    "export",
    "get_event",
    "get_item",
    "import_csv",
    "item_states",
    "items_left",
    "next_item",
    "normal_windows",
    "recall_at",
    "release",
    "run_strata",
    "sampled_strata",
    "scored_slips",
    "over_bounds",
    "spans_of",
    "store_operating_point",
    "stratified_recall",
    "submit",
    "undo",
    "wilson",
]
