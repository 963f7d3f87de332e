"""The exported Case A archive runs in another master, libcosim (libcosimpy), with the same result
as GridSync run with libcosim's algorithm: Jacobi coupling, inputs held over a step, same step."""
import os
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.cli import main

libcosimpy = pytest.importorskip("libcosimpy", reason="libcosimpy is installed with the [interop] extra")
ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "case_a_srf.toml"


def run_libcosim(archive: Path, steps: int) -> np.ndarray:
    """f_pll and u_q of vsc1 after every step, stepping libcosim's fixed-step execution."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(archive))
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(index["vsc1"])}
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    wanted = [refs["f_pll"], refs["u_q"]]
    rows = []
    for _ in range(steps):
        assert ex.step()
        rows.append(observer.last_real_values(index["vsc1"], wanted))
    return np.array(rows)


def test_case_a_in_libcosim_matches_gridsync_jacobi(tmp_path):
    archive = tmp_path / "case_a.ssp"
    assert main(["ssp", "export", str(SCENARIO), "-o", str(archive)]) == 0
    runs = {}
    for name, coupling in (("jacobi", "jacobi"), ("gauss-seidel", "gauss-seidel")):
        out = tmp_path / name
        assert main(["run", str(archive), "--out", str(out), "--quiet",
                     "--set", f'simulation.coupling="{coupling}"',
                     "--set", 'simulation.input_extrapolation="hold"']) == 0
        runs[name] = pd.read_csv(out / "results.csv")
    gs = runs["jacobi"]
    # rows every 100 us, libcosim steps every 50 us: libcosim's step k ends at (k + 1) * 50 us
    steps = round(1.2 / 50e-6)
    lc = run_libcosim(archive, steps)[1::2]
    assert len(lc) == len(gs) - 1
    f_gs, uq_gs = gs["vsc1.f_pll"].to_numpy()[1:], gs["vsc1.u_q"].to_numpy()[1:]
    # The same FMUs under the same algorithm. What remains is time arithmetic: libcosim counts
    # integer nanoseconds, GridSync t0 + k*h in double, so the FMUs' sample instants differ in
    # the last bits and the five pole slips amplify that (measured 2.3e-11 Hz, 1e-12 p.u.).
    # 1e-8 Hz / 1e-9 p.u. is a few hundred times that, and a million times below the
    # difference between the coupling schemes checked next.
    np.testing.assert_allclose(lc[:, 0], f_gs, rtol=0, atol=1e-8)
    np.testing.assert_allclose(lc[:, 1], uq_gs, rtol=0, atol=1e-9)
    # the comparison can tell schemes apart: Gauss-Seidel differs from libcosim by far more
    f_seidel = runs["gauss-seidel"]["vsc1.f_pll"].to_numpy()[1:]
    assert np.max(np.abs(f_seidel - lc[:, 0])) > 1e-3
    # and the run is the paper's: the SRF-PLL slips in the fault (mean frequency far below 50 Hz)
    t = gs["time"].to_numpy()[1:]
    assert np.mean(lc[(t > 0.25) & (t < 0.7), 0]) < 45
