"""Co-simulation against the monolithic reference: trajectory errors on a common time grid.

A results folder names its scenario file; turning that into a power system is the front end's
work, so the functions here take it as `power_of(path) -> PowerSystem` (the application layer
passes `harness.scenario.powersystem.power_system_of`; `cosim compare` is `harness.app.compare`).
"""
from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from harness.errors import UserError
from harness.powersystem import PowerSystem
from harness.results.summary import SUMMARY, read_summary
from harness.results.writer import CSV

#: compared variables; angles are compared modulo 2 pi
ANGLES = ("delta",)


class CompareError(UserError):
    """Two result tables cannot be compared."""


#: a scenario file's power system
PowerOf = Callable[[Path], PowerSystem]


#: s, times closer than this are the same instant
TIME_TOL = 1e-9


def _on_grid(df: pd.DataFrame, column: str, t: np.ndarray) -> np.ndarray:
    """Values at times t: the rows at those instants when the table has them (no interpolation
    across an event's jump), else linear interpolation."""
    td = df["time"].to_numpy(dtype=float)
    v = df[column].to_numpy(dtype=float)
    i = np.clip(np.searchsorted(td, t - TIME_TOL), 0, len(td) - 1)
    exact = np.abs(td[i] - t) <= TIME_TOL
    return np.where(exact, v[i], np.interp(t, td, v))


def trajectory_errors(run: pd.DataFrame, ref: pd.DataFrame, converters: Sequence[str],
                      variables: Sequence[str] = ("f_pll", "delta"),
                      t_from: float | None = None, t_to: float | None = None) -> pd.DataFrame:
    """Max and RMS |run - ref| per converter and variable over the run (rows: `name.var`).

    Both tables are compared at the instants they both have rows for inside the common time
    span (at the reference's rows, interpolating the run, when they share fewer than two);
    angles as the wrapped difference.
    """
    for name, df in (("run", run), ("reference", ref)):
        if "time" not in df.columns:
            raise CompareError(f"{name} results have no 'time' column")
    t = ref["time"].to_numpy(dtype=float)
    lo = max(t[0], float(run["time"].iloc[0]), -math.inf if t_from is None else t_from)
    hi = min(t[-1], float(run["time"].iloc[-1]), math.inf if t_to is None else t_to)
    t = t[(t >= lo - 1e-12) & (t <= hi + 1e-12)]
    tr = run["time"].to_numpy(dtype=float)
    j = np.clip(np.searchsorted(tr, t - TIME_TOL), 0, len(tr) - 1)
    shared = t[np.abs(tr[j] - t) <= TIME_TOL]
    if len(shared) >= 2:
        t = shared
    if len(t) < 2:
        raise CompareError(f"the run and the reference share no time span ({lo:g} .. {hi:g} s)")
    rows = []
    for conv in converters:
        for var in variables:
            col = f"{conv}.{var}"
            missing = [n for n, df in (("run", run), ("reference", ref)) if col not in df.columns]
            if missing:
                raise CompareError(f"column {col!r} missing from the {' and '.join(missing)} results")
            diff = _on_grid(run, col, t) - _on_grid(ref, col, t)
            if var in ANGLES:
                diff = np.remainder(diff + math.pi, 2 * math.pi) - math.pi
            err = np.abs(diff)
            i = int(np.argmax(err))
            rows.append({"variable": col, "max_abs": float(err[i]), "t_max": float(t[i]),
                         "rms": float(np.sqrt(np.mean(err**2)))})
    return pd.DataFrame(rows).set_index("variable")


def convergence_orders(errors: Sequence[float], steps: Sequence[float]) -> list[float]:
    """Observed orders log(e_i / e_{i+1}) / log(h_i / h_{i+1}) between successive steps."""
    out = []
    for (e0, h0), (e1, h1) in zip(zip(errors, steps), zip(errors[1:], steps[1:])):
        out.append(math.log(e0 / e1) / math.log(h0 / h1) if e0 > 0 and e1 > 0 else math.nan)
    return out


def _summary(folder: Path) -> dict:
    s = read_summary(folder)
    if not s:
        raise CompareError(f"{folder}: no {SUMMARY} (expected a folder written by `cosim run`)")
    return s


def reference_for(folder: Path, power_of: PowerOf, scenario: Path | None = None,
                  output_interval: float | None = None, hold: float | None = None):
    """The monolithic reference of a run: the scenario's power system (`power_of(scenario)`)
    with the converter parameters the run's FMUs were given (`summary.json` instances), over the
    run's time span (`hold`: emulate a co-simulation with that step instead, see
    `ReferenceModel.run`). Returns (reference DataFrame, converter names)."""
    from harness.analysis.reference import VSCParameters, simulate

    s = _summary(Path(folder))
    scenario = Path(scenario or s.get("scenario") or "")
    if not scenario.is_file():
        raise CompareError(f"{folder}: scenario {str(scenario)!r} not found; pass it explicitly")
    power = power_of(scenario)
    known = {f.name for f in fields(VSCParameters)}
    names = [c.name for c in power.converters]
    instances = s.get("instances") or {}
    params = {n: {k: v for k, v in (instances.get(n) or {}).get("parameters", {}).items() if k in known}
              for n in names}
    opts = s.get("options") or {}
    interval = output_interval or opts.get("output_interval") or None
    ref = simulate(power, float(opts.get("stop", 1.0)), float(opts.get("start", 0.0)),
                   output_interval=interval, parameters=params, hold=hold)
    return ref, names


def error_table(folders: Sequence[Path], power_of: PowerOf, scenario: Path | None = None,
                variables: Sequence[str] = ("f_pll", "delta")) -> pd.DataFrame:
    """Errors of each run against its reference, one row per (step, variable), with the observed
    order between successive steps (runs sorted by decreasing communication step)."""
    cache: dict[str, tuple[pd.DataFrame, list[str]]] = {}
    rows = []
    for folder in folders:
        folder = Path(folder)
        s = _summary(folder)
        key = json.dumps({"scenario": str(scenario or s.get("scenario")),
                          "instances": s.get("instances"), "stop": (s.get("options") or {}).get("stop")},
                         sort_keys=True, default=str)
        if key not in cache:
            cache[key] = reference_for(folder, power_of, scenario)
        ref, names = cache[key]
        run = pd.read_csv(folder / CSV)
        err = trajectory_errors(run, ref, names, variables)
        step = float((s.get("options") or {}).get("step", math.nan))
        for var, e in err.iterrows():
            rows.append({"step_us": step * 1e6, "variable": var, **e.to_dict()})
    table = pd.DataFrame(rows).sort_values(["variable", "step_us"], ascending=[True, False])
    orders = []
    for _, g in table.groupby("variable", sort=False):
        orders += [math.nan] + convergence_orders(g["max_abs"].tolist(), g["step_us"].tolist())
    table["order"] = orders
    return table.reset_index(drop=True)
