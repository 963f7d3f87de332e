"""EMT.Grid's asymmetrical faults clear pole by pole at current zero (modelica/README.md, EMT
integration): the Grid alone (no network current) behind its default source, a fault of
0.01 p.u. at the GCP from T_FAULT to T_CLEAR.

References: during the fault the faulted phases collapse as the circuit says (the divider of
the fault resistance against the source impedance, phasor at 50 Hz); after the clearance each
pole's opening interrupts no current, so the GCP voltage rises from the pole's current zero
as the damped source's response to the step from zero to its source (the recovery voltage:
1.42 p.u. at its peak here, the damped step's overshoot of 0.38 at the damping ratio 0.30 and
the damping capacitor's charge from the fault), not with the kick of a chopped inductor
current (13.5, 30.6 and 36.5 p.u. of 2.9 kHz ringing for ag, bc, bcg here with the poles
opened at T_CLEAR, the previous model); half a cycle after T_CLEAR plus 5 ms the GCP is back
at the source voltage.
"""
from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

from emt_bench import FMUS, H, W_B
from emt_fmu import Stepper

T_FAULT, T_CLEAR, T_END = 0.02, 0.1, 0.13     # the fault's DC (L/R = 9 ms) gone by its end
R_FAULT = 0.01


def run(fault_type: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g = Stepper(FMUS / "EMT_Grid.fmu", dict(fault_type=fault_type, R_fault=R_FAULT, t_fault=T_FAULT,
                                           t_clear=T_CLEAR, u_init_re=1.0, u_init_im=0.0))
    t, u, e = [], [], []
    for _ in range(int(round(T_END / H))):
        g.step()
        t.append(g.t)
        u.append(g.get("u_a", "u_b", "u_c"))
        e.append(g.get("e_a", "e_b", "e_c"))
    g.close()
    return np.array(t), np.array(u), np.array(e)


def amplitude(t: np.ndarray, y: np.ndarray) -> float:
    """The 50 Hz amplitude of y by least squares (with an offset: what is left of the DC)."""
    basis = np.column_stack([np.cos(W_B * t), np.sin(W_B * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(basis, y, rcond=None)[0]
    return math.hypot(a, b)


@pytest.mark.parametrize("fault_type, faulted", [(1, "a"), (2, "bc"), (3, "bcg")])
def test_each_pole_opens_at_current_zero(fault_type, faulted):
    t, u, e = run(fault_type)
    zs = complex(0.1, 0.3)                   # the FMU's default source (its damper: 3e-5 at 50 Hz)
    during = (t > T_FAULT + 2e-3) & (t < T_CLEAR)
    last = (t >= T_CLEAR - 0.02) & (t < T_CLEAR)
    divider = R_FAULT / abs(zs + R_FAULT)
    if faulted == "a":                       # the divider R_f / (Zs + R_f) on phase a
        assert amplitude(t[last], u[last, 0]) == pytest.approx(divider, rel=0.01)
    elif faulted == "bc":                    # b and c tied through R_f, the loop's divider
        eb, ec = cmath.exp(-2j * math.pi / 3), cmath.exp(2j * math.pi / 3)
        i_bc = (eb - ec) / (2 * zs + R_FAULT)
        assert amplitude(t[last], u[last, 1] - u[last, 2]) == pytest.approx(abs(R_FAULT * i_bc), rel=0.01)
        assert amplitude(t[last], u[last, 1]) == pytest.approx(abs(eb - zs * i_bc), rel=0.01)
    else:                                    # b and c to ground
        for k in (1, 2):
            assert amplitude(t[last], u[last, k]) == pytest.approx(divider, rel=0.01)
    after = t >= T_CLEAR
    assert np.max(np.abs(u[after])) < 2.0    # the recovery voltage, not a chopped pole's kick
    healthy = t > T_CLEAR + 0.01 + 5e-3
    assert np.max(np.abs(u[healthy] - e[healthy])) < 0.02   # the source drop of the charging current
    # the healthy phase of an ag fault keeps its voltage through the fault (no neutral shift:
    # the source is grounded)
    if faulted == "a":
        ref = np.cos(2 * math.pi * 50 * t[during] - 2 * math.pi / 3)
        assert np.max(np.abs(u[during, 1] - ref)) < 0.02
