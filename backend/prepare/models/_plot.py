"""Small SVG line plots for the lead's model page (no plotting library on the server)."""

from __future__ import annotations

from collections.abc import Mapping
from html import escape
from typing import Any

W, H, PAD = 560, 300, 48
SERIES = [
    ("full", "grouped", "#111", "full model, grouped CV"),
    ("full", "stratified", "#888", "full model, stratified CV"),
    ("ablated", None, "#d62728", "ablated model (selection split)"),
]


def _value(point: dict, part: str, split: str | None) -> float | None:
    block = point.get(part)
    if not block:
        return None
    return (block.get(split) if split else next(iter(block.values())))["f"]


def _canvas(width: int, lo: float, hi: float):
    """(x scale, y scale for 0..1, the opening elements) of a plot ``width`` pixels wide."""

    def sx(v):
        return PAD + (v - lo) / (hi - lo) * (width - 2 * PAD)

    def sy(v):
        return H - PAD - v * (H - 2 * PAD)

    head = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{H}" '
        f'viewBox="0 0 {width} {H}" font-family="sans-serif" font-size="12">',
        f'<rect width="{width}" height="{H}" fill="white"/>',
    ]
    return sx, sy, head


def sweep_svg(kind: str, points: list[dict]) -> str:
    """F (0..1) against the swept value [ms], one polyline per model and split."""
    xs = [p["x_ms"] for p in points] or [0]
    sx, sy, out = _canvas(W, min(xs), max(max(xs), min(xs) + 1))
    for k in range(6):
        y = sy(k / 5)
        out.append(
            f'<line x1="{PAD}" x2="{W - PAD}" y1="{y:.1f}" y2="{y:.1f}" stroke="#eee"/>'
            f'<text x="{PAD - 6}" y="{y + 4:.1f}" text-anchor="end">{k / 5:.1f}</text>'
        )
    for v in xs:
        out.append(f'<text x="{sx(v):.1f}" y="{H - PAD + 16}" text-anchor="middle">{v}</text>')
    label = "history [ms]" if kind == "history" else "look-ahead [ms]"
    out.append(
        f'<text x="{W / 2}" y="{H - 8}" text-anchor="middle">{escape(label)}</text>'
        f'<text x="14" y="{H / 2}" transform="rotate(-90 14 {H / 2})" '
        'text-anchor="middle">F score</text>'
    )
    for n, (part, split, color, name) in enumerate(SERIES):
        pts = [(sx(p["x_ms"]), sy(v)) for p in points if (v := _value(p, part, split)) is not None]
        if pts:
            path = " ".join(f"{x:.1f},{y:.1f}" for x, y in pts)
            out.append(f'<polyline fill="none" stroke="{color}" stroke-width="2" points="{path}"/>')
            out += [f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3" fill="{color}"/>' for x, y in pts]
        out.append(
            f'<text x="{W - PAD}" y="{16 + 14 * n}" text-anchor="end" fill="{color}">'
            f"{escape(name)}</text>"
        )
    out.append("</svg>")
    return "".join(out)


SLIP_MIN_PX = 3  # a slip of 60 ms on a 10-minute run is drawn this wide at least
# WCAG AA on white for the legend's words; the shading light, its word dark
LINE, SLIP, SAFE_FILL, SAFE_TEXT = "#0072b2", "#c0392b", "#ffe2b8", "#8a4b00"


def _time_ticks(t0: int, t1: int, sx) -> list[str]:
    """Ticks in seconds from the run's start, at a round step (8 at most)."""
    span = (t1 - t0) / 1e9
    step = next(s for s in (1, 2, 5, 10, 15, 30, 60, 120, 300, 600, 1800, 3600) if span / s <= 8)
    out = []
    for k in range(int(span // step) + 1):
        x = sx(t0 + k * step * 1e9)
        out.append(
            f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{H - PAD}" y2="{H - PAD + 4}" stroke="#333"/>'
            f'<text class="tick" x="{x:.1f}" y="{H - PAD + 16}" text-anchor="middle">'
            f"{k * step:g}</text>"
        )
    return out


def deployment_svg(dep: Mapping[str, Any]) -> str:
    """p_slip over the run, the threshold (labelled), safe-mode spans shaded, every confirmed
    slip drawn at least :data:`SLIP_MIN_PX` wide, time ticks in seconds."""
    t = dep["timeline"]["t_ns"]
    if not t:
        return f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}"/>'
    w = 900
    t0, t1 = t[0], max(t[-1], t[0] + 1)
    sx, sy, out = _canvas(w, t0, t1)
    for a, b in dep["safe_intervals"]:
        out.append(
            f'<rect class="safe" x="{sx(a):.1f}" y="{PAD}" width="{max(sx(b) - sx(a), 1):.1f}"'
            f' height="{H - 2 * PAD}" fill="{SAFE_FILL}"/>'
        )
    for a, b in dep["slips_ns"]:
        x0, x1 = sx(a), max(sx(b), sx(a) + SLIP_MIN_PX)
        out.append(
            f'<rect class="slip" x="{x0:.1f}" y="{PAD}" width="{x1 - x0:.1f}" '
            f'height="{H - 2 * PAD}" fill="{SLIP}"/>'
        )
    ty = sy(dep["threshold"])
    out.append(
        f'<line x1="{PAD}" x2="{w - PAD}" y1="{ty:.1f}" y2="{ty:.1f}" stroke="#333" '
        'stroke-dasharray="4 3"/>'
        f'<text class="threshold" x="{PAD + 4}" y="{ty - 4:.1f}" fill="#333">'
        f"safe mode above p_slip {dep['threshold']:.2f}</text>"
    )
    pts = [
        f"{sx(a):.1f},{sy(p):.1f}" for a, p in zip(t, dep["timeline"]["p_slip"]) if p is not None
    ]
    if pts:
        out.append(
            f'<polyline fill="none" stroke="{LINE}" stroke-width="1.4" points="{" ".join(pts)}"/>'
        )
    for k in range(6):
        out.append(
            f'<text x="{PAD - 6}" y="{sy(k / 5) + 4:.1f}" text-anchor="end">{k / 5:.1f}</text>'
        )
    out += _time_ticks(t0, t1, sx)
    out.append(
        f'<text x="{w / 2}" y="{H - 8}" text-anchor="middle">s from the run\'s start</text>'
        '<text x="14" y="{0}" transform="rotate(-90 14 {0})" '
        'text-anchor="middle">p_slip</text>'.format(H / 2)
    )
    legend = [(LINE, "p_slip"), (SAFE_TEXT, "safe mode (shaded)"), (SLIP, "confirmed slip")]
    for n, (color, name) in enumerate(legend):
        out.append(
            f'<text x="{w - PAD}" y="{16 + 14 * n}" text-anchor="end" fill="{color}">'
            f"{escape(name)}</text>"
        )
    out.append("</svg>")
    return "".join(out)
