"""EMT.Grid + EMT.CollectorNetwork (Case A) driven by prescribed three-phase converter currents,
against ngspice on the same circuit: a balanced run and an ag fault at the GCP.

The FMUs are coupled as the master couples them (network current into the grid, the grid's GCP
voltage into the network, steps of h = 5 us, and 1 us for the convergence case); ngspice
integrates the circuit with steps of at most h/10 from the same initial state (the phasor
steady state as element initial conditions). The fault's pole closes right after the sample at
T_FAULT and opens at current zero after T_CLEAR (the model's breaker, applied to ngspice's own
fault current, `current_zero_opening`).

Within 1e-3 p.u. (the issue's tolerance) at every sample, except after the inception, where
the GCP voltage of phase a collapses within 30 ns (R_fault C): the network sees that jump one
step late (its input over a step is the GCP voltage extrapolated from the last communication
points). Its bus relaxes to the GCP with tau = L_line/Rdb = 1.7 us, so at the first sample it
misses jump (1 - exp(-h/tau)) (0.95 of 0.99 p.u. at 5 us, 0.44 at 1 us: met only for h below
2 ns), the extrapolation through the jump overshoots in the next two steps, and the terminal's
L-C mode that this excites decays within 1 ms at 5 us (0.3 ms at 1 us). The clearance at current
zero chops nothing; its kink in the GCP voltage, seen one step late, is 6.8e-3 p.u. at the
first sample at 5 us (1.2e-3 at the third, then within 1e-3) and 7e-5 at 1 us.
modelica/README.md (EMT integration) has the numbers.
"""
from __future__ import annotations

import cmath
import math
import os
import shutil
import subprocess

import numpy as np
import pytest

from emt_bench import FMUS, GRID_DEFAULTS, NET_DEFAULTS, W_B, Z_LINE_A, Z_TR_A, CaseA
from emt_fmu import Stepper

NGSPICE = shutil.which("ngspice")
if NGSPICE is None:
    if os.environ.get("CI") == "true":
        pytest.fail("ngspice is not installed: CI must install the Debian package ngspice "
                    "(the EMT network reference)", pytrace=False)
    pytestmark = pytest.mark.skip(reason="ngspice not found on PATH (Debian package ngspice: "
                                         "apt-get install ngspice); CI runs this test")

T_END = 0.1
T_FAULT, T_CLEAR = 0.04, 0.07
R_FAULT = 0.01
PHASES = "abc"
TOL = 1e-3                     # the issue's: voltages within 1e-3 p.u.
#: the bus's relaxation to the GCP voltage: the line's inductance over the bus shunt's damping
#: resistance (its capacitor is a short at these rates)
TAU_BUS = Z_LINE_A.imag / W_B / NET_DEFAULTS["Rdb"]


def inst(z: complex, t: float, k: int) -> float:
    """Phase k (0 a, 1 b, 2 c) of the balanced set of phasor z at time t."""
    return (z * cmath.exp(1j * (W_B * t - k * 2 * math.pi / 3))).real


