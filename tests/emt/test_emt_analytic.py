"""EMT.Grid and EMT.CollectorNetwork against closed-form responses of their circuits.

The trapezoidal rule is second order and does not damp: its error on a ringing of angular
frequency w is a frequency shift of (w h)^2/12 relative, i.e. a phase error growing as
w t (w h)^2/12; the tolerances are that bound (with 20 % margin) plus 1e-6 p.u. of rounding and
of the rule's error on the aperiodic part. A source switched at a sample switches right after it
(the step that ends there uses the old source): the references step there.
"""
from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
from scipy.linalg import expm

from emt_bench import FMUS, H, W_B
from emt_fmu import Stepper

T_ON = 1e-3                           # the source steps on at this sample


def series_rlc_step(t, u, r, x, b):
    """Capacitor voltage and current of a series R-L-C circuit (L = x/w_b, C = b/w_b, at rest)
    after a step u at t = 0: the closed form with the roots s1, s2 of L s^2 + R s + 1/C."""
    el, c = x / W_B, b / W_B
    disc = cmath.sqrt(r * r - 4 * el / c)
    s1, s2 = (-r + disc) / (2 * el), (-r - disc) / (2 * el)
    t = np.asarray(t, dtype=complex)
    uc = u * (1 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2))
    i = u / (el * (s1 - s2)) * (np.exp(s1 * t) - np.exp(s2 * t))
    return uc.real, i.real


@pytest.mark.parametrize("r, x, b, what", [
    (0.5, 0.3, 100.0, "R-L step: the GCP capacitance large enough to hold the node near zero"),
    (0.02, 0.3, 0.01, "L-C ringing of the grid-connection point (1.9 kHz, lightly damped)"),
])
def test_grid_source_step_is_the_series_rlc_closed_form(r, x, b, what):
    """A DC source (df = -f_nom) stepping from 0 to 1 at t_fault into the GCP capacitor through
    R + j X (R_p so large that the damping branch carries nothing), no current from the network."""
    g = Stepper(FMUS / "EMT_Grid.fmu", dict(
        R=r, X=x, B_gcp=b, R_p=1e12, df=-50.0, U_pre=0.0, U_fault=1.0, t_fault=T_ON, t_clear=1.0,
        u_init_re=0.0, u_init_im=0.0, ig_init_re=0.0, ig_init_im=0.0))
    t, ua, ub = [], [], []
    for _ in range(int(round(0.01 / H))):
        g.step()
        t.append(g.t)
        a, bb = g.get("u_a", "u_b")
        ua.append(a)
        ub.append(bb)
    g.close()
    t = np.array(t)
    tau = np.clip(t - T_ON, 0, None)
    uc_ref, _ = series_rlc_step(tau, 1.0, r, x, b)
    w0 = W_B / math.sqrt(x * b)
    tol = 1e-6 + 1.2 * np.max(np.abs(uc_ref)) * w0 * tau[-1] * (w0 * H) ** 2 / 12
    assert np.max(np.abs(np.array(ua) - uc_ref)) < tol, what
    # phase b sees -1/2 of the same step (cos(-2 pi/3))
    assert np.max(np.abs(np.array(ub) + 0.5 * uc_ref)) < tol, what
    assert np.max(np.abs(uc_ref)) > 100 * tol   # the response is there to compare


def damped_source_step(t, r, x, b, r_p, x_p):
    """GCP voltage of phase a after a DC source step of 1 at t = 0 (at rest) into B_gcp through
    R + (L || (R_p + C_p)): exp of the augmented state matrix of [iL, vCp, u, E] (exact), and
    the damping ratio of its oscillatory mode."""
    el, cp, cg = x / W_B, 1 / (W_B * x_p), b / W_B
    k = 1 / (r_p * (1 + r / r_p))          # the damper current per volt of E - R iL - u - vCp
    a = np.zeros((4, 4))
    # id = k (E - R iL - u - vCp); L diL/dt = E - R (iL + id) - u; Cp dvCp/dt = id; Cg du/dt = iL + id
    for col in range(4):
        e = np.zeros(4)
        e[col] = 1.0
        il, vcp, u, src = e
        i_d = k * (src - r * il - u - vcp)
        a[:, col] = [(src - r * (il + i_d) - u) / el, i_d / cp, (il + i_d) / cg, 0.0]
    x0 = np.array([0.0, 0.0, 0.0, 1.0])
    u = np.array([(expm(a * tk) @ x0)[2] for tk in t])
    lam = [z for z in np.linalg.eigvals(a[:3, :3]) if z.imag > 1]
    return u, -lam[0].real / abs(lam[0]), abs(lam[0].imag)


