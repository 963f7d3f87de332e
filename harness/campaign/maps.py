"""Stability maps of a campaign (`DIR/maps/`).

Grid maps: over two grid axes, one cell per case colored by the verdict during the fault and
after clearance, one figure per converter (and the worst over converters when there are
several) and per combination of the other grid axes. On top, the analytic eq. 12 existence
boundary: where max_k |a_k| = U_residual, computed from the scenario itself on a fine grid of
the two axes (numeric axes only; the cells where an equilibrium exists are dotted in any case).
Random maps: the probability of loss of synchronism (in any window) against a random parameter,
in bins of equal count, with the Wilson 95 % binomial confidence interval.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from harness.analysis.verdicts import (LOSS_OF_SYNCHRONISM, NUMERICALLY_UNSTABLE, VERDICTS,
                                       severity)

FAILED = "failed"
#: worst first: the order in which verdicts combine over converters and samples; a failed run
#: is worse than any verdict (`harness.analysis.verdicts.VERDICTS`, best first, is the list)
SEVERITY = (FAILED, *(v.name for v in reversed(VERDICTS)))
COLORS = {FAILED: "#424242", **{v.name: v.color for v in VERDICTS}}
#: points per axis of the fine grid the existence boundary is evaluated on
BOUNDARY_POINTS = 41
#: z for a two-sided 95 % interval
Z95 = 1.959964


def _rank(verdict) -> int:
    """Position in SEVERITY (0 = worst): anything that is not a verdict counts as failed."""
    if isinstance(verdict, str) and severity(verdict) < len(VERDICTS):
        return SEVERITY.index(verdict)
    return 0


def worst(verdicts) -> str:
    """The worst of `verdicts` (what is not a verdict counts as failed); failed for none."""
    present = [v if isinstance(v, str) else FAILED for v in verdicts]
    return SEVERITY[min(_rank(v) for v in present)] if present else FAILED


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n, clamped so that it contains the
    estimate k/n (in floating point the formula's lower end at k = 0 comes out a rounding error
    above 0, its upper end at k = n below 1) and lies in [0, 1]."""
    if n <= 0:
        return (0.0, 1.0)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half)))


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", str(text)).strip("_")


def _converters(df) -> list[str]:
    """The converters of a table, in order (a failed case's row has none: "" or, read back
    from CSV, NaN)."""
    return [c for c in dict.fromkeys(df["converter"]) if isinstance(c, str) and c]


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
               for v in values)


def _edges(values: list[float]) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def verdict_of(row, window: str) -> str | None:
    """The row's verdict in `window`; `failed` for a failed run, None when the run had no such
    window (it ended before the fault was cleared)."""
    if row["status"] != "ok":
        return FAILED
    v = row[f"{window}_verdict"]
    return v if isinstance(v, str) and v else None


def existence_boundary(scenario: str, x: str, y: str, xs, ys, fixed: dict):
    """(X, Y, margin) on a fine grid: U_residual - max_k |a_k| of the scenario's power system
    with the two axes (and the fixed other axes) set; None when it cannot be evaluated."""
    from harness.powersystem.operating import equilibrium_margin
    from harness.campaign.definition import scenario_case
    from harness.errors import UserError
    from harness.scenario.load import load
    from harness.scenario.powersystem import power_system

    try:
        base = load(scenario)
    except UserError:
        return None
    ex, ey = _edges(xs), _edges(ys)             # the whole drawn area, not only the cell centres
    gx = np.linspace(ex[0], ex[-1], BOUNDARY_POINTS)
    gy = np.linspace(ey[0], ey[-1], BOUNDARY_POINTS)
    margin = np.full((len(gy), len(gx)), np.nan)
    for j, yv in enumerate(gy):
        for i, xv in enumerate(gx):
            try:
                case = scenario_case(base, {**fixed, x: float(xv), y: float(yv)})
                power, _ = power_system(case.scenario.model)
            except UserError:
                continue
            if power.grid.fault is None:
                return None
            margin[j, i] = float(np.min(equilibrium_margin(power, "fault")))
    return gx, gy, margin


