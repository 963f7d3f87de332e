"""The FFC-PLL in EMT (Case A, paper section IV) and the two traps an EMT model runs into.

1. The current step at fault inception kicks u_q to several p.u. for about a millisecond (the
   L di/dt of the network and grid inductance); an estimate whose slip window opens on it takes
   the kick for the offset. Protection: the estimation is armed only ffc_t_arm after FRT entry,
   and the dead zone is tested on the PLL frequency averaged over ffc_t_avg windows, two in a row
   above it and not decaying (a slip, not the PLL settling).
2. Under an unbalanced fault u_q carries a 100 Hz ripple (the negative sequence in the PLL frame)
   and f_pll swings by about +-11 Hz although the PLL does not slip: an instantaneous dead zone
   (5 Hz here, the independent model's) starts the estimation. Protection: the same averaged
   trigger (a 10 ms window cancels 100 Hz); and the estimate still needs a slip of ffc_window.

Case A's true offset in this circuit is a = -Re(Z_sum) (the fault current -j in the PLL frame
through Z_sum = R + j X || (R_p - j X_p) + line + transformer), 5 % is the issue's tolerance.
"""
from __future__ import annotations

import numpy as np
import pytest

from emt_bench import GRID_DEFAULTS, Z_LINE_A, Z_TR_A, CaseA, run, source_impedance

G = GRID_DEFAULTS
Z_SUM = source_impedance(G) + Z_LINE_A + Z_TR_A
A_TRUE = -Z_SUM.real                                     # -0.1059 (-0.1029 without R_p)
UNPROTECTED = dict(ffc_t_arm=0.0, ffc_t_avg=5e-6)        # armed at FRT entry, instantaneous dead zone
AG_FAULT = dict(fault_type=1, R_fault=0.001)


def ffc_run(stop, vsc=None, grid=None):
    c = CaseA(vsc=dict(sync_method=5, **(vsc or {})), grid=grid or {})
    # Boolean locals first: the master's recorder fills a type's reads contiguously
    return run(c.system(stop, ("vsc.ffc_track", "vsc.delta", "vsc.f_pll", "vsc.a_hat", "vsc.ffc_on"),
                        interval=1e-4))


@pytest.fixture(scope="module")
def protected():
    return ffc_run(0.7)


def test_ffc_estimate_within_5_percent_and_the_pll_resynchronizes(protected):
    r = protected
    a_hat = r.col("vsc.a_hat")[-1]
    assert abs(a_hat - A_TRUE) < 0.05 * abs(A_TRUE), (a_hat, A_TRUE)
    on = r.col("vsc.ffc_on") > 0.5
    assert on.any() and not on[r.t < 0.2 + 0.02].any()   # not before arm time + two windows
    late = (r.t > 0.6) & (r.t < 0.7)                     # resynchronized late in the fault
    assert np.max(np.abs(r.col("vsc.f_pll")[late] - 50.0)) < 0.5
    assert np.ptp(r.col("vsc.delta")[late]) < 0.1


def test_trap_1_window_opening_on_the_inception_kick_breaks_the_estimate():
    """Without the arm time and the averaged trigger the window opens at the kick: the
    estimate is many times the offset and the converter runs away."""
    r = ffc_run(0.5, UNPROTECTED)
    a_hat = r.col("vsc.a_hat")[-1]
    assert abs(a_hat) > 5 * abs(A_TRUE), a_hat
    assert np.ptp(r.col("vsc.delta")[r.t > 0.3]) > 10.0   # slips on through the fault


def test_trap_2_unbalanced_ripple_does_not_start_the_estimation():
    """ag fault: the PLL does not slip, f_pll ripples by more than the 5 Hz dead zone; the
    averaged trigger never starts the estimation, the instantaneous one does."""
    grid, vsc = AG_FAULT, dict(ffc_dz=5.0)
    safe = ffc_run(0.5, vsc, grid)
    fault = (safe.t > 0.25) & (safe.t < 0.5)
    assert np.ptp(safe.col("vsc.delta")[fault]) < 0.5                 # nothing slips
    assert np.max(np.abs(safe.col("vsc.f_pll")[fault] - 50.0)) > 5.0  # the ripple crosses 5 Hz
    assert not (safe.col("vsc.ffc_track") > 0.5).any()
    assert not (safe.col("vsc.ffc_on") > 0.5).any()
    naive = ffc_run(0.5, dict(vsc, ffc_t_avg=5e-6), grid)
    assert (naive.col("vsc.ffc_track") > 0.5).any()      # started on the ripple ...
    assert not (naive.col("vsc.ffc_on") > 0.5).any()     # ... but no window of slip completes