def test_the_damping_branch_damps_the_source_resonance():
    """The default source R = 0.1, X = 0.3 behind B_gcp = 0.001 (2.9 kHz) with the damping branch
    R_p = 30 in series with X_p = 300 at 50 Hz, stepped on at T_ON: the FMU follows the exact
    response (the trapezoidal rule's frequency shift bound as above), whose mode is damped at a
    ratio of 0.30 (0.29 with R_p alone across the inductance, 0.003 from R alone): 5 ms on, the
    ringing is 1e-10 of its first swing (0.84 without the branch)."""
    r, x, b, r_p, x_p = 0.1, 0.3, 0.001, 30.0, 300.0
    g = Stepper(FMUS / "EMT_Grid.fmu", dict(
        R=r, X=x, B_gcp=b, R_p=r_p, X_p=x_p, df=-50.0, U_pre=0.0, U_fault=1.0, t_fault=T_ON,
        t_clear=1.0, u_init_re=0.0, u_init_im=0.0, ig_init_re=0.0, ig_init_im=0.0))
    t, ua = [], []
    for _ in range(int(round(0.01 / H))):
        g.step()
        t.append(g.t)
        ua.append(g.get("u_a")[0])
    g.close()
    t, ua = np.array(t), np.array(ua)
    tau = np.clip(t - T_ON, 0, None)
    ref, zeta, w0 = damped_source_step(tau, r, x, b, r_p, x_p)
    tol = 1e-6 + 1.2 * np.max(np.abs(ref)) * w0 * tau[-1] * (w0 * H) ** 2 / 12
    assert np.max(np.abs(ua - ref)) < tol
    assert zeta > 0.2
    swing = np.abs(ref - ref[-1])
    assert np.max(swing[tau > 5e-3]) < 1e-3 * np.max(swing[tau > 0])
    _, zeta_r, _ = damped_source_step(tau[:2], r, x, b, 1e12, x_p)
    assert zeta_r < 0.01                   # without the branch: R alone


def network_free_ringing_reference(t, rb, xb, bb, rt, xt, bt, v0):
    """States [ib, vb, it, vt] of the one-bus network with the GCP grounded and no converter
    current, from the bus and terminal at v0 and no current: exp(A t) x0 (exact)."""
    lb, lt, cb, ct = xb / W_B, xt / W_B, bb / W_B, bt / W_B
    # ib: bus -> GCP, it: terminal -> bus; dvb/dt = (it - ib)/cb, dvt/dt = -it/ct
    a = np.array([[-rb / lb, 1 / lb, 0, 0],
                  [-1 / cb, 0, 1 / cb, 0],
                  [0, -1 / lt, -rt / lt, 1 / lt],
                  [0, 0, -1 / ct, 0]])
    x0 = np.array([0.0, v0, 0.0, v0])
    return np.array([expm(a * tk) @ x0 for tk in t])


def test_network_bus_ringing_is_the_exact_lc_response():
    """The bus and terminal capacitors (no damping resistances) charged to 1 p.u., the GCP at 0:
    the network rings at its two L-C frequencies (1.16 and 2.16 kHz here); the trapezoidal rule
    shifts a frequency w by (w h)^2/12 relative: 1e-2 rad of phase over these 2 ms at 2.16 kHz,
    about 5e-3 p.u. on the swing of 1.7 p.u. (measured 4.3e-3): the tolerance 1e-2 p.u. holds it,
    and a wrong element (a wrong L, C or a missing branch) fails by far."""
    p = dict(rb=0.01, xb=0.02, bb=0.05, rt=0.004, xt=0.05, bt=0.02)
    n = Stepper(FMUS / "EMT_CollectorNetwork_N1.fmu", {
        "Rb[1]": p["rb"], "Xb[1]": p["xb"], "Bb[1]": p["bb"], "Rdb[1]": 0.0,
        "Rt[1]": p["rt"], "Xt[1]": p["xt"], "Bt[1]": p["bt"], "Rdt[1]": 0.0,
        "ub_init_re[1]": 1.0, "u_init_re[1]": 1.0, "ib_init_re[1]": 0.0, "it_init_re[1]": 0.0,
        "u0_init_re": 0.0, "u0_init_im": 0.0},
        inputs={"u0_a": 0.0, "u0_b": 0.0, "u0_c": 0.0})
    # the phasors 1 + 0j give phase a 1 p.u. at t = 0 and the capacitor currents -B*Im(U) = 0
    t, rows = [0.0], [n.get("i0_a", "ub_a[1]", "u_a[1]")]
    for _ in range(int(round(2e-3 / H))):
        n.step()
        t.append(n.t)
        rows.append(n.get("i0_a", "ub_a[1]", "u_a[1]"))
    n.close()
    got = np.array(rows)
    ref = network_free_ringing_reference(np.array(t), v0=1.0, **p)
    assert np.max(np.abs(got[:, 1] - ref[:, 1])) < 1e-2
    assert np.max(np.abs(got[:, 2] - ref[:, 3])) < 1e-2
    assert np.max(np.abs(got[:, 0] - ref[:, 0])) < 1e-2 * np.max(np.abs(ref[:, 0]))
    assert np.ptp(ref[:, 1]) > 1.0             # it does ring
