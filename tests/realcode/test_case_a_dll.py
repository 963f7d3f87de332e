"""The wrapped test controller in Case A EMT, as a vendor converter of the scenario (process
isolation by default): the reference VSC's verdicts, its trajectories within a stated
tolerance, a Model_CheckParameters refusal with its message, a crash with exit 3 and its rows."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from realcode_example import SCENARIO  # noqa: E402

from harness.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
EMT = "simulation.domain=\"emt\""


def dll_scenario(folder: Path, fmu: Path) -> Path:
    """scenarios/realcode/case_a_dll.toml (Case A with the wrapped DLL) running `fmu`."""
    text = SCENARIO.read_text()
    assert 'fmu = "GFL.fmu"' in text
    out = folder / "case_a_dll.toml"
    out.write_text(text.replace('fmu = "GFL.fmu"', f'fmu = "{fmu}"'))
    return out


def test_check_parameters_refusal_ends_the_run_with_the_dlls_message(tmp_path, gfl_fmu, capsys):
    sc = dll_scenario(tmp_path, gfl_fmu)
    rc = main(["run", str(sc), "--quiet", "--set", EMT, "--set", "simulation.stop=0.01",
               "--set", "converters.vsc1.parameters={FailAt=1}", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "Model_CheckParameters returned 2" in err
    assert "parameters refused on request (FailAt = 1)" in err


def test_a_crash_in_model_outputs_is_exit_3_with_the_rows(tmp_path, gfl_fmu, capsys):
    sc = dll_scenario(tmp_path, gfl_fmu)
    out = tmp_path / "o"
    rc = main(["run", str(sc), "--quiet", "--set", EMT, "--set", "simulation.stop=0.12",
               "--set", "converters.vsc1.parameters={FailAt=2}", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 3
    assert "vsc1" in err and "SIGSEGV" in err
    assert "GFL.fmu (DLL gfl_controller.so)" in err             # the instance, the FMU, the DLL
    rows = pd.read_csv(out / "results.csv")
    assert 0.09 < rows["time"].iloc[-1] < 0.1          # the crash is at the sample of t = 0.1 s


#: the runs' figures are not checked here; leaving them out saves a plot per run
NO_FIGURES = 'simulation.output.figures="none"'


@pytest.fixture(scope="module", params=["srf", "ffc"])
def case_a(request, tmp_path_factory, gfl_fmu):
    """Case A in EMT with `method`, once for the module: the EMT reference VSC and the wrapped
    DLL configured alike -> (method, reference run folder, DLL run folder)."""
    method = request.param
    folder = tmp_path_factory.mktemp(f"case_a_{method}")
    ref, dll = folder / "ref", folder / "dll"
    common = ["--quiet", "--set", EMT, "--set", NO_FIGURES,
              "--set", f'converters.vsc1.sync_method="{method}"']
    assert main(["run", str(ROOT / "scenarios" / "case_a_srf.toml"), *common, "--out", str(ref)]) == 0
    assert main(["run", str(dll_scenario(folder, gfl_fmu)), *common, "--out", str(dll)]) == 0
    return method, ref, dll


FAULT_VERDICT = {"srf": "loss of synchronism", "ffc": "synchronized"}


@pytest.mark.slow
def test_case_a_emt_verdicts_match_the_reference_vsc(case_a):
    method, ref, dll = case_a
    a, b = ({phase: (v[phase]["verdict"], v[phase]["slips"]) for phase in ("fault", "post_fault")}
            for v in (json.loads((d / "summary.json").read_text())["verdicts"]["vsc1"]
                      for d in (ref, dll)))
    assert a == b
    assert a["fault"][0] == FAULT_VERDICT[method] and a["post_fault"][0] == "synchronized"


@pytest.mark.slow
def test_case_a_emt_trajectories_match_the_reference_vsc(case_a):
    """Same control laws as the EMT reference VSC: trajectories within 0.01 rad (PLL angle)
    and 0.05 p.u. (currents) over the whole run. The tolerance is the one-sample difference of
    where the two meet the terminal voltage (the DLL's bridge voltage feeds forward the
    measured voltage, one sample old; the reference applies it without delay), which moves the
    ride-through's entry by a sample and kicks the PLL differently for those 5 us; 2e-4 rad
    and 1e-3 p.u. before the fault."""
    _, ref, dll = case_a
    ra, rb = pd.read_csv(ref / "results.csv"), pd.read_csv(dll / "results.csv")
    pre = ra["time"] < 0.2
    for name, whole, before in (("delta", 0.01, 2e-4), ("i_d", 0.05, 1e-3), ("i_q", 0.05, 1e-3)):
        d = np.abs(ra[f"vsc1.{name}"] - rb[f"vsc1.{name}"])
        assert d.max() < whole, name
        assert d[pre].max() < before, name
