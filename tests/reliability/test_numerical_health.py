"""Numerical health: a non-finite value stops the run naming the variable and the time; a PLL
frequency the communication step cannot resolve is `numerically unstable`, not a loss of
synchronism."""
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cfmu import c_fmu
from harness.analysis.verdicts import NUMERICALLY_UNSTABLE, unresolved_frequency
from harness.cli import main

ROOT = Path(__file__).resolve().parents[2]

NAN_BODY = r"""
static void on_exit_init(M *m) { V(y) = 0.0; }
static void on_step(M *m, double t, double h) { V(y) = t + h >= V(t_nan) - 1e-12 ? NAN : t + h; }
"""


def cosim(capsys, *argv):
    status = main([str(a) for a in argv])
    return status, capsys.readouterr().err


def test_nan_stops_the_run_naming_variable_and_time(tmp_path, capsys):
    fmu = c_fmu(tmp_path / "Nan.fmu", [("t_nan", "parameter", 0.25), ("y", "output", 0.0)],
                NAN_BODY, identifier="nan_source")
    scenario = tmp_path / "nan.toml"
    scenario.write_text(f'[[components]]\nname = "src"\nfmu = "{fmu.as_posix()}"\n'
                        '[simulation]\nstop = 0.5\nstep = 0.01\ninitialization = "none"\n')
    out = tmp_path / "out"
    status, err = cosim(capsys, "run", scenario, "--out", out, "--quiet")
    assert status == 2
    assert "Traceback" not in err
    assert f"{scenario}: run failed: src.y = nan at t = 0.25 s: a non-finite value" in err
    assert "smaller simulation.step" in err
    # every row before the bad point is kept, none after it
    df = pd.read_csv(out / "results.csv")
    np.testing.assert_allclose(df["time"], np.arange(25) * 0.01, atol=1e-12)
    assert np.all(np.isfinite(df["src.y"]))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert "src.y = nan at t = 0.25 s" in summary["error"]
    assert summary["rows"] == 25
    assert "25 rows up to t = 0.24 s" in err


@pytest.mark.parametrize("step", [50e-6, 1e-3])
def test_the_bound_is_half_a_turn_per_step(step):
    """|f| = 1/(2 h) advances the frame by exactly pi per step: still resolved; beyond: not."""
    t = np.arange(100) * step
    bound = 1.0 / (2.0 * step)
    ok = np.full(100, bound)
    assert unresolved_frequency(t, ok, step) is None
    assert unresolved_frequency(t, -ok, step) is None
    bad = np.where(t >= 50 * step, 1.01 * bound, 3.0)
    found = unresolved_frequency(t, -bad, step)
    assert found["time_s"] == pytest.approx(50 * step)
    assert found["bound_hz"] == bound
    assert found["freq_dev_hz"] == pytest.approx(-1.01 * bound)
    assert f"{bound:.4g} Hz" in found["reason"] and "smaller simulation.step" in found["advice"]


def test_a_slip_far_below_the_bound_is_not_flagged():
    """A PLL slipping at 50 Hz (a fast loss of synchronism) is physics, not the step."""
    t = np.arange(2000) * 50e-6
    assert unresolved_frequency(t, np.full_like(t, 50.0), 50e-6) is None


@pytest.mark.skipif(not (ROOT / "fmus" / "VSC.fmu").is_file(), reason="committed FMUs not built")
def test_stiff_pll_gain_on_case_a_is_numerically_unstable(tmp_path, capsys):
    """kp = 1e7 rad/s per p.u.: the linearized PLL pole is at -kp |U| ~ -1e7 1/s, far outside
    RK4's stability interval (|lambda h| < 2.79) at h = 50 us; the angle runs away at MHz."""
    out = tmp_path / "kp"
    status, err = cosim(capsys, "run", ROOT / "scenarios" / "case_a_ffc.toml", "--out", out,
                        "--set", "converters.vsc1.kp=1e7", "--set", "simulation.stop=0.3")
    assert status == 0, err
    summary = json.loads((out / "summary.json").read_text())
    v = summary["verdicts"]["vsc1"]
    assert v["fault"]["verdict"] == NUMERICALLY_UNSTABLE
    assert "loss of synchronism" not in json.dumps(v) and "loss of synchronism" not in err
    assert v["numerically_unstable"]["bound_hz"] == pytest.approx(1e4)
    assert abs(v["numerically_unstable"]["peak_freq_dev_hz"]) > 1e5
    assert "vsc1: during the fault: numerically unstable" in err
    assert "exceeds 1/(2 step) = 1e+04 Hz" in err and "smaller simulation.step" in err
    # the rows are all there (the values are finite, only meaningless)
    df = pd.read_csv(out / "results.csv")
    assert len(df) == round(0.3 / 1e-4) + 1
    assert math.isfinite(df["vsc1.f_pll"].abs().max())


def test_check_finite_names_the_first_bad_entry():
    from harness.master.health import NonFiniteError, check_finite
    labels = ["a.x", "b.y", "c.z"]
    check_finite(np.array([1e300, -1e300, 1e300]), labels, 0.0)     # huge but finite: fine
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(NonFiniteError, match=rf"^b\.y = {bad!r} at t = 0\.125 s: a non-finite"):
            check_finite(np.array([1.0, bad, np.nan]), labels, 0.125)


@pytest.mark.skipif(not (ROOT / "fmus" / "VSC.fmu").is_file(), reason="committed FMUs not built")
def test_report_recomputes_the_same_verdict(tmp_path, capsys):
    """`cosim report` on a summary without verdicts recomputes them with the run's step."""
    out = tmp_path / "kp"
    status, err = cosim(capsys, "run", ROOT / "scenarios" / "case_a_ffc.toml", "--out", out,
                        "--quiet", "--set", "converters.vsc1.kp=1e7", "--set", "simulation.stop=0.3")
    assert status == 0, err
    summary = json.loads((out / "summary.json").read_text())
    del summary["verdicts"]
    (out / "summary.json").write_text(json.dumps(summary))
    status, err = cosim(capsys, "report", out, "-o", tmp_path / "r.md")
    assert status == 0, err
    text = (tmp_path / "r.md").read_text()
    assert "| vsc1 | fault | **numerically unstable** | - |" in text
    assert "loss of synchronism" not in text
