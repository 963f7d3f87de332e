"""After fmi2ExitInitializationMode the master resolves the first communication point again: a
vendor FMU that computes its outputs only there (pythonfmu style) starts from those outputs."""
import cmath
import json
import math

import numpy as np
import pandas as pd
import pytest

from cfmu import CONVERTER_BODY, CONVERTER_VARIABLES, c_fmu
from harness.cli import main

#: Case A before the fault (DESIGN section 2), with the vendor converter at node A
SCENARIO = """\
[system]
s_base_mva = 2.0
[grid]
r_pu = 0.1
x_pu = 0.3
[[nodes]]
name = "A"
kv = 35.0
[[branches]]
from = "GCP"
to = "A"
length_km = 5.0
r_ohm_per_km = 0.1153
x_ohm_per_km = 0.3299
[[converters]]
name = "vsc1"
node = "A"
fmu = "{fmu}"
rating_mw = 2.0
transformer = {{ r_pu = 0.002, x_pu = 0.05 }}
i_normal = {{ d = 1.0, q = 0.0 }}
i_fault = {{ d = 0.0, q = -1.0 }}
[simulation]
stop = 0.05
step = 50e-6
# the FMU's outputs do not follow its parameters in initialization mode, so the master cannot
# solve for delta0 through it: the front end's analytic steady-state angle is used as is
initialization = "none"
"""
Z_LINE = 5 * complex(0.1153, 0.3299) / (35.0 ** 2 / 2.0)       # ohm -> p.u. on 2 MVA, 35 kV
Z_TOTAL = complex(0.1, 0.3) + Z_LINE + complex(0.002, 0.05)     # grid + line + transformer


def steady_angle() -> float:
    """delta with Im(U e^{-j delta}) = 0 for U = 1 + Z_total e^{j delta} (i_d = 1, i_q = 0):
    a fixed-point iteration delta <- arg(U), a contraction here (|Z_total| = 0.36)."""
    delta = 0.0
    for _ in range(200):
        delta = cmath.phase(1.0 + Z_TOTAL * cmath.exp(1j * delta))
    return delta


@pytest.fixture(scope="module")
def vendor(tmp_path_factory):
    return c_fmu(tmp_path_factory.mktemp("vendor") / "Vendor.fmu", CONVERTER_VARIABLES,
                 CONVERTER_BODY, identifier="vendor_pll")


def test_first_point_uses_the_outputs_of_exit_initialization(tmp_path, vendor, capsys):
    scenario = tmp_path / "a.toml"
    scenario.write_text(SCENARIO.format(fmu=vendor.as_posix()))
    status = main(["run", str(scenario), "--out", str(tmp_path / "out"), "--quiet"])
    assert status == 0, capsys.readouterr().err
    df = pd.read_csv(tmp_path / "out" / "results.csv")
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "ok"
    delta0 = steady_angle()
    first = df.iloc[0]
    assert first["time"] == 0.0
    # the current of exit initialization, e^{j delta0}, not the stale start value 1 + j0
    # (tolerance: the front end's angle solve and this fixed point both converge to ~1e-12)
    assert first["vsc1.i_re"] == pytest.approx(math.cos(delta0), abs=1e-9)
    assert first["vsc1.i_im"] == pytest.approx(math.sin(delta0), abs=1e-9)
    # and the network resolved on it: U = E + Z_total I (eq. 6) at the converter terminal
    u = 1.0 + Z_TOTAL * cmath.exp(1j * delta0)
    assert first["network.u_re[1]"] == pytest.approx(u.real, abs=1e-9)
    assert first["network.u_im[1]"] == pytest.approx(u.imag, abs=1e-9)
    # steady state all along: the PLL input stays at round-off (with the stale first point it
    # was kicked to 0.05 p.u. and rang at ~1.4 Hz); u_q of the t = 0 row is the FMU's own
    # exit-initialization value (computed before the master set the resolved voltage), so the
    # check starts at the first step
    later = df[df["time"] > 0]
    assert np.max(np.abs(later["vsc1.u_q"])) < 1e-9
    assert np.max(np.abs(later["vsc1.f_pll"] - 50.0)) < 1e-6
    assert np.max(np.abs(df["vsc1.delta"] - delta0)) < 1e-9
