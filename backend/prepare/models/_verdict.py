"""A model version's verdict in words, for a lead: usable or not yet, and what to do.

The rules read only the stored grouped out-of-fold event metrics at the card's recommended
threshold (the slips of labelled logs the fold's model never saw), in this order:

1. fewer than ``MIN_EVENTS`` slip events in validation: not usable yet, too few to judge;
2. event recall under ``MIN_RECALL``: not usable yet, it misses most slips;
3. event precision under ``MIN_PRECISION``: not usable yet, most alarms are false;
4. otherwise usable, with its recall and false alarms per minute.

"About N more slips": as many again as it was validated on, and at least enough to reach
``MIN_EVENTS``. More labels raised event F most while they were few (bench/README.md's
learning curve); it is a rule of thumb, and says so.
"""

from __future__ import annotations

from typing import Any

MIN_EVENTS = 20
MIN_RECALL = 0.5
MIN_PRECISION = 0.5


def more_slips(events: int) -> int:
    """How many more confirmed slips to label, by the rule of thumb above."""
    return max(MIN_EVENTS - events, events, 1)


def verdict(metrics: dict[str, Any]) -> dict[str, Any]:
    """``{"usable": bool, "text": str}`` for a model's stored metrics (None: trained before
    event metrics, so there is nothing to judge by)."""
    ev = metrics.get("events")
    if not ev:
        return {"usable": False, "text": "No verdict: trained before slips were counted as events."}
    n, caught, alarms = ev["events"], ev["caught"], ev["alarms"]
    more = f"label about {more_slips(n)} more slips (a rule of thumb) and train again"
    if n < MIN_EVENTS:
        return {
            "usable": False,
            "text": f"Not usable yet: it was validated on {n} slip events only, too few to "
            f"judge; {more}.",
        }
    if ev["recall"] < MIN_RECALL:
        return {
            "usable": False,
            "text": f"Not usable yet: it catches {caught} of {n} slips in validation; {more}.",
        }
    if ev["precision"] < MIN_PRECISION:
        false = ev["false_alarms"]
        return {
            "usable": False,
            "text": f"Not usable yet: {false} of its {alarms} alarms in validation were false "
            f"({ev['false_alarms_per_min']:.1f} a minute of walking); {more}.",
        }
    return {
        "usable": True,
        "text": f"Usable: it catches {ev['recall']:.0%} of slips in validation ({caught} of "
        f"{n}), with {ev['false_alarms_per_min']:.1f} false alarms a minute of walking.",
    }
