"""The slip-risk map as SVG: cells coloured by p_slip at their place in metres, axes, a colour
bar, and the replay's path, slips and safe-gait spells drawn where the robot was."""

from __future__ import annotations

import re

from prepare.predict import risk_svg

GRID = {
    "cell_m": 0.5,
    "origin": [-1.0, 2.0],
    "shape": [4, 2],
    "mean_p": [[0.0, None], [0.2, 0.4], [0.6, 0.8], [1.0, None]],
    "samples": [[3, 0], [3, 3], [3, 3], [3, 0]],
    "slips": [[0, 0], [0, 0], [1, 0], [0, 0]],
}
PATH = {"t_ns": [0, 10, 20, 30], "xy": [[-0.9, 2.1], [-0.2, 2.3], [0.4, 2.6], [0.9, 2.9]]}


def test_the_map_draws_every_cell_axes_bar_path_slips_and_safe_spells():
    svg = risk_svg(GRID, PATH, slips_ns=[[15, 16]], safe=[[10, 30]])
    assert svg.startswith("<svg") and 'viewBox="0 0 ' in svg and "width=" not in svg.split(">")[0]
    assert len(re.findall(r"data-cell=", svg)) == 8
    assert svg.count('fill="#e6e6e6"') >= 2  # never visited, grey (and its legend)
    assert "x [m]" in svg and "y [m]" in svg and svg.count("data-bar=") == 20
    assert svg.count("data-path=") == 1 and svg.count("data-safe=") == 1
    assert svg.count("data-slip=") == 1


def test_a_site_map_has_no_path():
    svg = risk_svg(GRID)
    assert "data-path=" not in svg and "data-slip=" not in svg and "x [m]" in svg


def _frame(svg: str) -> tuple[float, float, float, float]:
    """The map's frame (x, y, width, height) and the viewBox's size."""
    x, y, w, h = (
        float(v)
        for v in re.search(
            r'<g stroke="#333" fill="none"><rect x="([\d.]+)" y="([\d.]+)" width="([\d.]+)" '
            r'height="([\d.]+)"',
            svg,
        ).groups()
    )
    return x, y, w, h


def test_the_frame_holds_the_whole_path_and_every_slip_with_the_extents_aspect():
    # a path that starts and ends outside the cells (the history fills before p_slip exists)
    path = {"t_ns": [0, 10, 20, 30], "xy": [[-3.0, 1.0], [-0.2, 2.3], [0.4, 2.6], [4.0, 3.5]]}
    svg = risk_svg(GRID, path, slips_ns=[[0, 1], [30, 31]], safe=[[0, 30]])
    x, y, w, h = _frame(svg)
    pts = [
        tuple(map(float, p.split(",")))
        for p in re.search(r'data-path="1" points="([^"]+)"', svg).group(1).split()
    ]
    dots = [
        tuple(map(float, d)) for d in re.findall(r'data-slip="1" cx="([\d.]+)" cy="([\d.]+)"', svg)
    ]
    assert len(dots) == 2
    for px, py in pts + dots:
        assert x <= px <= x + w and y <= py <= y + h, (px, py, (x, y, w, h))
    # metres are square: the frame's aspect is the extent's (7 m + margins by 2.5 m + margins,
    # widened to the legend's 330 px at 560 px for the 8 m side)
    assert abs(w / h - (7.0 + 1.0) / max(2.5 + 1.0, 330 / (560 / 8.0))) < 0.05, (w, h)


def test_the_map_fills_its_frame_and_no_tick_reads_minus_zero():
    """A map shorter than the legend once sat in the top half of a frame the legend made
    tall, and an axis printed "-0"."""
    from prepare.predict._map import BOTTOM, TOP

    path = {"t_ns": [0, 10], "xy": [[-0.9, -0.4], [0.9, 0.3]]}  # a short strip about y = 0
    grid = {**GRID, "origin": [-1.0, -0.5]}
    svg = risk_svg(grid, path)
    _x, _y, _w, h = _frame(svg)
    height = float(re.search(r'viewBox="0 0 [\d.]+ ([\d.]+)"', svg).group(1))
    assert abs(h - (height - TOP - BOTTOM)) < 1.5, (h, height)  # the frame's full height
    labels = re.findall(r'text-anchor="(?:middle|end)">(-?[\d.]+)</text>', svg)
    assert "0" in labels and "-0" not in labels, labels
    from prepare.predict._map import _ticks

    assert f"{_ticks(-0.3, 2.0)[0]:g}" == "0"  # np.ceil(-0.6) is -0.0


def test_the_legend_fits_and_the_scale_is_viridis():
    svg = risk_svg(GRID, PATH)
    width = float(re.search(r'viewBox="0 0 ([\d.]+) ', svg).group(1))
    for text in ("not visited", "safe gait", "path", "slip", "p_slip"):
        x = float(re.search(rf'<text x="([\d.]+)" y="[\d.]+">{text}</text>', svg).group(1))
        assert x + 7.5 * len(text) <= width, (text, x, width)  # 12 px sans: < 7.5 px a glyph
    bar = re.findall(r'data-bar="1"[^>]*fill="(#[0-9a-f]{6})"', svg)
    from prepare.predict._map import _colour

    assert (_colour(0.0), _colour(1.0)) == ("#440154", "#fde725")  # viridis' ends
    assert bar[0] == _colour(1.0) and len(set(bar)) == 20
    for colour in bar:  # no red-green scale: green never above red
        r, g = int(colour[1:3], 16), int(colour[3:5], 16)
        assert not (r > 200 and g < 100), colour
