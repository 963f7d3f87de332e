"""The example user converter GridSync.Examples.VSC_LPF_PLL (a block diagram of
GridSync.Blocks: SRF-PLL with a first-order low-pass filter, T_lpf = 2 ms, on u_q)
against the reference VSC in Case A (scenarios/case_a_srf.toml), run through the
normal scenario key `fmu = ...` of the converter.

Same verdicts: during the 0.05 p.u. dip there is no equilibrium (|a| = 0.103 p.u. >
the residual voltage), whatever the loop filter, so both PLLs lose synchronism
(5 slips; measured fault-window peak deviation -22.5 Hz reference, -22.1 Hz filtered)
and both resynchronize after clearance.

The lag's effect, by hand: at the fault instant t = 0.2 s u_q jumps from 0 to
u_q+ = 0.335 p.u. (the currents have not moved yet). The reference PLL's frequency
f - f_nom = (kp u_q + x)/(2 pi) jumps with it, by kp u_q+/(2 pi) = 8.0 Hz (x is a
state: continuous). The filtered PLL sees uq_f, a state too, so its frequency does
not jump at all; over the next 0.5 ms uq_f <= u_q+ (1 - exp(-0.5/2)) = 0.074 p.u.
(u_q only falls from u_q+ as the currents respond) and the integrator adds at most
ki u_q+ 0.5 ms/(2 pi) = 0.07 Hz, so |f - f_nom| <= (150*0.074 + 2500*0.335*5e-4)/(2 pi)
= 1.84 Hz there (measured 0.42 Hz), instead of the reference's 8 Hz kick. After a
few filter time constants the two agree (measured -3.10 vs -3.07 Hz at 0.21 s) and
the slip is the same; the filter also lowers the post-clearance peak (measured
-46.2 Hz reference, -38.8 Hz filtered).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import fmpy
import pandas as pd
import pytest
from fmpy.validation import validate_fmu

from harness.cli import main

ROOT = Path(__file__).resolve().parents[2]
KP, KI = 150.0, 2500.0


@pytest.fixture(scope="module")
def example_fmu(tmp_path_factory):
    from harness.export.pipeline import export
    out = tmp_path_factory.mktemp("example") / "VSC_LPF_PLL.fmu"
    return export(ROOT / "modelica" / "GridSync", "GridSync.Examples.VSC_LPF_PLL", out)


@pytest.fixture(scope="module")
def case_a(tmp_path_factory, example_fmu):
    if not (ROOT / "fmus" / "VSC.fmu").is_file():
        pytest.skip("committed FMUs not built yet")
    folder = tmp_path_factory.mktemp("case_a")
    reference = (ROOT / "scenarios" / "case_a_srf.toml").read_text()
    assert 'sync_method = "srf"\n' in reference
    # the example has no sync_method parameter: the key is replaced by the FMU's path
    example = reference.replace('sync_method = "srf"\n', f'fmu = "{example_fmu.as_posix()}"\n')
    out = {}
    for name, text in (("reference", reference), ("example", example)):
        scenario = folder / f"{name}.toml"
        scenario.write_text(text)
        assert main(["run", str(scenario), "--out", str(folder / name), "--quiet"]) == 0
        summary = json.loads((folder / name / "summary.json").read_text())
        out[name] = (summary, pd.read_csv(folder / name / "results.csv"))
    return out


def test_example_validates_simulates_and_fits_the_converter_role(example_fmu, capsys):
    assert validate_fmu(str(example_fmu)) == []
    res = fmpy.simulate_fmu(str(example_fmu), stop_time=0.05)
    # on its default 1 + 0j terminal voltage, at rest: 50 Hz, i = 1 + 0j
    assert res["f_pll"][-1] == pytest.approx(50.0, abs=1e-12)
    assert res["i_re"][-1] == pytest.approx(1.0, abs=1e-12)
    assert main(["check", str(example_fmu), "--role", "converter"]) == 0
    assert "fits the converter role" in capsys.readouterr().out


def test_same_verdicts_as_the_reference_vsc(case_a):
    (ref, _), (ex, _) = case_a["reference"], case_a["example"]
    assert ex["instances"]["vsc1"]["fmu"].endswith("VSC_LPF_PLL.fmu")
    r, e = ref["verdicts"]["vsc1"], ex["verdicts"]["vsc1"]
    assert r["equilibrium_exists"] is False and e["equilibrium_exists"] is False
    for window in ("fault", "post_fault"):
        assert e[window]["verdict"] == r[window]["verdict"], window
    assert r["fault"]["verdict"] == "loss of synchronism"
    assert r["post_fault"]["verdict"] == "synchronized"
    assert e["fault"]["slips"] == r["fault"]["slips"]


def test_the_filter_removes_the_frequency_kick_at_the_fault(case_a):
    (_, ref), (_, ex) = case_a["reference"], case_a["example"]
    at = (ref["time"] - 0.2).abs().idxmin()
    assert ref["time"][at] == pytest.approx(0.2, abs=1e-12)
    uq_plus = ref["vsc1.u_q"][at]
    assert ex["vsc1.u_q"][at] == pytest.approx(uq_plus, abs=1e-12)       # same jump of u_q
    assert uq_plus == pytest.approx(0.335, abs=1e-3)
    # reference: the proportional path passes the jump at once
    assert ref["vsc1.f_pll"][at] - 50 == pytest.approx(KP * uq_plus / (2 * math.pi), rel=1e-9)
    # filtered: no jump, and the bound derived in the module docstring over 0.5 ms
    assert abs(ex["vsc1.f_pll"][at] - 50) < 1e-9
    window = (ex["time"] >= 0.2) & (ex["time"] <= 0.2005 + 1e-9)
    bound = (KP * uq_plus * (1 - math.exp(-0.5 / 2.0)) + KI * uq_plus * 5e-4) / (2 * math.pi)
    assert bound == pytest.approx(1.84, abs=0.01)
    assert (ex["vsc1.f_pll"][window] - 50).abs().max() <= bound
    assert (ref["vsc1.f_pll"][window] - 50).abs().max() >= 7.9