def netlist(s: dict, fault: tuple[float, float] | None, out: str, h: float) -> str:
    """The circuit for ngspice; `fault` is the (closing, opening) instant of the ag pole."""
    g, n = GRID_DEFAULTS, NET_DEFAULTS
    lg, rp, xp = g["X"] / W_B, g["R_p"], g["X_p"]
    lines = ["* GridSync EMT Case A network and grid, per unit as ohm/henry/farad"]
    for k, p in enumerate(PHASES):
        deg = 90 - k * 120
        lines += [
            f"Ve{p} e{p} 0 SIN(0 {g['U_pre']} 50 0 0 {deg})",
            f"Rg{p} e{p} x{p} {g['R']}",
            # ig flows from the GCP into the source: the inductor x -> g carries -ig
            f"Lg{p} x{p} g{p} {lg} IC={-inst(s['ilg'], 0, k)}",
            f"Rp{p} x{p} m{p} {rp}",
            # the damping capacitor carries -id from m to g: v(m) - v(g) = j X_p id
            f"Cp{p} m{p} g{p} {1 / (W_B * xp)} IC={inst(1j * xp * s['idg'], 0, k)}" if xp > 0 else
            f"Vp{p} m{p} g{p} 0",
            f"Cg{p} g{p} 0 {g['B_gcp'] / W_B} IC={inst(s['u0'], 0, k)}",
            f"Rb{p} g{p} y{p} {Z_LINE_A.real}",
            # the branch current flows bus -> GCP in the model: IC is the current g -> bus
            f"Lb{p} y{p} b{p} {Z_LINE_A.imag / W_B} IC={-inst(s['ib'], 0, k)}",
            f"Rdb{p} b{p} cb{p} {n['Rdb']}",
            f"Cb{p} cb{p} 0 {n['Bb'] / W_B} IC={inst(s['vcb'], 0, k)}",
            f"Rt{p} b{p} z{p} {Z_TR_A.real}",
            f"Lt{p} z{p} t{p} {Z_TR_A.imag / W_B} IC={-inst(s['it'], 0, k)}",
            f"Rdt{p} t{p} ct{p} {n['Rdt']}",
            f"Ct{p} ct{p} 0 {n['Bt'] / W_B} IC={inst(s['vct'], 0, k)}",
            f"Ii{p} 0 t{p} SIN(0 {abs(s['i'])} 50 0 0 {math.degrees(cmath.phase(s['i'])) + deg})",
        ]
    if fault:
        # the model's pole is closed right after the sample at `on` and open right after `off`
        on, off = fault
        lines += [f"Vsw sw 0 PWL(0 0 {on} 0 {on + 1e-9} 1 {off} 1 {off + 1e-9} 0)",
                  f"Sf ga 0 sw 0 swf", f".model swf SW(RON={R_FAULT} ROFF=1e12 VT=0.5 VH=0.1)"]
    probes = " ".join(f"v(g{p}) v(b{p}) v(t{p})" for p in PHASES)
    lines += [".control", "set wr_singlescale", "set wr_vecnames",
              f"tran {h / 10} {T_END} 0 {h / 10} uic", "linearize", f"wrdata {out} {probes}",
              "quit", ".endc", ".end"]
    return "\n".join(lines) + "\n"


def steady_state() -> dict:
    s = CaseA().steady_state()
    g, n = GRID_DEFAULTS, NET_DEFAULTS
    zd = complex(g["R_p"], -g["X_p"])
    s["ilg"] = s["ig"] * zd / (zd + 1j * g["X"])      # the source current's share in its inductance
    s["idg"] = s["ig"] - s["ilg"]                       # and in the damping branch
    ybus = 1j * n["Bb"] / (1 + 1j * n["Bb"] * n["Rdb"])
    yterm = 1j * n["Bt"] / (1 + 1j * n["Bt"] * n["Rdt"])
    s["vcb"] = s["ub"] - n["Rdb"] * ybus * s["ub"]
    s["vct"] = s["ut"] - n["Rdt"] * yterm * s["ut"]
    return s


def run_fmus(s: dict, fault: bool, h: float) -> tuple[np.ndarray, np.ndarray]:
    case = CaseA(grid=dict(fault_type=1, R_fault=R_FAULT, t_fault=T_FAULT, t_clear=T_CLEAR, h=h)
                 if fault else dict(t_fault=10.0, t_clear=11.0, h=h))
    system = case.system(T_END)
    grid_p, net_p = system.components[0].parameters, dict(system.components[1].parameters, h=h)
    g = Stepper(FMUS / "EMT_Grid.fmu", grid_p, h=h)
    n = Stepper(FMUS / "EMT_CollectorNetwork_N1.fmu", net_p, h=h)
    ts, rows = [], []
    for _ in range(int(round(T_END / h)) + 1):
        t = n.t
        i0 = n.get("i0_a", "i0_b", "i0_c")
        g.set(i_a=i0[0], i_b=i0[1], i_c=i0[2])
        u0 = g.get("u_a", "u_b", "u_c")
        n.set(u0_a=u0[0], u0_b=u0[1], u0_c=u0[2],
              **{f"i_{p}[1]": inst(s["i"], t, k) for k, p in enumerate(PHASES)})
        vals = n.get("ub_a[1]", "ub_b[1]", "ub_c[1]", "u_a[1]", "u_b[1]", "u_c[1]")
        ts.append(t)
        rows.append([u0[0], vals[0], vals[3], u0[1], vals[1], vals[4], u0[2], vals[2], vals[5]])
        if t < T_END - 0.5 * h:
            g.step()
            n.step()
    g.close()
    n.close()
    return np.array(ts), np.array(rows)


