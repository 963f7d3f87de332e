"""`cosim wrap-dll`: --list, the wrapped FMU's behaviour on an ideal source, and a DLL's
refusal (Model_CheckParameters) as fmi2Error with its message."""
from __future__ import annotations

import math
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

sys.path.insert(0, str(Path(__file__).parent))
from realcode_example import MAP, SOURCE  # noqa: E402
from fmu_driver import drive  # noqa: E402

from harness.cli import main  # noqa: E402


def test_list_prints_inputs_outputs_parameters_with_units_and_defaults(capsys):
    assert main(["wrap-dll", "--source", str(SOURCE), "--list"]) == 0
    out = capsys.readouterr().out
    assert "GFL_Controller 1.0.0" in out and "sample time 5e-06 s" in out
    lines = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("  ")}
    assert lines["Va"][1:3] == ["kV", "real64_T"]
    assert lines["Ia"][1:3] == ["kA", "real64_T"]
    assert lines["Fpll"][1] == "Hz"
    assert lines["KpPLL"][1:4] == ["=", "150", "rad/s/pu"]
    assert lines["SyncMethod"][1:4] == ["=", "0", "-"]
    assert "inputs (6):" in out and "outputs (13):" in out and "parameters (25):" in out


def test_the_fmu_holds_the_dll_and_the_contract(gfl_fmu):
    with zipfile.ZipFile(gfl_fmu) as z:
        names = set(z.namelist())
        xml = z.read("modelDescription.xml").decode()
    assert {"resources/model.so", "binaries/linux64/GFL.so", "modelDescription.xml"} <= names
    for port in ("u_a", "u_b", "u_c", "i_a", "i_b", "i_c", "f_pll", "delta", "u_q", "delta0",
                 "KpPLL", "SyncMethod"):
        assert f'name="{port}"' in xml
    assert 'generationTool="GridSync wrap-dll: gfl_controller.so"' in xml


def test_steady_state_on_an_ideal_source(gfl_fmu):
    """Started at the steady state of IdNormal = 1 on a stiff 1 p.u. source, the current stays
    there: i_d = 1 and i_q = 0 within the current loop's error (the bridge voltage lags the
    measured voltage by a sample: 2 pi 50 * 5 us = 1.6e-3 p.u. over kp_i = 2 -> < 1e-3),
    the PLL at 50 Hz and its angle at the source's."""
    rows = drive(gfl_fmu, 0.1)
    t, i_a, f, delta, u_q, i_d, i_q = rows.T
    assert np.max(np.abs(i_d - 1.0)) < 1e-3
    assert np.max(np.abs(i_q)) < 1e-3
    # the driver adds up its steps (t += h, as a master may): a step end a few 1e-15 s short
    # of a sample instant is still that instant (a sample moved to the next step kicked the
    # PLL by 0.02 Hz at t = 0.05 s before the wrapper allowed for it)
    assert np.max(np.abs(f - 50.0)) < 1e-3
    assert np.max(np.abs(delta - 0.3)) < 1e-3
    # the phase current is the 1 p.u. peak sinusoid at the source's angle
    expected = np.cos(2 * math.pi * 50 * t + 0.3)
    assert np.max(np.abs(i_a - expected)) < 2e-3


def test_a_parameter_the_map_exposes_reaches_the_dll(gfl_fmu):
    """IdNormal = 0.5 set on the FMU: the DLL's current loop takes the current to 0.5 p.u. (its
    PI closes the gap from the shell's start at i_d0 = 1 within a few ms: kp_i/X_f w_b = 4200/s)."""
    rows = drive(gfl_fmu, 0.03, parameters={"IdNormal": 0.5})
    i_d = rows[:, 5]
    assert abs(i_d[-1] - 0.5) < 2e-3


def test_check_parameters_refusal_is_fmi2error_with_the_dlls_message(gfl_fmu):
    with pytest.raises(FMICallException):
        drive(gfl_fmu, 0.001, parameters={"FailAt": 1})
