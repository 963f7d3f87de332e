"""The SI-unit vendor converter of tests/scenario/models/VendorVSC.mo (it wraps GridSync.VSC):
its port names, the bases of its units, and its export (shared by the scenario and SSP tests)."""
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
V_BASE = 563.38                                   # V, peak phase voltage of 690 V
S_BASE = 2e6                                      # VA, the Case A system base
I_BASE = S_BASE / (1.5 * V_BASE)                  # A, amplitude-invariant phasors

PORTS = {"u_re": "Vt_re", "u_im": "Vt_im", "i_re": "Iout_re", "i_im": "Iout_im", "f_pll": "PLL_f",
         "u_q": "Vq", "u_mag": "Vmag", "i_d": "Id", "i_q": "Iq", "delta0": "core.delta0",
         "id_normal": "core.id_normal", "iq_normal": "core.iq_normal",
         "id_fault": "core.id_fault", "iq_fault": "core.iq_fault", "kp": "core.kp",
         "ki": "core.ki", "sync_method": "core.sync_method"}


def export_vendor_vsc(folder: Path) -> Path:
    """VendorVSC.fmu exported into `folder` (the model is put into a copy of the package)."""
    from harness.export.pipeline import export
    package = folder / "GridSync"
    shutil.copytree(ROOT / "modelica" / "GridSync", package)
    text = (Path(__file__).parent / "models" / "VendorVSC.mo").read_text()
    (package / "VendorVSC.mo").write_text(text.replace("within ;", "within GridSync;", 1))
    return export(package, "GridSync.VendorVSC", folder / "VendorVSC.fmu")