def ngspice(s: dict, fault: tuple[float, float] | None, tmp_path, h: float) -> tuple[np.ndarray, np.ndarray]:
    out = tmp_path / "out.txt"
    cir = tmp_path / "case_a.cir"
    cir.write_text(netlist(s, fault, out.name, h))
    proc = subprocess.run([NGSPICE, "-b", cir.name], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and out.exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    data = np.loadtxt(out, skiprows=1)
    return data[:, 0], data[:, 1:]


def current_zero_opening(t: np.ndarray, v_ga: np.ndarray, h: float) -> float:
    """The model's breaker on ngspice's own fault current (v_ga / R_fault, sampled at the steps):
    the first sample t_k with t_(k-1) >= T_CLEAR whose current has passed zero since t_(k-1)."""
    ts = np.arange(int(round(T_END / h)) + 1) * h
    i = np.interp(ts, t, v_ga) / R_FAULT
    k = next(k for k in range(1, len(ts)) if ts[k - 1] >= T_CLEAR - 1e-9 and i[k] * i[k - 1] <= 0)
    return ts[k]


def run_ngspice(s: dict, fault: bool, tmp_path, h: float) -> tuple[np.ndarray, np.ndarray, float | None]:
    """ngspice's voltages and, with the fault, the instant its pole opened."""
    if not fault:
        return (*ngspice(s, None, tmp_path, h), None)
    t, v = ngspice(s, (T_FAULT, 2 * T_END), tmp_path, h)          # the fault held: its current
    t_open = current_zero_opening(t, v[:, 0], h)
    return (*ngspice(s, (T_FAULT, t_open), tmp_path, h), t_open)


def compared(fault: bool, h: float, tmp_path):
    """The FMUs' samples, ngspice's voltages at them, and the pole's opening instant."""
    s = steady_state()
    t_f, v_f = run_fmus(s, fault, h)
    t_s, v_s, t_open = run_ngspice(s, fault, tmp_path, h)
    ref = np.column_stack([np.interp(t_f, t_s, v_s[:, j]) for j in range(v_s.shape[1])])
    return t_f, v_f, ref, t_open


def worst(err: np.ndarray, t: np.ndarray, where: np.ndarray) -> str:
    k = np.unravel_index(np.argmax(np.where(where[:, None], err, 0)), err.shape)
    return (f"max |FMU - ngspice| = {err[k]:.3g} p.u. at t = {t[k[0]]:.6f} s, column {k[1]} "
            "(gcp, bus, terminal per phase)")


@pytest.mark.parametrize("fault", [False, True], ids=["balanced", "ag"])
def test_network_and_grid_match_ngspice(fault, tmp_path):
    h = 5e-6
    t, v, ref, t_open = compared(fault, h, tmp_path)
    err = np.abs(v - ref)
    outside = np.ones(len(t), dtype=bool)
    if fault:
        jump = ref[np.searchsorted(t, T_FAULT - 0.5 * h), 1] - ref[np.searchsorted(t, T_FAULT + 0.5 * h) + 1, 1]
        first = np.searchsorted(t, T_FAULT + 0.5 * h)          # the sample after the inception
        # the bus misses its response to the jump within the step (TAU_BUS): 10 % for the
        # relaxation's own shape (the bus's shunt capacitor, the line's resistance)
        assert err[first, 1] == pytest.approx(abs(jump) * (1 - math.exp(-h / TAU_BUS)), rel=0.1)
        inception = (t > T_FAULT) & (t < T_FAULT + 1e-3)
        outside &= ~inception
        # the clearance: the first three samples after the pole opened take the kink a step late
        assert T_CLEAR < t_open < T_CLEAR + 0.01 + h          # at current zero, within half a cycle
        kink = (t > t_open) & (t < t_open + 3.5 * h)
        assert err[kink].max() < 10 * TOL, worst(err, t, kink)
        outside &= ~kink
        during = (t > T_FAULT + 1e-3) & (t < T_CLEAR - 1e-3)     # the fault is there
        assert np.max(np.abs(ref[during, 0])) < 0.2
    assert err[outside].max() < TOL, worst(err, t, outside)


def test_the_difference_converges_with_the_step(tmp_path):
    """At h = 1 us the ag fault is within 1e-3 at every sample but the 0.3 ms after the
    inception's jump (the network sees it a step late, whatever the step)."""
    h = 1e-6
    t, v, ref, _ = compared(True, h, tmp_path)
    err = np.abs(v - ref)
    outside = ~((t > T_FAULT) & (t < T_FAULT + 0.3e-3))
    assert err[outside].max() < TOL, worst(err, t, outside)
