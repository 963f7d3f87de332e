"""A vendor converter (other port names, SI units) through `ports` + `units` gives the reference
VSC's p.u. results. The vendor model wraps GridSync.VSC (models/VendorVSC.mo), so any difference
comes from the mapping and scaling alone."""

import numpy as np
import pandas as pd
import pytest

from harness.cli import main
from vendor_vsc import I_BASE, PORTS, ROOT, S_BASE, V_BASE, export_vendor_vsc

VENDOR = f"""
fmu = "FMU"
ports = {{ {", ".join(f'{k} = "{v}"' for k, v in PORTS.items())} }}
units = {{ v_base = {V_BASE!r}, s_base = {S_BASE!r} }}
parameters = {{ V_base = {V_BASE!r}, I_base = {I_BASE!r} }}
"""


@pytest.fixture(scope="module")
def vendor_fmu(tmp_path_factory):
    pytest.importorskip("harness.export.pipeline")
    return export_vendor_vsc(tmp_path_factory.mktemp("vendor"))


def run(tmp_path, text, name):
    scenario = tmp_path / f"{name}.toml"
    scenario.write_text(text)
    assert main(["run", str(scenario), "--out", str(tmp_path / name), "--quiet",
                 "--set", "simulation.stop=1.0"]) == 0
    return pd.read_csv(tmp_path / name / "results.csv")


def test_vendor_converter_matches_reference(tmp_path, vendor_fmu):
    if not (ROOT / "fmus" / "VSC.fmu").is_file():
        pytest.skip("committed FMUs not built yet")
    reference = (ROOT / "scenarios" / "case_a_ffc.toml").read_text()
    vendor = reference.replace('rating_mw = 2.0\n', 'rating_mw = 2.0\n'
                               + VENDOR.replace("FMU", vendor_fmu.as_posix()), 1)
    ref = run(tmp_path, reference, "reference")
    ven = run(tmp_path, vendor, "vendor")
    assert len(ref) == len(ven)
    np.testing.assert_array_equal(ref["time"], ven["time"])
    # The wrapper divides/multiplies by the bases and the master undoes it: a relative round-off
    # of a few 1e-16 per conversion. Up to the fault clearance that is all (measured < 4e-15);
    # the recovery transient after clearance amplifies it (measured 1.3e-7 p.u., 1.4e-6 Hz at
    # t = 0.711 s, decaying after). A wrong scale or a swapped port is off by O(1).
    fault = ref["time"] < 0.7
    for var in ("u_q", "u_mag", "i_d", "i_q", "i_re", "i_im", "f_pll"):
        col = f"vsc1.{var}"
        np.testing.assert_allclose(ven[col][fault], ref[col][fault], rtol=0, atol=1e-12,
                                   err_msg=var)
        np.testing.assert_allclose(ven[col], ref[col], rtol=0,
                                   atol=1e-5 if var == "f_pll" else 1e-6, err_msg=var)
    # and the run is the paper's behaviour: resynchronized after the estimate
    assert abs(ven["vsc1.f_pll"].iloc[-1] - 50.0) < 0.01
