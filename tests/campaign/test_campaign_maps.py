"""The pieces of the maps and the report that are pure arithmetic, against closed forms."""
import math

import pytest

from harness.campaign.maps import worst, wilson
from harness.campaign.report import equilibria


def test_wilson_interval():
    # p = 1/2, n = 10, z = 1.96: centre 1/2, half width z sqrt(p q / n + z^2 / 4n^2) / (1 + z^2/n)
    z = 1.959964
    half = z * math.sqrt(0.025 + z * z / 400) / (1 + z * z / 10)
    assert wilson(5, 10) == pytest.approx((0.5 - half, 0.5 + half), rel=1e-12)
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)   # the textbook figures
    lo, hi = wilson(0, 20)
    assert lo == 0.0 and hi == pytest.approx(z * z / (20 + z * z), rel=1e-12)


def test_equilibria_of_eq_7():
    """u_q = -U sin(d) + a vanishes at d_s (stable: du_q/dd < 0) and at the saddle d_u."""
    a, u = -0.1029, 0.12
    for start in (0.36, -2.0):                   # a swing down from 0.36, one up from -2.0
        ds, du = equilibria(a, u, start)
        for d in (ds, du):
            assert -u * math.sin(d) + a == pytest.approx(0.0, abs=1e-12)
        assert -u * math.cos(ds) < 0 < -u * math.cos(du)
        assert (du - ds) * (ds - start) > 0      # the saddle lies beyond d_s, seen from the start
    assert equilibria(-0.1029, 0.1, 0.0) is None                 # |a| > U: no equilibrium
    ds, du = equilibria(a, u, 0.36)
    assert du < ds < 0.36 and du == pytest.approx(-math.pi - ds)


def test_worst_over_converters():
    assert worst(["synchronized", "loss of synchronism", "static error"]) == "loss of synchronism"
    assert worst(["synchronized", None]) == "failed"
    assert worst(["synchronized", "static error"]) == "static error"


def test_existence_boundary_is_eq_12():
    """With the fault current 0 - j1 p.u., a = -R_sum: the margin is U - (R_g + R_t + R_line),
    R_g = 1/(SCR sqrt(1 + (X/R)^2)) on the 2 MVA rating, R_line = 5 km * 0.1153 ohm/km / 612.5 ohm."""
    from pathlib import Path

    import numpy as np

    from harness.campaign.maps import existence_boundary

    scenario = Path(__file__).resolve().parents[2] / "scenarios" / "campaign_a_strength.toml"
    gx, gy, margin = existence_boundary(str(scenario), "grid.fault.residual", "grid.scr",
                                        [0.05, 0.5], [2.0, 10.0], {})
    # the grid spans the drawn cells (edges beyond the values): residual < 0 or SCR <= 0 there
    # is not a valid scenario and stays NaN
    valid = (gx[None, :] >= 0) & (gy[:, None] > 0)
    assert np.array_equal(np.isfinite(margin), valid)
    x, y = np.broadcast_arrays(gx[None, :], gy[:, None])
    r_sum = 1 / (y[valid] * math.sqrt(10.0)) + 0.002 + 5 * 0.1153 / 612.5
    np.testing.assert_allclose(margin[valid], x[valid] - r_sum, rtol=0, atol=1e-12)
