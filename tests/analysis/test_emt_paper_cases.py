"""The paper's cases in EMT, end to end (`cosim run --set simulation.domain="emt"` on the
committed EMT FMUs), judged by the analysis: the verdicts of Fig. 13-14, Table II within 5 %
of the true offsets, the EMT run against the phasor run in the steady windows, and an `ag`
fault's negative sequence in summary.json. Skipped until the EMT FMUs are committed."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from harness.analysis.domains import ANGLE_TOL, U_REL_TOL, compare_domains
from harness.analysis.verdicts import LOSS_OF_SYNCHRONISM, SYNCHRONIZED, assess
from harness.cli import main
from harness.scenario.load import load
from harness.scenario.powersystem import power_system, power_system_of

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
EMT = 'simulation.domain="emt"'
#: the issue's criterion for the EMT runs' FFC estimates (the paper's own: 2.8 / 0.4 / 5.6 %)
TABLE_II_TOL = 0.05

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not all((ROOT / "fmus" / f).exists() for f in
                               ("EMT_Grid.fmu", "EMT_VSC.fmu", "EMT_CollectorNetwork_N1.fmu")),
                       reason="needs the committed EMT FMUs"),
]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each (scenario, domain) run once for the module, lazily."""
    done: dict[tuple[str, str], Path] = {}

    def get(scenario: Path, domain: str) -> Path:
        key = (str(scenario), domain)
        if key not in done:
            out = tmp_path_factory.mktemp(f"{scenario.stem}_{domain}")
            args = ["run", str(scenario), "--out", str(out), "--quiet"]
            if domain == "emt":
                args += ["--set", EMT]
            assert main(args) == 0, f"cosim run {scenario.name} in {domain} failed"
            done[key] = out
        return done[key]
    return get


def _verdicts(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())["verdicts"]


def test_case_a_in_emt_srf_loses_synchronism_ffc_resynchronizes_in_the_fault(runs):
    srf = _verdicts(runs(SCENARIOS / "case_a_srf.toml", "emt"))["vsc1"]
    ffc = _verdicts(runs(SCENARIOS / "case_a_ffc.toml", "emt"))["vsc1"]
    assert srf["fault"]["verdict"] == LOSS_OF_SYNCHRONISM
    assert ffc["fault"]["verdict"] == SYNCHRONIZED
    seq = ffc["sequences"]
    assert seq["pre_fault"]["u_neg"] < 1e-3          # balanced: the EMT run starts in steady state


def test_case_a_in_emt_ffc_locks_after_clearance(runs):
    ffc = _verdicts(runs(SCENARIOS / "case_a_ffc.toml", "emt"))["vsc1"]
    assert ffc["post_fault"]["verdict"] == SYNCHRONIZED


@pytest.mark.parametrize("scenario", ["case_a_ffc.toml", "case_b_ffc.toml"])
def test_table_ii_from_emt_runs_within_5_percent(runs, scenario):
    """Each estimate against the offset term of its own estimation window (eq. 12 at the run's
    PLL angles, `harness/analysis/ffc_window.py`). For Case A's converter alone that is eq. 12
    itself; Case B's two converters slip as a coherent group about 0.04 rad apart, which turns
    each one's mutual term: their eq. 12 errors, 4.6 % and 6.1 % in EMT, are 5.6 % and 5.2 % in
    the phasor runs too, and against their windows' terms both domains are within 1.5 %."""
    emt = _verdicts(runs(SCENARIOS / scenario, "emt"))
    phasor = _verdicts(runs(SCENARIOS / scenario, "phasor"))
    for name, v in emt.items():
        print(f"{scenario} {name}: eq. 12 {v['a_theory']:+.4f}, window {v.get('a_window')}, "
              f"EMT {v.get('a_hat')} ({v.get('a_rel_error_eq12', v.get('a_rel_error'))}, window "
              f"{v.get('a_rel_error_window')}), phasor {phasor[name].get('a_hat')} "
              f"(window {phasor[name].get('a_rel_error_window')})")
    for name, v in emt.items():
        error = v.get("a_rel_error_window")
        assert error is not None, f"{name}: the FFC did not switch on in EMT"
        assert error < TABLE_II_TOL, name
        assert phasor[name]["a_rel_error_window"] < TABLE_II_TOL, name
        if len(emt) == 1:        # alone: the window's term is eq. 12 with no other frame
            assert v["a_window"] == pytest.approx(v["a_theory"], abs=1e-12)
            assert v["a_rel_error"] < TABLE_II_TOL


def _domains(runs) -> dict:
    scenario = SCENARIOS / "case_a_ffc.toml"
    emt = pd.read_csv(runs(scenario, "emt") / "results.csv")
    phasor = pd.read_csv(runs(scenario, "phasor") / "results.csv")
    got = compare_domains(emt, phasor, power_system_of(scenario))["vsc1"]
    print(got)
    return got


