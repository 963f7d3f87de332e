"""Figures of a run, in the style of the paper's Fig. 13-15 (matplotlib, Agg backend).

Per converter: terminal voltage |u|, q-axis voltage u_q (with the FFC estimate a_hat when the
converter reports it), PLL frequency, and the d/q currents; the fault window is shaded. An
overview puts all converters and the grid-connection voltage on one page: one line each for a
few converters, and for a plant (more than `OVERVIEW_LINES` converters) the min/median/max
envelope of |u|, u_q and f_pll with the worst few drawn, above a converter x time strip of the
frequency deviation. An EMT run's converters get their three phases over the fault's
inception and clearance and their sequence envelopes too (`emt_figures.py`). A sweep gets one overlay of u_q and f_pll of every run (the paper's
Fig. 15 method comparison).

Which converters get their own figure: `"all"`, `"none"`, or `"worst"` (default): the first
`WORST_FIGURES` of the ranking the caller passes (worst first; the analysis ranks them).
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from harness.powersystem.signals import domain_of, fundamental, gcp_voltage  # noqa: E402
from harness.results.emt_figures import converter_phases_figure  # noqa: E402

FAULT_COLOR = "#f4cccc"
#: converters up to which the overview draws one line each (with a legend)
OVERVIEW_LINES = 6
#: converters drawn over the envelope of a plant overview, and per-converter figures by default
WORST_FIGURES = 3
#: time columns of the strip at most (the rows are decimated by striding beyond)
STRIP_COLUMNS = 1500


def _shade(ax, fault: tuple[float, float] | None) -> None:
    if fault is not None:
        ax.axvspan(*fault, color=FAULT_COLOR, alpha=0.6, lw=0, label="_fault")


def _col(df: pd.DataFrame, name: str) -> np.ndarray | None:
    return df[name].to_numpy(dtype=float) if name in df.columns else None


def converter_figure(df: pd.DataFrame, name: str, out: Path, title: str = "",
                     fault: tuple[float, float] | None = None) -> Path | None:
    t = df["time"].to_numpy(dtype=float)
    u_mag = _col(df, f"{name}.u_mag")
    if u_mag is None:
        re, im = _col(df, f"{name}.u_re"), _col(df, f"{name}.u_im")
        u_mag = np.hypot(re, im) if re is not None and im is not None else None
    u_q, a_hat, ffc_on = (_col(df, f"{name}.{v}") for v in ("u_q", "a_hat", "ffc_on"))
    q_lines = [(u_q, "u_q")]
    if a_hat is not None and ffc_on is not None and u_q is not None and np.any(ffc_on != 0):
        # the FFC-PLL's feed-forward: what its PI regulator sees (paper Fig. 13(d))
        q_lines += [(u_q - a_hat * ffc_on, "u_q - a_hat (PLL input)"), (a_hat, "a_hat")]
    panels = [
        ("|u| (p.u.)", [(u_mag, "|u|")]),
        ("u_q (p.u.)", q_lines),
        ("f_pll (Hz)", [(_col(df, f"{name}.f_pll"), "f_pll")]),
        ("current (p.u.)", [(_col(df, f"{name}.i_d"), "i_d"), (_col(df, f"{name}.i_q"), "i_q")]),
    ]
    panels = [(label, [(y, n) for y, n in lines if y is not None]) for label, lines in panels]
    panels = [p for p in panels if p[1]]
    if not panels:
        return None
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(7, 1.9 * len(panels) + 0.6))
    try:
        axes = np.atleast_1d(axes)
        for ax, (label, lines) in zip(axes, panels):
            _shade(ax, fault)
            for y, n in lines:
                ax.plot(t, y, lw=1.0, label=n)
            ax.set_ylabel(label)
            ax.grid(True, lw=0.3)
            if len(lines) > 1:
                ax.legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("time (s)")
        fig.suptitle(f"{title}: {name}" if title else name, fontsize=10)
        fig.tight_layout()
        fig.savefig(out, dpi=120)
    finally:
        plt.close(fig)
    return out


def _gcp_magnitude(df: pd.DataFrame, f_nom: float) -> np.ndarray | None:
    """|u| at the grid-connection point: the phasor's magnitude, or an EMT run's |u+|."""
    u = fundamental(df, gcp_voltage(domain_of(df.columns)), f_nom)
    return None if u is None else np.abs(u.seq.pos)


def overview_figure(df: pd.DataFrame, converters: Sequence[str], out: Path, title: str = "",
                    fault: tuple[float, float] | None = None, f_nom: float = 50.0) -> Path:
    t = df["time"].to_numpy(dtype=float)
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6.3))
    try:
        for ax in axes:
            _shade(ax, fault)
            ax.grid(True, lw=0.3)
        gcp = _gcp_magnitude(df, f_nom)
        if gcp is not None:
            axes[0].plot(t, gcp, "k", lw=1.0, label="GCP")
        for name in converters:
            for ax, var in zip(axes, ("u_mag", "u_q", "f_pll")):
                y = _col(df, f"{name}.{var}")
                if y is not None:
                    ax.plot(t, y, lw=1.0, label=name)
        for ax, label in zip(axes, ("|u| (p.u.)", "u_q (p.u.)", "f_pll (Hz)")):
            ax.set_ylabel(label)
            if ax.lines:
                ax.legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("time (s)")
        fig.suptitle(title or "overview", fontsize=10)
        fig.tight_layout()
        fig.savefig(out, dpi=120)
    finally:
        plt.close(fig)
    return out


def _stack(df: pd.DataFrame, converters: Sequence[str], var: str) -> np.ndarray | None:
    cols = [f"{name}.{var}" for name in converters]
    have = [c for c in cols if c in df.columns]
    if not have:
        return None
    return df[have].to_numpy(dtype=float)


def plant_overview_figure(df: pd.DataFrame, converters: Sequence[str], out: Path, title: str = "",
                          fault: tuple[float, float] | None = None, highlight: Sequence[str] = (),
                          f_grid: float = 50.0, notes: Sequence[str] = (),
                          f_nom: float = 50.0) -> Path:
    """Envelopes of |u|, u_q and f_pll over all converters with `highlight` drawn, and a strip
    of f_pll - f_grid (rows: converters in network order); `notes` (the plant summary's counts
    per verdict, groups and equilibrium, as the analysis words them) under the title."""
    t = df["time"].to_numpy(dtype=float)
    highlight = [h for h in highlight if h in converters][:WORST_FIGURES]
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(9, 9.5), layout="constrained",
                             gridspec_kw={"height_ratios": [1, 1, 1, 1.3]})
    try:
        for ax, var, label in zip(axes[:3], ("u_mag", "u_q", "f_pll"),
                                  ("|u| (p.u.)", "u_q (p.u.)", "f_pll (Hz)")):
            _shade(ax, fault)
            ax.grid(True, lw=0.3)
            ax.set_ylabel(label)
            y = _stack(df, converters, var)
            if y is None:
                continue
            with warnings.catch_warnings():
                # a row where every converter is NaN (a diverged run) is a gap in the band
                warnings.simplefilter("ignore", RuntimeWarning)
                lo, mid, hi = np.nanmin(y, axis=1), np.nanmedian(y, axis=1), np.nanmax(y, axis=1)
            ax.fill_between(t, lo, hi, color="0.75", lw=0, label=f"min-max of {y.shape[1]}")
            ax.plot(t, mid, color="0.25", lw=1.0, label="median")
            for name in highlight:
                col = _col(df, f"{name}.{var}")
                if col is not None:
                    ax.plot(t, col, lw=0.9, label=name)
        gcp = _gcp_magnitude(df, f_nom)
        if gcp is not None:
            axes[0].plot(t, gcp, "k--", lw=0.8, label="GCP")
        handles, labels = axes[0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 6),
                       fontsize=8, frameon=False)
        strip = axes[3]
        f = _stack(df, converters, "f_pll")
        if f is not None:
            every = max(1, len(t) // STRIP_COLUMNS)
            dev = (f[::every] - f_grid).T
            lim = float(np.nanpercentile(np.abs(dev), 99)) or 1.0
            image = strip.imshow(dev, aspect="auto", interpolation="nearest", cmap="RdBu_r",
                                 vmin=-lim, vmax=lim, origin="upper",
                                 extent=(t[0], t[-1], dev.shape[0] + 0.5, 0.5))
            # beside the whole column, so that all four panels keep one width and one time axis
            fig.colorbar(image, ax=list(axes), label="f_pll - f_grid (Hz)", pad=0.01, shrink=0.27,
                         anchor=(0.0, 0.0), aspect=12)
            strip.set_ylabel("converter (network order)")
            if fault is not None:
                for x in fault:
                    strip.axvline(x, color="k", lw=0.6, ls=":")
        strip.set_xlabel("time (s)")
        fig.suptitle("\n".join([title or "overview", *notes]), fontsize=10 if not notes else 8)
        fig.align_ylabels(axes)
        fig.savefig(out, dpi=110)
    finally:
        plt.close(fig)
    return out


def sweep_figure(runs: Sequence[tuple[str, pd.DataFrame]], converter: str, out: Path,
                 title: str = "", fault: tuple[float, float] | None = None) -> Path:
    """u_q and f_pll of one converter in every run of a sweep, overlaid (Fig. 15 style)."""
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5.6))
    try:
        for ax in axes:
            _shade(ax, fault)
            ax.grid(True, lw=0.3)
        for label, df in runs:
            t = df["time"].to_numpy(dtype=float)
            for ax, var in zip(axes, ("u_q", "f_pll")):
                y = _col(df, f"{converter}.{var}")
                if y is not None:
                    ax.plot(t, y, lw=1.0, label=label)
        axes[0].set_ylabel("u_q (p.u.)")
        axes[1].set_ylabel("f_pll (Hz)")
        axes[1].set_xlabel("time (s)")
        fig.suptitle(title or f"{converter}: sweep", fontsize=10)
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
        fig.tight_layout(rect=(0, 0.04 + 0.035 * ((len(labels) + 2) // 3), 1, 1))
        fig.savefig(out, dpi=120)
    finally:
        plt.close(fig)
    return out


def figures(df: pd.DataFrame, converters: Sequence[str], folder: Path, title: str = "",
            fault: tuple[float, float] | None = None, which: str = "worst",
            ranking: Sequence[str] | None = None, f_grid: float = 50.0,
            notes: Sequence[str] = (), f_nom: float = 50.0) -> list[Path]:
    """Per-converter figures (`which`: "worst" = the first `WORST_FIGURES` of `ranking`, worst
    first; "all"; "none"), for an EMT run each with its `<name>_phases.png`
    (`emt_figures.py`), and `overview.png` (a plant's with the `notes` under its title).
    `converters` in network order."""
    folder.mkdir(parents=True, exist_ok=True)
    ranking = list(ranking) if ranking is not None else list(converters)
    if which == "all":
        chosen = set(converters)
    elif which == "worst":
        chosen = set(ranking[:WORST_FIGURES])
    else:
        chosen = set()
    written = []
    for k, name in enumerate(converters, start=1):
        if name in chosen:
            p = converter_figure(df, name, folder / f"{name}.png", title, fault)
            if p is not None:
                written.append(p)
            p = converter_phases_figure(df, name, k,
                                        folder / f"{name}_phases.png", title, fault, f_nom)
            if p is not None:
                written.append(p)
    if len(converters) > OVERVIEW_LINES:
        written.append(plant_overview_figure(df, converters, folder / "overview.png", title,
                                             fault, ranking, f_grid, notes, f_nom))
    else:
        written.append(overview_figure(df, converters, folder / "overview.png", title, fault,
                                       f_nom))
    return written
