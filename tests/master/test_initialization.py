"""Initialization: steady state solved through the FMUs in initialization mode, settling run, none."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.master.engine import Master, MasterError
from harness.master.system import Component, Connection, Options, System

U = 0.6


def angle_system(fmu, init, guess=None, u=U, settle_time=0.0):
    params = {} if guess is None else {"delta0": guess}
    comps = (Component("src", fmu("Gain"), {"a": 0.0, "w": u}),
             Component("pll", fmu("Angle"), params, steady_state=("delta0", "uq")))
    return System(comps, (Connection("src.y", "pll.u"),), options=Options(
        stop=0.2, step=0.01, initialization=init, settle_time=settle_time,
        outputs=("pll.x", "pll.uq")))


def test_steady_state_solves_the_residual_through_the_fmus(fmu, recorder):
    master = Master(angle_system(fmu, "steady-state"))
    master.run(recorder)
    # uq = u - sin(delta0) = 0 by hand: delta0 = asin(u); the solver stops at |uq| <= 1e-8
    assert master.steady_state["pll.delta0"] == pytest.approx(math.asin(U), abs=1e-8)
    assert np.max(np.abs(recorder.column("pll.uq"))) < 1e-8
    np.testing.assert_allclose(recorder.column("pll.x"), math.asin(U), rtol=0, atol=1e-8)


def test_steady_state_starts_from_the_given_guess(fmu, recorder):
    master = Master(angle_system(fmu, "steady-state", guess=2.5))
    master.run(recorder)
    # the other root of sin(delta0) = u, next to the guess
    assert master.steady_state["pll.delta0"] == pytest.approx(math.pi - math.asin(U), abs=1e-8)


def test_steady_state_without_solution_is_reported(fmu, recorder):
    with pytest.raises(MasterError, match=r"steady-state initialization found no solution for "
                                          r"pll.delta0 .*residuals pll.uq = "):
        Master(angle_system(fmu, "steady-state", u=1.5)).run(recorder)   # sin(x) = 1.5: none
    assert not recorder.opened


def test_none_starts_from_the_fmu_start_values(fmu, recorder):
    Master(angle_system(fmu, "none")).run(recorder)
    assert recorder.column("pll.x")[0] == 0.0
    assert recorder.column("pll.uq")[0] == pytest.approx(U, abs=1e-15)


def test_settle_runs_before_the_start(fmu, recorder):
    Master(angle_system(fmu, "settle", settle_time=1.0)).run(recorder)
    assert recorder.times[0] == 0.0
    # dx/dt = 20*(u - sin x) linearized: rate 20*cos(asin 0.6) = 16 1/s; after 1 s the
    # remaining error is ~asin(0.6)*exp(-16) ~ 7e-8
    assert abs(recorder.column("pll.uq")[0]) < 1e-6


# ---------------------------------------------------------------------------------------------
# the dense solve (up to DENSE_LIMIT unknowns): Newton in numpy, scipy's hybr where it fails

ROOT = Path(__file__).parents[2]
PAPER_CASES = {"case_a_ffc": ("vsc1",), "case_b_ffc": ("vsc1", "vsc2")}


def paper_case(name, initial_angles=True):
    from harness.scenario.load import load
    from harness.scenario.powersystem import compile_scenario

    return compile_scenario(load(ROOT / "scenarios" / f"{name}.toml"),
                            initial_angles=initial_angles).system


def test_small_steady_state_does_not_import_scipy():
    import json
    import os
    import subprocess
    import sys

    script = (
        "import json, sys\n"
        "from harness.master.engine import Master\n"
        "from harness.scenario.load import load\n"
        "from harness.scenario.powersystem import compile_scenario\n"
        "master = Master(compile_scenario(load('scenarios/case_b_ffc.toml')).system)\n"
        "try:\n"
        "    master.initialize()\n"
        "    solved = sorted(master.steady_state)\n"
        "finally:\n"
        "    master.close()\n"
        "print(json.dumps({'solved': solved, 'scipy': sorted(m for m in sys.modules\n"
        "                                                    if m.split('.')[0] == 'scipy')}))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=120, check=True).stdout
    report = json.loads(out.strip().splitlines()[-1])
    assert report["solved"] == ["vsc1.delta0", "vsc2.delta0"]
    assert report["scipy"] == []


@pytest.mark.parametrize("initial_angles", [True, False], ids=["front-end-guess", "zero-guess"])
@pytest.mark.parametrize("case", sorted(PAPER_CASES))
def test_newton_agrees_with_hybr_on_the_paper_cases(case, initial_angles, monkeypatch):
    from harness.master import initialization

    found = {}

    def both(evaluate, x0):
        counted = []

        def counting(x):
            counted.append(1)
            return evaluate(x)

        found["newton"], found["newton_message"] = initialization._newton(counting, x0)
        found["newton_evaluations"] = len(counted)
        found["hybr"], _ = initialization._hybr(evaluate, x0)
        found["residual"] = evaluate(found["newton"]) if found["newton"] is not None else None
        return found["newton"], found["newton_message"]

    monkeypatch.setattr(initialization, "_solve", both)
    master = Master(paper_case(case, initial_angles))
    try:
        master.initialize()
    finally:
        master.close()
    n = len(PAPER_CASES[case])
    assert found["newton"] is not None, found["newton_message"]
    # hybr stops at a relative step of 1e-13 (xtol), Newton once its next step is below 1e-13
    # relative: both are within ~1e-13 rad of the root, angles of order 0.4 rad
    np.testing.assert_allclose(found["newton"], found["hybr"], rtol=0, atol=1e-12)
    # Newton's own stop is a hundredth of the tolerance the check after the solve applies
    assert np.max(np.abs(found["residual"])) <= initialization.STEADY_STATE_TOLERANCE / 100
    if initial_angles:
        # the front end's angles solve the network algebra the FMUs implement: at most one
        # Newton step (a Jacobian of n evaluations, one trial, the Jacobian that stops it)
        assert found["newton_evaluations"] <= 2 * (n + 1) + 1, found["newton_message"]


def singular_at_origin(x):
    """x + 2y = 5, xy = 2: roots (1, 2) and (4, 1/2) by hand (y = 2 or 1/2); the Jacobian
    [[1, 2], [y, x]] is singular at the origin, exactly so in forward differences (xy is 0
    along both axes)."""
    return np.array([x[0] + 2 * x[1] - 5, x[0] * x[1] - 2])


def test_newton_failing_falls_back_to_hybr():
    from harness.master import initialization

    x0 = np.zeros(2)
    x, message = initialization._newton(singular_at_origin, x0)
    assert x is None and "singular Jacobian" in message
    x, message = initialization._solve(singular_at_origin, x0)
    assert "then scipy hybr: The solution converged" in message
    roots = np.array([[1.0, 2.0], [4.0, 0.5]])
    assert np.min(np.max(np.abs(roots - x), axis=1)) < 1e-12, x
    assert np.max(np.abs(singular_at_origin(x))) <= initialization.STEADY_STATE_TOLERANCE


def test_both_solvers_failing_is_reported(fmu, recorder):
    # sin(delta0) = 1.5 has no solution: Newton stalls at the minimum |uq| = 0.5, so does hybr
    with pytest.raises(MasterError, match=r"found no solution for pll.delta0 from the initial "
                                          r"guess 0: residuals pll.uq = .*solver: Newton: .*"
                                          r"; then scipy hybr: \w+"):
        Master(angle_system(fmu, "steady-state", u=1.5)).run(recorder)
    assert not recorder.opened


# ---------------------------------------------------------------------------------------------
# a 50-converter plant: the scalable (Newton-Krylov) solve against an independent reference

FEEDERS, PER = 5, 10


def plant(tmp_path_factory):
    """Collector bus behind a substation transformer, 5 feeders of 10 converters, one per bus."""
    from harness.export.pipeline import export
    from harness.scenario.network_fmu import MODEL, overrides, topology

    n = FEEDERS * PER
    parent, conv = [0], []
    for _ in range(FEEDERS):
        prev = 1
        for _ in range(PER):
            parent.append(prev)
            prev = len(parent)
            conv.append(prev)
    zb = [complex(0.002, 0.08)] + [complex(0.0047, 0.0135) * (n / 50)] * (len(parent) - 1)
    zt = [complex(0.002, 0.05) * n] * n
    root = Path(__file__).parents[2]
    fmu = export(root / "modelica" / "GridSync", MODEL, tmp_path_factory.mktemp("plant") / "net.fmu",
                 overrides(topology(parent, conv)))
    return parent, conv, zb, zt, fmu


def plant_system(parent, conv, zb, zt, fmu, guesses):
    from harness.master.system import Component

    root = Path(__file__).parents[2] / "fmus"
    n = len(conv)
    comps = [Component("grid", root / "Grid.fmu", {"R": 0.05, "X": 0.25, "t_fault": 1e30,
                                                     "t_clear": 2e30}),
             Component("net", fmu, {**{f"Rb[{b}]": z.real for b, z in enumerate(zb, 1)},
                                    **{f"Xb[{b}]": z.imag for b, z in enumerate(zb, 1)},
                                    **{f"Rt[{k}]": z.real for k, z in enumerate(zt, 1)},
                                    **{f"Xt[{k}]": z.imag for k, z in enumerate(zt, 1)}})]
    conns = [Connection("net.i0_re", "grid.i_re"), Connection("net.i0_im", "grid.i_im"),
             Connection("grid.u_re", "net.u0_re"), Connection("grid.u_im", "net.u0_im")]
    for k in range(1, n + 1):
        # 1 p.u. active current of a unit on the plant base, some reactive on every third
        comps.append(Component(f"c{k}", root / "VSC.fmu", {
            "id_normal": 1.0 / n, "iq_normal": -0.3 / n if k % 3 == 0 else 0.0, "I_max": 1.2 / n,
            "delta0": guesses[k - 1]}, steady_state=("delta0", "u_q")))
        for p in ("re", "im"):
            conns += [Connection(f"c{k}.i_{p}", f"net.i_{p}[{k}]"),
                      Connection(f"net.u_{p}[{k}]", f"c{k}.u_{p}")]
    return System(tuple(comps), tuple(conns), options=Options(stop=1e-3, step=5e-5))


def reference_angles(parent, conv, zb, zt, i_dq, e=1.0, zg=complex(0.05, 0.25)):
    """delta_k = angle(U_k) at rest (u_q = 0), by fixed-point iteration of the tree in numpy,
    with the currents i_dq e^{j delta} (no FMU involved); converged to 1e-14."""
    m = len(parent)
    delta = np.zeros(len(conv))
    for _ in range(200):
        i = i_dq * np.exp(1j * delta)
        ib = np.zeros(m, dtype=complex)
        np.add.at(ib, np.array(conv) - 1, i)
        for b in range(m, 0, -1):
            if parent[b - 1]:
                ib[parent[b - 1] - 1] += ib[b - 1]
        ub = np.zeros(m, dtype=complex)
        u0 = e + zg * i.sum()
        for b in range(1, m + 1):
            ub[b - 1] = (u0 if parent[b - 1] == 0 else ub[parent[b - 1] - 1]) + zb[b - 1] * ib[b - 1]
        new = np.angle(ub[np.array(conv) - 1] + np.array(zt) * i)
        if np.max(np.abs(new - delta)) < 1e-14:
            return new
        delta = new
    raise AssertionError("the reference iteration did not converge")


@pytest.fixture(scope="module")
def plant50(tmp_path_factory):
    return plant(tmp_path_factory)


def test_plant_of_50_converters_starts_at_rest(plant50, monkeypatch):
    from harness.master import initialization

    parent, conv, zb, zt, fmu = plant50
    n = len(conv)
    assert n > initialization.DENSE_LIMIT
    calls = []
    solve = initialization._solve

    def counting(evaluate, x0):
        def counted(x):
            calls.append(1)
            return evaluate(x)
        return solve(counted, x0)

    monkeypatch.setattr(initialization, "_solve", counting)
    master = Master(plant_system(parent, conv, zb, zt, fmu, [0.0] * n))    # no first guess
    try:
        master.initialize()
        delta = np.array([master.steady_state[f"c{k}.delta0"] for k in range(1, n + 1)])
        uq = np.array([master.read(f"c{k}.u_q") for k in range(1, n + 1)])
    finally:
        master.close()
    i_dq = np.array([complex(1.0, -0.3 if k % 3 == 0 else 0.0) / n for k in range(1, n + 1)])
    # |u_q| <= 1e-8 and d u_q / d delta ~ |U| ~ 1: the angles are good to about 1e-8
    assert np.max(np.abs(uq)) <= initialization.STEADY_STATE_TOLERANCE
    np.testing.assert_allclose(delta, reference_angles(parent, conv, zb, zt, i_dq), rtol=0, atol=2e-8)
    # a dense finite-difference Jacobian alone would take n + 1 = 51 evaluations per Newton
    # step; Newton-Krylov takes 12 in all here
    assert len(calls) < 3 * n, len(calls)


def test_plant_solve_agrees_with_the_dense_solve(plant50, monkeypatch):
    from harness.master import initialization

    parent, conv, zb, zt, fmu = plant50
    guesses = [0.1] * len(conv)
    results = []
    for limit in (initialization.DENSE_LIMIT, 10 ** 6):      # Newton-Krylov, then dense hybr
        monkeypatch.setattr(initialization, "DENSE_LIMIT", limit)
        master = Master(plant_system(parent, conv, zb, zt, fmu, guesses))
        try:
            master.initialize()
            results.append(np.array(list(master.steady_state.values())))
        finally:
            master.close()
    np.testing.assert_allclose(results[0], results[1], rtol=0, atol=2e-8)
