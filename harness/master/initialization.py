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
#: up to this many unknowns the solve is a dense Newton iteration (`_newton`: a finite-difference
#: Jacobian of n evaluations each, cheap for the paper's one- and two-converter cases), scipy's
#: `hybr` where it fails; above it Newton-Krylov, whose Jacobian-vector products cost one
#: evaluation each, so a plant of N converters costs O(N) per evaluation times a count that does
#: not grow with N (each u_q depends mainly on its own delta0: the Jacobian is the identity up to
#: a scale plus coupling through the shared impedances, and the Krylov solves converge in a few
#: iterations) instead of O(N^2) per Jacobian
DENSE_LIMIT = 8


def start_time(o: Options) -> float:
    """Where the FMUs start: `settle_time` before `start` with initialization 'settle'."""
    return o.start - o.settle_time if o.initialization == "settle" else o.start


def instantiate(units: dict[str, Unit], o: Options,
                host_groups: dict[str, str] | None = None) -> None:
    """Instantiate every unit, set up its experiment and set its parameters; `host_groups`:
    the isolated units that share a host with other binaries' (`harness.master.hosting`)."""
    t0 = start_time(o)
    host_groups = host_groups or {}
    for unit in units.values():
        unit.instance = Instance(unit.archive, unit.name, isolated=unit.isolated,
                                 call_timeout=o.step_timeout, own_host=o.host_per_instance,
                                 host_group=host_groups.get(unit.name))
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

    x, message = _solve(evaluate, np.array(x0))
    final = evaluate(x)
    names = [f"{u.name}.{p.name}" for u, p in unknowns]
    if not np.all(np.isfinite(final)) or np.max(np.abs(final)) > STEADY_STATE_TOLERANCE:
        detail = ", ".join(f"{r.label} = {v:.3g}" for (_, r), v in zip(residuals, final))
        raise MasterError(
            f"steady-state initialization found no solution for {', '.join(names)} from the "
            f"initial guess {', '.join(f'{g:.6g}' for g in x0)}: residuals {detail} "
            f"(tolerance {STEADY_STATE_TOLERANCE:g}; solver: {message}); there may "
            "be no equilibrium, or use initialization = 'settle'")
    return dict(zip(names, (float(v) for v in x)))


def _solve(evaluate: Callable[[np.ndarray], np.ndarray], x0: np.ndarray) -> tuple[np.ndarray, str]:
    """(x, solver message) with evaluate(x) ~ 0: dense Newton for a few unknowns, scipy's
    `hybr` from the same guess where Newton fails, else Newton-Krylov (see DENSE_LIMIT)."""
    if len(x0) <= DENSE_LIMIT:
        x, message = _newton(evaluate, x0)
        if x is not None:
            return x, message
        x, hybr_message = _hybr(evaluate, x0)
        return x, f"{message}; then scipy hybr: {hybr_message}"
    return _newton_krylov(evaluate, x0)


#: Newton stops once max|residual| is below this (a hundredth of the check after the solve) ...
NEWTON_RESIDUAL = STEADY_STATE_TOLERANCE / 100
#: ... and the next Newton step, the distance to the root to first order, is below this times
#: max(1, max|x|): the relative step at which `hybr` stops (its xtol), so both agree to ~1e-13
NEWTON_STEP = 1e-13
NEWTON_ITERATIONS = 50
#: step halvings of the line search: 2^-30 ~ 1e-9 of the Newton step
NEWTON_HALVINGS = 30


def _newton(evaluate: Callable[[np.ndarray], np.ndarray],
            x0: np.ndarray) -> tuple[np.ndarray | None, str]:
    """Damped Newton in numpy: (x, message), x None where it fails (singular Jacobian, no
    decrease along the step, no convergence), for `hybr` to try.

    Not scipy's `root`: the first ``import scipy.optimize`` alone takes ~0.25 s, more than the
    rest of `cosim run`'s run of the paper's two-converter Case B (~0.15 s), whose front end's
    guess (the network algebra's steady-state angles) is a root already to round-off: one
    Jacobian settles it (n + 1 evaluations).
    Forward-difference Jacobian (n evaluations), a backtracking line search on max|F|.
    """
    x = np.array(x0, dtype=float)
    f = evaluate(x)
    evaluations = 1
    for iteration in range(NEWTON_ITERATIONS):
        if not np.all(np.isfinite(f)):
            return None, f"Newton: residual not finite at x = {x.tolist()}"
        norm = np.max(np.abs(f))
        jacobian = np.empty((len(x), len(x)))
        for i, h in enumerate(np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x))):
            xh = x.copy()
            xh[i] += h
            jacobian[:, i] = (evaluate(xh) - f) / (xh[i] - x[i])
        evaluations += len(x)
        try:
            step = np.linalg.solve(jacobian, -f)
        except np.linalg.LinAlgError:
            step = np.array([np.nan])
        if not np.all(np.isfinite(step)):
            return None, f"Newton: singular Jacobian at x = {x.tolist()}"
        tiny = np.max(np.abs(step)) <= NEWTON_STEP * max(1.0, np.max(np.abs(x)))
        if norm <= NEWTON_RESIDUAL and tiny:
            return x, f"Newton converged: {iteration} steps, {evaluations} evaluations"
        for _ in range(NEWTON_HALVINGS + 1):
            trial = x + step
            f_trial = evaluate(trial)
            evaluations += 1
            if np.all(np.isfinite(f_trial)) and np.max(np.abs(f_trial)) < norm:
                break
            step = step / 2
        else:
            if norm <= NEWTON_RESIDUAL:       # at the residual's round-off floor: done
                return x, f"Newton converged: {iteration} steps, {evaluations} evaluations"
            return None, (f"Newton: no decrease of max|residual| = {norm:.3g} along the step "
                          f"({NEWTON_HALVINGS} halvings)")
        x, f = trial, f_trial
    return None, f"Newton did not converge in {NEWTON_ITERATIONS} iterations"


def _hybr(evaluate: Callable[[np.ndarray], np.ndarray], x0: np.ndarray) -> tuple[np.ndarray, str]:
    from scipy.optimize import root

    sol = root(evaluate, x0, method="hybr", options={"xtol": 1e-13})
    return sol.x, sol.message.strip()


def _newton_krylov(evaluate: Callable[[np.ndarray], np.ndarray],
                   x0: np.ndarray) -> tuple[np.ndarray, str]:
    from scipy.optimize import NoConvergence, newton_krylov

    try:
        # a tenth of the acceptance tolerance, so that the check after the solve passes
        # scipy's convergence test divides norms by its infinite default x_rtol; an infinite
        # trial step makes that 0/0-like and warns. The residual check after the solve decides.
        with np.errstate(invalid="ignore"):
            x = newton_krylov(evaluate, x0, f_tol=STEADY_STATE_TOLERANCE / 10, method="lgmres",
                              maxiter=50)
        return np.asarray(x, dtype=float), "Newton-Krylov converged"
    except NoConvergence as exc:
        return np.asarray(exc.args[0], dtype=float), "Newton-Krylov did not converge in 50 iterations"
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        return x0, f"Newton-Krylov failed: {exc}"
