"""The run page's deployment timeline (SVG): ticks in seconds, the threshold labelled, every
confirmed slip visible, a legend one can read."""

from __future__ import annotations

import re

from test_frontend import _contrast

from prepare.models import deployment_svg
from prepare.models._plot import SAFE_TEXT, SLIP, SLIP_MIN_PX

S = 1_000_000_000


def _dep(slips):
    t = [k * S // 10 for k in range(6000)]  # 10 minutes
    return {
        "timeline": {"t_ns": t, "p_slip": [0.1 + 0.8 * (k % 500 == 0) for k in range(len(t))]},
        "safe_intervals": [[60 * S, 120 * S]],
        "slips_ns": slips,
        "threshold": 0.62,
    }


def test_every_slip_is_drawn_and_the_axes_are_labelled():
    slips = [[k * 90 * S, k * 90 * S + 60_000_000] for k in range(1, 7)]  # 60 ms each
    svg = deployment_svg(_dep(slips))
    widths = [
        float(w) for w in re.findall(r'class="slip" x="[\d.]+" y="\d+" width="([\d.]+)"', svg)
    ]
    assert len(widths) == 6 and min(widths) >= SLIP_MIN_PX
    ticks = [float(v) for v in re.findall(r'class="tick"[^>]*>([\d.]+)</text>', svg)]
    assert len(ticks) >= 3 and ticks[0] == 0 and ticks[-1] <= 600
    assert "s from the run's start" in svg
    assert "safe mode above p_slip 0.62" in svg
    for colour in (SAFE_TEXT, SLIP):  # the legend's words are readable on white
        assert _contrast(colour, "#ffffff") >= 4.5, colour
