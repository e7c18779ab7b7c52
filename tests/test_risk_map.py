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
