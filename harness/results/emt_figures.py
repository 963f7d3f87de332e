"""Figures of an EMT run: the three phases over the fault's inception and clearance, and the
one-cycle phasor envelopes over the run (matplotlib, Agg backend, as `figures.py`).

Per converter (`<name>_phases.png`): terminal voltage and output current, phases a, b, c, from
`ZOOM_BEFORE` cycles before inception (left) and clearance (right) to `ZOOM_AFTER` cycles after;
below, over the whole run, |u+| and |u-| of the terminal voltage and |i+|, |i-| of the current
(one-cycle estimates, `harness.powersystem.fundamental`: each describes the cycle ending at its
time stamp, so an event shows as a one-cycle ramp).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from harness.powersystem.signals import (EMT, converter_current, fundamental,  # noqa: E402
                                         terminal_voltage_at)

#: cycles of f_nom shown before and after an event in the zoomed panels
ZOOM_BEFORE = 2
ZOOM_AFTER = 4
#: points per envelope line at most (rows are strided beyond): a one-cycle estimate is a moving
#: mean over 20 ms, so 6000 points over a 1.2 s run (one per 0.2 ms) still draw a 100 Hz ripple
ENVELOPE_POINTS = 6000
PHASE_COLORS = {"a": "#1f77b4", "b": "#d62728", "c": "#2ca02c"}
FAULT_COLOR = "#f4cccc"


def _zoom(ax, t, phases, t_event: float, f_nom: float, label: str) -> None:
    period = 1.0 / f_nom
    m = (t >= t_event - ZOOM_BEFORE * period) & (t <= t_event + ZOOM_AFTER * period)
    for (p, y) in phases:
        ax.plot(t[m], y[m], lw=0.9, color=PHASE_COLORS[p], label=p)
    ax.axvline(t_event, color="k", lw=0.6, ls=":")
    ax.set_ylabel(label)
    ax.grid(True, lw=0.3)


def converter_phases_figure(df: pd.DataFrame, name: str, k: int, out: Path, title: str = "",
                            fault: tuple[float, float] | None = None,
                            f_nom: float = 50.0) -> Path | None:
    """The module doc's figure of the network's converter k (`name`); None without its
    three-phase terminal voltage."""
    t = df["time"].to_numpy(dtype=float)
    u_cols, i_cols = terminal_voltage_at(k, EMT), converter_current(name, EMT)
    if any(c not in df.columns for c in u_cols):
        return None
    u = [(p, df[c].to_numpy(dtype=float)) for p, c in zip("abc", u_cols)]
    i = ([(p, df[c].to_numpy(dtype=float)) for p, c in zip("abc", i_cols)]
         if all(c in df.columns for c in i_cols) else None)
    u_f = fundamental(df, u_cols, f_nom)
    i_f = None if i is None else fundamental(df, i_cols, f_nom)
    events = [] if fault is None else [(fault[0], "inception"), (fault[1], "clearance")]
    events = [(te, what) for te, what in events if t[0] <= te <= t[-1]]
    zoom_rows = (1 if i is None else 2) if events else 0
    rows = zoom_rows + (1 if i_f is None else 2)
    fig = plt.figure(figsize=(9, 2.0 * rows + 0.8))
    try:
        grid = fig.add_gridspec(rows, max(1, len(events)))
        for col, (te, what) in enumerate(events):
            ax = fig.add_subplot(grid[0, col])
            _zoom(ax, t, u, te, f_nom, "u (p.u. peak)")
            ax.set_title(f"{what}, t = {te:g} s", fontsize=9)
            if col == 0:
                ax.legend(loc="upper right", fontsize=7, ncol=3)
            if i is not None:
                ax_i = fig.add_subplot(grid[1, col], sharex=ax)
                _zoom(ax_i, t, i, te, f_nom, "i (p.u. peak)")
                ax_i.set_xlabel("time (s)")
            else:
                ax.set_xlabel("time (s)")
        env = [(u_f, "u", "terminal voltage (p.u.)")] + ([] if i_f is None else [(i_f, "i", "current (p.u.)")])
        first = None
        for row, (f, sym, label) in enumerate(env, start=zoom_rows):
            ax = fig.add_subplot(grid[row, :], sharex=first)
            first = first or ax
            if fault is not None:
                ax.axvspan(*fault, color=FAULT_COLOR, alpha=0.6, lw=0)
            every = max(1, -(-len(f.t) // ENVELOPE_POINTS))
            ax.plot(f.t[::every], np.abs(f.seq.pos[::every]), lw=1.0, label=f"|{sym}+|")
            ax.plot(f.t[::every], np.abs(f.seq.neg[::every]), lw=1.0, label=f"|{sym}-|")
            ax.set_ylabel(label)
            ax.grid(True, lw=0.3)
            ax.legend(loc="upper right", fontsize=8)
        first.figure.axes[-1].set_xlabel("time (s)")
        fig.suptitle(f"{title}: {name} (EMT)" if title else f"{name} (EMT)", fontsize=10)
        fig.tight_layout()
        fig.savefig(out, dpi=120)
    finally:
        plt.close(fig)
    return out
