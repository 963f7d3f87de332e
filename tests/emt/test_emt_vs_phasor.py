"""EMT against phasor on the same scenario, wherever a steady state exists: Case A with the
FFC-PLL before the fault, late in the fault (resynchronized) and after clearance. The EMT
run's fundamental phasor of the converter's terminal voltage, from one 50 Hz cycle of its three
phases (a DFT here, independent of the analysis code), against the phasor run's `u_mag`, and
the PLL angles `delta` of both runs. Tolerances are the issue's: |u| within 1 %, angle within
0.01 rad. What remains pre-fault is what the EMT models have and the phasor ones neglect, the
small default capacitors (the Grid's damping resistance R_p is compensated at 50 Hz by the
front end's choice of R and X): 0.1 % in |u|, 0.3 mrad.

Late in the fault the angle is not compared here: 0.3 s after the FFC switched on, the
compensated PLL (its gains times U_f = 0.05) is still in its lightly damped settling, 0.13 Hz
off in EMT and 0.06 Hz in phasor, in different phases of it. Its equilibrium, reached when the
fault is held longer, is compared in `tests/analysis/test_emt_paper_cases.py` (each domain at
the equilibrium of its own estimate).

Also: the EMT run starts in steady state, so its PLL frequency stays at 50 Hz before the fault.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.app.run import run_case
from harness.scenario.load import load

ROOT = Path(__file__).resolve().parents[2]
FMUS = ROOT / "fmus"
pytestmark = pytest.mark.skipif(
    not all((FMUS / f).is_file() for f in ("EMT_Grid.fmu", "EMT_VSC.fmu",
                                           "EMT_CollectorNetwork_N1.fmu")),
    reason="the EMT FMUs are not committed")

F_NOM = 50.0
WINDOWS = {"pre-fault": 0.2, "late in the fault": 0.7, "after clearance": 1.2}   # window ends


def fundamental(df, name: str, t_end: float) -> complex:
    """Positive-sequence fundamental phasor of the columns `name.format(p)`, p = a, b, c, over
    the cycle ending at t_end:
    U = (1/T) int (2/3)(u_a + a u_b + a^2 u_c) e^{-j w t} dt, so that u_a = Re(U e^{j w t})."""
    t = df["time"].to_numpy()
    # one cycle exactly: the samples on [t_end - T, t_end), a whole number of them
    sel = (t >= t_end - 1 / F_NOM - 1e-9) & (t < t_end - 1e-9)
    a = np.exp(2j * np.pi / 3)
    ts = t[sel]
    ua, ub, uc = (df[name.format(p)].to_numpy()[sel] for p in "abc")
    space = (2 / 3) * (ua + a * ub + a * a * uc)
    return complex(np.mean(space * np.exp(-2j * np.pi * F_NOM * ts)))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("emt_vs_phasor")
    scenario = ROOT / "scenarios" / "case_a_ffc.toml"
    out = {}
    for domain in ("phasor", "emt"):
        loaded = load(scenario, [f'simulation.domain="{domain}"', "simulation.output.interval=5e-5"])
        out[domain] = run_case(loaded, base / domain, quiet=True, say=lambda *a: None)["df"]
    return out


def test_the_emt_run_starts_in_steady_state(runs):
    """From 20 ms to the fault within 1e-4 Hz of 50 Hz (the models' steady state up to
    round-off, measured 2e-5 Hz). In the first 20 ms the PLL moves by 1.2e-3 Hz (it moved by
    0.15 Hz while the grid held the network current of the step's end over the step: the
    coupled scheme's steady state was that half-step lead away from the circuit's, and the
    grid-connection point rang from the start; modelica/README.md, EMT integration); the bound
    0.01 Hz holds the start to what it is now."""
    df = runs["emt"]
    pre = df[df["time"] < 0.2]
    settled = pre[pre["time"] >= 0.02]
    assert np.max(np.abs(settled["vsc1.f_pll"] - F_NOM)) < 1e-4
    assert np.max(np.abs(pre["vsc1.f_pll"] - F_NOM)) < 0.01


def _window_end(window: str) -> float:
    return WINDOWS[window] - 1e-3 if window != "after clearance" else WINDOWS[window]


@pytest.mark.parametrize("window", [pytest.param("pre-fault"), pytest.param("late in the fault"),
                                    pytest.param("after clearance")])
def test_emt_terminal_voltage_against_phasor(runs, window):
    t_end = _window_end(window)
    emt, ph = runs["emt"], runs["phasor"]
    u = abs(fundamental(emt, "network.u_{}[1]", t_end))      # terminal voltage of converter 1
    u_ph = ph.loc[ph["time"].sub(t_end).abs().idxmin(), "vsc1.u_mag"]
    assert abs(u - u_ph) <= 0.01 * u_ph, f"{window}: |u| EMT {u:.5f}, phasor {u_ph:.5f}"


@pytest.mark.parametrize("window", ["pre-fault", "after clearance"])
def test_emt_pll_angle_against_phasor(runs, window):
    t_end = _window_end(window)
    emt, ph = runs["emt"], runs["phasor"]
    # the EMT angle averaged over the cycle (an unbalance or a transient's ripple averaged out)
    cycle = emt[(emt["time"] >= t_end - 1 / F_NOM) & (emt["time"] < t_end)]
    d_emt = float(np.angle(np.mean(np.exp(1j * cycle["vsc1.delta"].to_numpy()))))
    d_ph = ph.loc[ph["time"].sub(t_end).abs().idxmin(), "vsc1.delta"]
    diff = math.remainder(d_emt - d_ph, 2 * math.pi)
    assert abs(diff) <= 0.01, f"{window}: delta EMT {d_emt:.5f}, phasor {d_ph:.5f}"
