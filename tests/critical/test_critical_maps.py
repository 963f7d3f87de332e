"""The found boundary on a grid map: one point per value of the other axis, at the critical
value, with its bracket; drawn on the cell index for an axis of categories."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from harness.campaign.maps import critical_line  # noqa: E402

X, Y = "grid.fault.residual", "grid.scr"


def table(across_values, criticals, status="found", converter="vsc1"):
    return pd.DataFrame({
        "search": "s", Y: across_values, "converter": converter, "parameter": X,
        "status": status, "critical": criticals,
        "critical_low": [c - 0.002 for c in criticals],
        "critical_high": [c + 0.002 for c in criticals]})


def drawn(ax):
    [line] = [ln for ln in ax.get_lines() if ln.get_marker() == "D"]
    return line.get_xdata(), line.get_ydata()


def test_numeric_axes_draw_at_the_values():
    fig, ax = plt.subplots()
    crit = table([2.0, 5.0, 10.0], [0.20, 0.15, 0.126])
    assert critical_line(ax, crit, "vsc1", X, Y, [0.05, 0.1, 0.2, 0.3], [2.0, 5.0, 10.0],
                         True, {})
    x, y = drawn(ax)
    assert np.allclose(x, [0.20, 0.15, 0.126]) and np.allclose(y, [2.0, 5.0, 10.0])
    plt.close(fig)


def test_categories_draw_on_the_cell_index():
    fig, ax = plt.subplots()
    crit = table(["srf"], [0.125]).rename(columns={Y: "converters.vsc1.sync_method"})
    assert critical_line(ax, crit, "vsc1", X, "converters.vsc1.sync_method",
                         [0.05, 0.1, 0.15], ["srf", "ffc"], False, {})
    x, y = drawn(ax)
    # 0.125 halfway between the cells of 0.1 (index 1) and 0.15 (index 2); row of "srf" = 0
    assert np.allclose(x, [1.5]) and np.allclose(y, [0.0])
    plt.close(fig)


def test_nothing_is_drawn_without_a_found_boundary_of_that_converter():
    fig, ax = plt.subplots()
    assert not critical_line(ax, table([2.0], [0.1], status="stable_at_both_bounds"), "vsc1",
                             X, Y, [0.05, 0.1], [2.0], True, {})
    assert not critical_line(ax, table([2.0], [0.1], converter="vsc2"), "vsc1", X, Y,
                             [0.05, 0.1], [2.0], True, {})
    assert not critical_line(ax, None, "vsc1", X, Y, [0.05], [2.0], True, {})
    plt.close(fig)