def critical_line(ax, critical, target, x, y, xs, ys, numeric, fixed: dict) -> bool:
    """The found boundary of the searches along `x` or `y` (one critical value per value of
    the other axis, its bracket as an error bar) over the cells; True when something was drawn.
    Non-numeric axes are drawn on their cell index (a value between two cells interpolated)."""
    if critical is None or critical.empty:
        return False
    drawn = False
    for along, across, along_vals, across_vals in ((x, y, xs, ys), (y, x, ys, xs)):
        sel = critical[(critical["parameter"] == along) & (critical["status"] == "found")
                       & (critical["converter"] == target)]
        if across not in sel:
            continue
        for p, v in fixed.items():
            if p in sel:
                sel = sel[sel[p] == v]
        pts = [(r[across], r["critical"], r["critical_low"], r["critical_high"])
               for _, r in sel.iterrows() if r[across] in list(across_vals)
               and all(math.isfinite(float(r[c])) for c in ("critical", "critical_low",
                                                             "critical_high"))]
        if not pts:
            continue
        pts.sort(key=lambda q: list(across_vals).index(q[0]))

        def pos(v, vals):
            if numeric:
                return float(v)
            if _numeric(vals):                   # cells at their index: interpolate between them
                return float(np.interp(v, np.asarray(vals, float), np.arange(len(vals))))
            return float(list(vals).index(v))
        a = [pos(q[1], along_vals) for q in pts]
        # a bracket drawn from the critical value outwards: never a negative bar
        err = [[max(0.0, a_i - pos(q[2], along_vals)) for a_i, q in zip(a, pts)],
               [max(0.0, pos(q[3], along_vals) - a_i) for a_i, q in zip(a, pts)]]
        c = [pos(q[0], across_vals) for q in pts]
        if along == x:
            ax.errorbar(a, c, xerr=err, color="#1565c0", marker="D", ms=5, lw=2, capsize=3)
        else:
            ax.errorbar(c, a, yerr=err, color="#1565c0", marker="D", ms=5, lw=2, capsize=3)
        drawn = True
    return drawn


def existence_steps(ax, scenario: str, x: str, y: str, xs, ys, fixed: dict) -> None:
    """With one numeric axis and one of categories (cells at their index): the eq. 12
    existence boundary along the numeric axis, as a segment across each category's row."""
    from harness.powersystem.operating import equilibrium_margin
    from harness.campaign.definition import scenario_case
    from harness.errors import UserError
    from harness.scenario.load import load
    from harness.scenario.powersystem import power_system

    if _numeric(xs) == _numeric(ys):
        return
    along, across, along_vals, across_vals = (x, y, xs, ys) if _numeric(xs) else (y, x, ys, xs)
    try:
        base = load(scenario)
    except UserError:
        return
    fine = np.linspace(min(along_vals), max(along_vals), BOUNDARY_POINTS)
    for k, cat in enumerate(across_vals):
        margin = []
        for v in fine:
            try:
                case = scenario_case(base, {**fixed, across: cat, along: float(v)})
                power, _ = power_system(case.scenario.model)
            except UserError:
                return
            if power.grid.fault is None:
                return
            margin.append(float(np.min(equilibrium_margin(power, "fault"))))
        m = np.asarray(margin)
        cross = np.nonzero(np.sign(m[1:]) != np.sign(m[:-1]))[0]
        for i in cross:
            at = fine[i] - m[i] * (fine[i + 1] - fine[i]) / (m[i + 1] - m[i])
            p = float(np.interp(at, np.asarray(along_vals, float), np.arange(len(along_vals))))
            seg = ([p, p], [k - 0.5, k + 0.5]) if along == x else ([k - 0.5, k + 0.5], [p, p])
            ax.plot(*seg, color="k", lw=2)


