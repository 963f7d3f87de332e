import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
V_BASE = 563.38                                   # V, peak phase voltage of 690 V
S_BASE = 2e6                                      # VA, the Case A system base
I_BASE = S_BASE / (1.5 * V_BASE)                  # A, amplitude-invariant phasors
PORTS = {"u_re": "Vt_re", "u_im": "Vt_im", "i_re": "Iout_re", "i_im": "Iout_im", "f_pll": "PLL_f",
         "u_q": "Vq", "u_mag": "Vmag", "i_d": "Id", "i_q": "Iq", "delta0": "core.delta0",
         "id_normal": "core.id_normal", "iq_normal": "core.iq_normal",
         "id_fault": "core.id_fault", "iq_fault": "core.iq_fault", "kp": "core.kp",
         "ki": "core.ki", "sync_method": "core.sync_method"}


@pytest.fixture(scope="session")
def vendor_fmu(tmp_path_factory):
    """The SI-unit vendor converter of tests/scenario/models (it wraps GridSync.VSC)."""
    from harness.export.pipeline import export
    folder = tmp_path_factory.mktemp("vendor")
    package = folder / "GridSync"
    shutil.copytree(ROOT / "modelica" / "GridSync", package)
    text = (ROOT / "tests" / "scenario" / "models" / "VendorVSC.mo").read_text()
    (package / "VendorVSC.mo").write_text(text.replace("within ;", "within GridSync;", 1))
    return export(package, "GridSync.VendorVSC", folder / "VendorVSC.fmu")


@pytest.fixture
def vendor_scenario(tmp_path, vendor_fmu):
    ports = ", ".join(f'{k} = "{v}"' for k, v in PORTS.items())
    vendor = (f'fmu = "{Path(vendor_fmu).as_posix()}"\nports = {{ {ports} }}\n'
              f"units = {{ v_base = {V_BASE!r}, s_base = {S_BASE!r} }}\n"
              f"parameters = {{ V_base = {V_BASE!r}, I_base = {I_BASE!r} }}\n")
    text = (ROOT / "scenarios" / "case_a_ffc.toml").read_text()
    path = tmp_path / "vendor.toml"
    path.write_text(text.replace("rating_mw = 2.0\n", "rating_mw = 2.0\n" + vendor, 1))
    return path
