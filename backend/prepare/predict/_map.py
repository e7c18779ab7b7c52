"""The slip-risk map as an SVG one can read: metres on both axes, a colour bar for the
mean p_slip per cell, the path walked, the confirmed slips, and where the predictor had the
robot in its safe gait. It scales to its box (a viewBox, no fixed width); its frame holds the
cells, the whole path and every slip, with the aspect of their extent (metres are square);
the colours are viridis (colour-blind safe, dark for low risk, yellow for high)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from prepare.predict._records import RiskGrid

LEFT, BOTTOM, TOP, RIGHT = 56, 44, 14, 150  # RIGHT: the colour bar and the whole legend
LONG_PX, SHORT_MIN_PX = 560, 160  # the map's longer side; the shorter one at least
LEGEND_PX = 330  # the colour bar and the legend's height
VIRIDIS = ((68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37))


def _colour(p: float) -> str:
    """Viridis at p in [0, 1]."""
    x = min(max(p, 0.0), 1.0) * (len(VIRIDIS) - 1)
    k = min(int(x), len(VIRIDIS) - 2)
    c = [round(a + (b - a) * (x - k)) for a, b in zip(VIRIDIS[k], VIRIDIS[k + 1])]
    return "#{:02x}{:02x}{:02x}".format(*c)


def _extent(grid: RiskGrid, path: dict | None) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1): the cells and the whole path (slips lie on it), a cell's margin."""
    cell, (x0, y0) = grid["cell_m"], grid["origin"]
    nx, ny = grid["shape"]
    xs, ys = [x0, x0 + nx * cell], [y0, y0 + ny * cell]
    if path and len(path.get("xy", [])):
        xy = np.asarray(path["xy"], float)
        xs += [float(xy[:, 0].min()) - cell, float(xy[:, 0].max()) + cell]
        ys += [float(xy[:, 1].min()) - cell, float(xy[:, 1].max()) + cell]
    return min(xs), max(xs), min(ys), max(ys)


def _ticks(lo: float, hi: float) -> list[float]:
    step = next(s for s in (0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500) if (hi - lo) / s <= 8)
    # + 0.0 turns a -0.0 tick into 0.0, which prints "0", not "-0"
    return [float(v) + 0.0 for v in np.arange(np.ceil(lo / step) * step, hi + 1e-9, step)]


def risk_svg(
    grid: RiskGrid,
    path: dict | None = None,
    slips_ns: Sequence[Sequence[int]] = (),
    safe: Sequence[Sequence[int]] = (),
) -> str:
    """The map of ``grid``; with the replay's ``path`` ({t_ns, xy}), its ``slips_ns``
    (onset, offset) as black dots and its ``safe`` intervals as pink stretches of the path
    (blue would vanish in viridis)."""
    cell, (gx, gy) = grid["cell_m"], grid["origin"]
    nx, ny = grid["shape"]
    x0, x1, y0, y1 = _extent(grid, path)
    scale = LONG_PX / max(x1 - x0, y1 - y0)
    half = SHORT_MIN_PX / scale / 2  # a long strip: its short side widened to this
    if (x1 - x0) * scale < SHORT_MIN_PX:
        x0, x1 = (x0 + x1) / 2 - half, (x0 + x1) / 2 + half
    # a map shorter than the colour bar's legend is widened to its height: the cells fill
    # the frame (a short map once sat in the top half of a frame the legend made tall)
    tall = max(SHORT_MIN_PX, LEGEND_PX) / scale / 2
    if (y1 - y0) * scale < LEGEND_PX:
        y0, y1 = (y0 + y1) / 2 - tall, (y0 + y1) / 2 + tall
    W = LEFT + (x1 - x0) * scale + RIGHT
    H = TOP + (y1 - y0) * scale + BOTTOM
    px = lambda x: LEFT + (x - x0) * scale
    py = lambda y: TOP + (y1 - y) * scale
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {W:.0f} {H:.0f}" '
        'font-family="sans-serif" font-size="12" role="img" '
        'aria-label="slip-risk map: mean p_slip per cell, the path, slips, safe-gait spells">',
        f'<rect width="{W:.0f}" height="{H:.0f}" fill="#fff"/>',
    ]
    for i in range(nx):
        for j in range(ny):
            p = grid["mean_p"][i][j]
            fill = "#e6e6e6" if p is None else _colour(p)
            out.append(
                f'<rect data-cell="{i},{j}" x="{px(gx + i * cell):.1f}" '
                f'y="{py(gy + (j + 1) * cell):.1f}" width="{cell * scale:.1f}" '
                f'height="{cell * scale:.1f}" fill="{fill}"/>'
            )
    out += _axes(x0, x1, y0, y1, px, py, H)
    if path and len(path.get("xy", [])) > 1:
        out += _path(path, slips_ns, safe, px, py)
    out += _colour_bar(W)
    out.append("</svg>")
    return "\n".join(out)