def grid_maps(df, definition: dict, folder: Path, critical=None) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    if len(definition.get("map") or []) < 2:
        return []
    x, y = definition["map"]
    others = [p for p in definition["grid"] if p not in (x, y)]
    labels = definition.get("labels", {})
    ok = df
    converters = _converters(ok)
    # a campaign where every case failed has no converter rows: its map is one of failed cells
    targets = converters + (["worst"] if len(converters) != 1 else [])
    xs = list(dict.fromkeys(ok[x].dropna()))
    ys = list(dict.fromkeys(ok[y].dropna()))
    numeric = _numeric(xs) and _numeric(ys)
    if numeric:
        xs, ys = sorted(xs), sorted(ys)
    combos = [()] if not others else list(dict.fromkeys(
        tuple(r) for r in ok[others].itertuples(index=False, name=None)))
    files = []
    for combo in combos:
        sel = ok
        for p, v in zip(others, combo):
            sel = sel[sel[p] == v]
        fixed = dict(zip(others, combo))
        boundary = (existence_boundary(definition["scenario"], x, y, xs, ys, fixed)
                    if numeric else None)
        for target in targets:
            fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), sharey=True, constrained_layout=True)
            for ax, window, title in zip(axes, ("fault", "post_fault"),
                                         ("during the fault", "after clearance")):
                _cells(ax, sel, target, window, x, y, xs, ys, numeric)
                found = critical_line(ax, critical, target, x, y, xs, ys, numeric, fixed)
                if boundary is None and not numeric:
                    existence_steps(ax, definition["scenario"], x, y, xs, ys, fixed)
                if boundary is not None:
                    gx, gy, m = boundary
                    if np.isfinite(m).any() and np.nanmin(m) < 0 < np.nanmax(m):
                        ax.contour(gx, gy, m, levels=[0.0], colors="k", linewidths=2)
                ax.set_title(title)
                ax.set_xlabel(x)
            axes[0].set_ylabel(y)
            fixed_text = ", ".join(f"{p} = {labels.get(p, {}).get(str(v), v)}"
                                   for p, v in fixed.items())
            who = "worst over converters" if target == "worst" else target
            fig.suptitle(f"{definition['name']}: {who}" + (f" ({fixed_text})" if fixed_text else ""))
            handles = [Patch(color=COLORS[v], label=v) for v in reversed(SEVERITY)]
            handles.append(plt.Line2D([], [], color="k", lw=2,
                                      label="eq. 12 existence boundary |a| = U_residual"))
            handles.append(plt.Line2D([], [], color="k", marker=".", ls="",
                                      label="equilibrium exists (cell)"))
            if found:
                handles.append(plt.Line2D([], [], color="#1565c0", marker="D", lw=2,
                                          label="critical value found by bisection (bracket)"))
            fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8)
            name = "__".join([_slug(target)] + [_slug(f"{p.rsplit('.', 1)[-1]}={v}")
                                                for p, v in fixed.items()]) + ".png"
            path = folder / name
            fig.savefig(path, dpi=110)
            plt.close(fig)
            files.append(path)
    return files


def _cells(ax, sel, target, window, x, y, xs, ys, numeric) -> None:
    from matplotlib.colors import ListedColormap

    grid = np.full((len(ys), len(xs)), np.nan)
    exists = np.zeros((len(ys), len(xs)), dtype=bool)
    for (xv, yv), cell in sel.groupby([x, y], sort=False):
        # a failed case has one row without a converter: it is failed for every converter
        rows = cell if target == "worst" else cell[cell["converter"].fillna("").isin([target, ""])]
        if rows.empty:
            continue
        if xv not in xs or yv not in ys:
            continue
        judged = [v for v in (verdict_of(r, window) for _, r in rows.iterrows()) if v is not None]
        if not judged:                       # no such window in these runs: left blank
            continue
        cell_verdict = worst(judged)
        i, j = xs.index(xv), ys.index(yv)
        grid[j, i] = SEVERITY[::-1].index(cell_verdict)   # several samples: the worst
        eq = rows["equilibrium_exists"]
        exists[j, i] = bool(eq.notna().all() and eq.astype(bool).all())
    cmap = ListedColormap([COLORS[v] for v in reversed(SEVERITY)])
    if numeric:
        ex, ey = _edges(xs), _edges(ys)
        ax.pcolormesh(ex, ey, np.ma.masked_invalid(grid), cmap=cmap, vmin=-0.5,
                      vmax=len(SEVERITY) - 0.5, edgecolors="white", linewidth=0.5)
        px, py = np.meshgrid(xs, ys)
        ax.set_xticks(xs)
        ax.set_xticklabels([f"{v:g}" for v in xs], rotation=90 if len(xs) > 8 else 0, fontsize=8)
        ax.set_yticks(ys)
        ax.set_yticklabels([f"{v:g}" for v in ys], fontsize=8)
    else:
        ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, vmin=-0.5, vmax=len(SEVERITY) - 0.5,
                  origin="lower", aspect="auto")
        px, py = np.meshgrid(range(len(xs)), range(len(ys)))
        ax.set_xticks(range(len(xs)))
        ax.set_xticklabels([str(v) for v in xs], fontsize=8)
        ax.set_yticks(range(len(ys)))
        ax.set_yticklabels([str(v) for v in ys], fontsize=8)
    ax.plot(px[exists], py[exists], "k.", ms=4)