@pytest.mark.parametrize("window", ["pre_fault", "post_fault"])
def test_emt_agrees_with_phasor_before_the_fault_and_after_clearance(runs, window):
    r = _domains(runs)[window]
    assert r.get("ok"), r


def test_late_in_case_as_fault_the_plls_are_still_settling(runs):
    # 0.3 s after the FFC switched on the compensated PLL (150 + 2500/s times U_g = 0.05) is
    # still in its lightly damped settling (0.13 Hz off in EMT): no steady state to compare
    r = _domains(runs)["fault"]
    assert "still settling" in r["skipped"], r


def test_late_in_a_long_ffc_fault_each_domain_sits_at_its_estimates_equilibrium(tmp_path):
    """Case A with the fault held to 1.8 s, so that both compensated PLLs settle. The angle is
    then the equilibrium of -U_g sin(delta) + a = a_hat: the two domains' estimates differ by
    1.6e-4 p.u., which puts the angles 0.003 rad apart at 20 rad/p.u. (1.1e-3 p.u. and 0.021 rad
    while the EMT source's damper was R_p alone across its inductance, whose resistance at the
    slip frequency is not the 50 Hz one, modelica/README.md); the angles agree within 0.01 rad,
    and so does what is left for one estimate (measured 0.0056 and 0.0024 rad)."""
    out = {}
    for domain in ("emt", "phasor"):
        out[domain] = tmp_path / domain
        args = ["run", str(SCENARIOS / "case_a_ffc.toml"), "--out", str(out[domain]), "--quiet",
                "--set", "grid.fault.clear=1.8", "--set", "simulation.stop=1.8"]
        assert main(args + (["--set", EMT] if domain == "emt" else [])) == 0
    power = power_system(load(SCENARIOS / "case_a_ffc.toml", ["grid.fault.clear=1.8"]).model)[0]
    got = compare_domains(pd.read_csv(out["emt"] / "results.csv"),
                          pd.read_csv(out["phasor"] / "results.csv"), power)["vsc1"]["fault"]
    print(got)
    assert got["ok"], got
    assert got["u_rel"] < U_REL_TOL
    assert got["angle"] < ANGLE_TOL
    assert got["angle_same_estimate"] < ANGLE_TOL


def test_case_a_with_an_ag_fault_end_to_end(tmp_path):
    text = (SCENARIOS / "case_a_ffc.toml").read_text()
    assert "residual = 0.05" in text
    scenario = tmp_path / "case_a_ag.toml"
    # the domain in the file: a phasor reading of it (power_system_of) refuses an 'ag' fault
    assert "\n[simulation]\n" in text
    scenario.write_text(text.replace("residual = 0.05", 'type = "ag"\nr_ohm = 1.0')
                        .replace("\n[simulation]\n", '\n[simulation]\ndomain = "emt"\n'))
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    v = summary["verdicts"]["vsc1"]
    # a single-phase fault at the GCP: negative sequence at the terminal during the fault only
    # (measured 0.43 p.u. through 1 ohm)
    assert v["sequences"]["fault"]["u_neg"] > 0.2
    assert v["sequences"]["pre_fault"]["u_neg"] < 1e-3
    assert "figures/vsc1_phases.png" in summary["files"]
    # the PLL sees the unbalance as a 100 Hz ripple (measured +-10 Hz in f_pll, +-0.5 p.u. in
    # u_q) and does not slip: locked on the one-cycle means; judged on the instantaneous values
    # (the results without their three-phase columns, as a phasor table) it would not be
    assert v["fault"]["verdict"] == SYNCHRONIZED and v["fault"]["slips"] == 0
    # the FFC-PLL's trigger is not fooled by that ripple crossing its 5 Hz dead zone: nothing
    # slips, so its feed-forward never switches on
    assert v.get("ffc_on_time_s") is None
    assert abs(v["fault"]["peak_freq_dev_hz"]) > 5
    df = pd.read_csv(out / "results.csv")
    bare = df.drop(columns=[c for c in df.columns if re.search(r"_[abc](\[\d+\])?$", c)])
    power = power_system_of(scenario)
    assert assess(bare, power, ["vsc1"])["vsc1"]["fault"]["verdict"] != SYNCHRONIZED


def test_the_six_methods_in_emt_get_the_phasor_verdicts(tmp_path):
    # paper Fig. 15 in EMT: each method's verdicts in both windows as its phasor baseline's
    out = tmp_path / "methods"
    assert main(["run", str(SCENARIOS / "case_a_methods.toml"), "--out", str(out), "--quiet",
                 "--set", EMT]) == 0
    cases = json.loads((out / "summary.json").read_text())["cases"]
    assert len(cases) == 6
    for case in cases:
        baseline = ROOT / "tests" / "baselines" / f"case_a_methods__{case['folder']}.json"
        want = json.loads(baseline.read_text())["verdicts"]["vsc1"]
        got = case["verdicts"]["vsc1"]
        for window in ("fault", "post_fault"):
            assert got[window]["verdict"] == want[window]["verdict"], (case["label"], window)