def _axes(x0, x1, y0, y1, px, py, H: float) -> list[str]:
    out = [
        f'<g stroke="#333" fill="none"><rect x="{px(x0):.1f}" y="{py(y1):.1f}" '
        f'width="{px(x1) - px(x0):.1f}" height="{py(y0) - py(y1):.1f}"/></g>'
    ]
    for v in _ticks(x0, x1):
        out.append(f'<text x="{px(v):.1f}" y="{py(y0) + 16:.1f}" text-anchor="middle">{v:g}</text>')
    for v in _ticks(y0, y1):
        out.append(f'<text x="{px(x0) - 6:.1f}" y="{py(v) + 4:.1f}" text-anchor="end">{v:g}</text>')
    out.append(
        f'<text data-axis="x" x="{(px(x0) + px(x1)) / 2:.1f}" y="{H - 8:.0f}" '
        'text-anchor="middle">x [m] (odometry frame)</text>'
    )
    out.append(
        f'<text data-axis="y" transform="translate(14 {(py(y0) + py(y1)) / 2:.1f}) '
        'rotate(-90)" text-anchor="middle">y [m]</text>'
    )
    return out


def _path(path, slips_ns, safe, px, py) -> list[str]:
    t = np.asarray(path["t_ns"], np.int64)
    xy = np.asarray(path["xy"], float)

    def line(sel: np.ndarray, colour: str, width: float, tag: str) -> str:
        pts = " ".join(f"{px(x):.1f},{py(y):.1f}" for x, y in xy[sel])
        return (
            f'<polyline data-{tag}="1" points="{pts}" fill="none" stroke="{colour}" '
            f'stroke-width="{width}" stroke-linejoin="round"/>'
        )

    every = np.ones(len(t), bool)  # a white halo under it: visible on dark and bright cells
    out = [line(every, "#fff", 3.4, "halo"), line(every, "#222", 1.4, "path")]
    for a, b in safe:
        sel = (t >= a) & (t <= b)
        if sel.sum() > 1:
            out.append(line(sel, "#e0457b", 4, "safe"))
    for onset, _ in slips_ns:
        x, y = np.interp(onset, t, xy[:, 0]), np.interp(onset, t, xy[:, 1])
        out.append(
            f'<circle data-slip="1" cx="{px(x):.1f}" cy="{py(y):.1f}" r="4" '
            'fill="#000" stroke="#fff"/>'
        )
    return out


def _colour_bar(W: float) -> list[str]:
    x, top, h = W - RIGHT + 22, TOP + 20, 200
    out = [f'<text x="{x - 4}" y="{top - 8}">p_slip</text>']
    for k in range(20):
        p = 1 - k / 20
        out.append(
            f'<rect data-bar="1" x="{x}" y="{top + k * h / 20:.1f}" width="16" '
            f'height="{h / 20 + 0.5:.1f}" fill="{_colour(p)}"/>'
        )
    for p in (0, 0.5, 1):
        out.append(f'<text x="{x + 20}" y="{top + (1 - p) * h + 4:.1f}">{p:g}</text>')
    legend = [
        ("#e6e6e6", "not visited", "rect"),
        ("#333", "path", "line"),
        ("#e0457b", "safe gait", "line"),
        ("#000", "slip", "dot"),
    ]
    for k, (colour, text, kind) in enumerate(legend):
        y = top + h + 24 + k * 18
        shape = (
            f'<circle cx="{x + 8}" cy="{y - 4}" r="4" fill="{colour}"/>'
            if kind == "dot"
            else f'<rect x="{x}" y="{y - 8}" width="16" height="{8 if kind == "rect" else 3}" '
            f'fill="{colour}"/>'
        )
        out.append(shape + f'<text x="{x + 20}" y="{y}">{text}</text>')
    return out