def loss_bins(values, lost) -> list[tuple[float, int, int]]:
    """(centre, losses k, cases n) per bin of about equal count of the numeric `values`
    (NaN left out): up to 10 bins of at least 10 cases, quantile edges, so equal values
    share a bin and one value throughout gives one bin; no bin is empty."""
    values = np.asarray(values, dtype=float)
    lost = np.asarray(lost, dtype=bool)
    keep = np.isfinite(values)
    values, lost = values[keep], lost[keep]
    if not len(values):
        return []
    nbins = max(1, min(10, len(values) // 10))
    edges = np.unique(np.quantile(values, np.linspace(0, 1, nbins + 1)))
    if len(edges) < 2:                     # one value throughout
        return [(float(values[0]), int(lost.sum()), len(values))]
    idx = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, len(edges) - 2)
    out = []
    for b in range(len(edges) - 1):
        m = idx == b
        if m.any():
            out.append((float(values[m].mean()), int(lost[m].sum()), int(m.sum())))
    return out


def _error_bars(counts) -> tuple[list[float], list[list[float]]]:
    """Estimates k/n and their Wilson intervals as (lower, upper) distances, both >= 0."""
    probs, lo, hi = [], [], []
    for k, n in counts:
        p = k / n
        lo_b, hi_b = wilson(k, n)
        probs.append(p)
        lo.append(p - lo_b)
        hi.append(hi_b - p)
    return probs, [lo, hi]


def random_maps(df, definition: dict, folder: Path, skipped: list[str] | None = None) -> list[Path]:
    """P(loss of synchronism in any window) against the random parameter, per converter.

    Only runs with a verdict on synchronism count: failed runs and numerically unstable ones
    (their trajectories say nothing about it) are left out and counted in the title. A
    converter without any such run gets no figure, and the reason goes to `skipped`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    skipped = [] if skipped is None else skipped
    p = definition.get("map_random")
    if not p or p not in df or not definition.get("random"):
        return []
    files = []
    converters = _converters(df)
    if not converters:
        skipped.append(f"random map of {p}: no case ran ({df['case'].nunique()} failed)")
    for conv in converters:
        mine = df[df["converter"] == conv]
        unstable = ((mine["fault_verdict"] == NUMERICALLY_UNSTABLE)
                    | (mine["post_fault_verdict"] == NUMERICALLY_UNSTABLE))
        rows = mine[(mine["status"] == "ok") & ~unstable & mine[p].notna()]
        left_out = len(mine) - len(rows)
        if rows.empty:
            skipped.append(f"random map of {conv}: none of its {len(mine)} runs has a verdict on "
                           "synchronism (failed, numerically unstable or without a value of "
                           f"{p})")
            continue
        values = rows[p].to_numpy()
        lost = ((rows["fault_verdict"] == LOSS_OF_SYNCHRONISM)
                | (rows["post_fault_verdict"] == LOSS_OF_SYNCHRONISM)).to_numpy(dtype=bool)
        fig, ax = plt.subplots(figsize=(6.5, 4), constrained_layout=True)
        if _numeric(list(values)):
            bins = loss_bins(values, lost)
            probs, err = _error_bars([(k, n) for _, k, n in bins])
            ax.errorbar([c for c, _, _ in bins], probs, yerr=err, fmt="o-", capsize=3)
        else:
            cats = list(dict.fromkeys(values))
            counts = [(int(lost[values == c].sum()), int((values == c).sum())) for c in cats]
            probs, err = _error_bars(counts)
            ax.errorbar(range(len(cats)), probs, yerr=err, fmt="o", capsize=3)
            ax.set_xticks(range(len(cats)))
            ax.set_xticklabels([str(c) for c in cats])
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(p)
        ax.set_ylabel("P(loss of synchronism)")
        note = f"; {left_out} failed or numerically unstable left out" if left_out else ""
        ax.set_title(f"{definition['name']}: {conv}, {len(rows)} cases{note}, Wilson 95 % "
                     "interval", fontsize=9)
        path = folder / f"random_{_slug(conv)}__{_slug(p)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    return files


def draw_maps(df, definition: dict, folder: Path, critical=None,
              skipped: list[str] | None = None) -> list[Path]:
    """The grid and random maps; `critical` (the searches' table) adds the found boundaries to
    the grid maps' fault panels; why a map is not drawn goes to `skipped` (one line each)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    skipped = [] if skipped is None else skipped
    if df.empty:
        skipped.append("maps: no case has a record")
        return []
    files = (grid_maps(df, definition, folder, critical)
             if len(definition.get("grid", [])) >= 2 else [])
    return files + random_maps(df, definition, folder, skipped)
