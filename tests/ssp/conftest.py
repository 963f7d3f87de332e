import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "scenario"))     # vendor_vsc.py

from vendor_vsc import I_BASE, PORTS, S_BASE, V_BASE, export_vendor_vsc  # noqa: E402


@pytest.fixture(scope="session")
def vendor_fmu(tmp_path_factory):
    """The SI-unit vendor converter of tests/scenario/models (it wraps GridSync.VSC)."""
    return export_vendor_vsc(tmp_path_factory.mktemp("vendor"))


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
