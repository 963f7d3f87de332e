"""Instantiation with the components' parameters, and the joint steady-state solve."""
from __future__ import annotations

from typing import Callable

import numpy as np

from harness.errors import UserError
from harness.fmu import Instance, UnknownVariableError
from harness.master.errors import MasterError
from harness.master.ports import Unit, prefixed
from harness.master.system import Options

#: max |residual| accepted by the steady-state initialization (residuals are p.u. quantities:
#: 1e-8 p.u. is far below anything a plot or a verdict can see)
STEADY_STATE_TOLERANCE = 1e-8


def start_time(o: Options) -> float:
    """Where the FMUs start: `settle_time` before `start` with initialization 'settle'."""
    return o.start - o.settle_time if o.initialization == "settle" else o.start


def instantiate(units: dict[str, Unit], o: Options) -> None:
    """Instantiate every unit, set up its experiment and set its parameters."""
    t0 = start_time(o)
    for unit in units.values():
        unit.instance = Instance(unit.archive, unit.name, isolated=unit.isolated,
                                 call_timeout=o.step_timeout)
        unit.instance.setup_experiment(t0, o.stop)
        for pname, value in unit.component.parameters.items():
            var = unit.archive.variables.get(pname)
            if var is None:
                raise UnknownVariableError(f"component {unit.name!r} ({unit.archive.label})",
                                           pname, [n for n, v in unit.archive.variables.items()
                                                   if v.causality == "parameter"], "parameter")
            if var.causality not in ("parameter", "input") or var.variability == "constant":
                raise UserError(f"component {unit.name!r}: {pname!r} is a {var.causality} "
                                f"{var.variability} variable; only parameters (and inputs) "
                                "can be set")
            unit.instance.set(var, value)


def solve_steady_state(units: dict[str, Unit], resolve: Callable[[], None]) -> dict[str, float]:
    """Solve every component's ``steady_state = (param, residual)`` jointly, the FMUs in
    initialization mode; `resolve()` resolves the communication point (loops iterated).
    The solution by ``instance.param`` name ({} when no component asks for one)."""
    from scipy.optimize import root

    unknowns, residuals, x0 = [], [], []
    for u in units.values():
        if u.component.steady_state is None:
            continue
        pname, rname = u.component.steady_state
        where = f"component {u.name!r}, steady_state"
        try:
            pvar = u.archive.variable(pname, causality=("parameter",), what="parameter")
            res = u.resolve(rname, ("output",), "output")
        except UserError as exc:
            raise prefixed(exc, where) from None
        if pvar.type != "Real" or pvar.variability not in ("fixed", "tunable"):
            raise UserError(f"{where}: {pname!r} must be a fixed or tunable Real parameter")
        unknowns.append((u, pvar))
        residuals.append((u, res))
        guess = u.component.parameters.get(pname, pvar.start)
        x0.append(float(guess if guess is not None else 0.0))
    if not unknowns:
        return {}

    def evaluate(x):
        for (u, pvar), xi in zip(unknowns, x):
            u.instance.set(pvar, float(xi))
        resolve()
        return np.array([u.instance.get([r.var])[0] * r.scale + r.offset for u, r in residuals])

    sol = root(evaluate, np.array(x0), method="hybr", options={"xtol": 1e-13})
    final = evaluate(sol.x)
    names = [f"{u.name}.{p.name}" for u, p in unknowns]
    if not np.all(np.isfinite(final)) or np.max(np.abs(final)) > STEADY_STATE_TOLERANCE:
        detail = ", ".join(f"{r.label} = {v:.3g}" for (_, r), v in zip(residuals, final))
        raise MasterError(
            f"steady-state initialization found no solution for {', '.join(names)} from the "
            f"initial guess {', '.join(f'{g:.6g}' for g in x0)}: residuals {detail} "
            f"(tolerance {STEADY_STATE_TOLERANCE:g}; solver: {sol.message.strip()}); there may "
            "be no equilibrium, or use initialization = 'settle'")
    return dict(zip(names, (float(v) for v in sol.x)))
