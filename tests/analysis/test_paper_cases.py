"""The paper's cases end to end: `cosim run` on the committed scenarios and FMUs, judged by the
analysis, and the co-simulation against the monolithic reference (issue 5's "must show")."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from harness.powersystem import operating as network
from harness.analysis import compare, verdicts
from harness.cli import main
from harness.scenario.powersystem import power_system_of

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
FMUS = ROOT / "fmus"

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not (FMUS / "VSC.fmu").exists() or not (SCENARIOS / "case_b_srf.toml").exists(),
                       reason="needs the committed FMUs and scenarios"),
]


def _run(out: Path, scenario: str, *sets: str) -> Path:
    args = ["run", str(SCENARIOS / scenario), "--out", str(out), "--quiet"]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0, f"cosim run {scenario} failed"
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each paper scenario run once for the module, lazily."""
    done: dict[str, Path] = {}

    def get(name: str) -> Path:
        if not (SCENARIOS / f"{name}.toml").exists():
            pytest.skip(f"scenarios/{name}.toml is not in this tree")
        if name not in done:
            done[name] = _run(tmp_path_factory.mktemp(name), f"{name}.toml")
        return done[name]
    return get


def _verdicts(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())["verdicts"]


def test_theoretical_offsets_from_the_scenarios():
    from harness.scenario.load import load
    from harness.scenario.powersystem import power_system
    tol = 5e-4          # Table II prints 4 decimals; the line data are rounded in the paper
    a, _ = power_system(load(SCENARIOS / "case_a_srf.toml").model)
    b, _ = power_system(load(SCENARIOS / "case_b_srf.toml").model)
    assert abs(network.offset_terms(a, "fault")[0]) == pytest.approx(0.1029, abs=tol)
    a_b = network.offset_terms(b, "fault")
    assert abs(a_b[0]) == pytest.approx(0.1039, abs=tol)
    assert abs(a_b[1]) == pytest.approx(0.1133, abs=tol)


@pytest.mark.parametrize("case", ["case_a_srf", "case_b_srf"])
def test_srf_pll_loses_synchronism_in_the_fault_and_resynchronizes(runs, case):
    for name, v in _verdicts(runs(case)).items():
        assert v["fault"]["verdict"] == verdicts.LOSS_OF_SYNCHRONISM, name
        assert v["fault"]["slips"] >= 1, name
        assert v["post_fault"]["verdict"] == verdicts.SYNCHRONIZED, name


@pytest.mark.parametrize("case, tolerance", [("case_a_ffc", 0.05), ("case_b_ffc", 0.10)])
def test_ffc_pll_synchronizes_before_clearance_with_a_good_estimate(runs, case, tolerance):
    v_all = _verdicts(runs(case))
    for name, v in v_all.items():
        assert v["fault"]["verdict"] == verdicts.SYNCHRONIZED, name
        assert v["a_rel_error"] < tolerance, (name, v["a_hat"], v["a_theory"])
        assert v["post_fault"]["verdict"] == verdicts.SYNCHRONIZED, name


def test_report_of_case_b_ffc_lists_table_ii_beside_the_paper(runs, tmp_path):
    folder = runs("case_b_ffc")
    out = tmp_path / "report.md"
    assert main(["report", str(folder), "-o", str(out)]) == 0
    text = out.read_text()
    v = _verdicts(folder)
    for name, paper in (("vsc1", "| Case B VSC1 | 0.1039 p.u. | 0.1043 p.u. | 0.4 % |"),
                        ("vsc2", "| Case B VSC2 | 0.1133 p.u. | 0.1070 p.u. | 5.6 % |")):
        row = next(line for line in text.splitlines() if line.startswith(f"| {name} | 0."))
        assert f"| {abs(v[name]['a_theory']):.4f} p.u. | {abs(v[name]['a_hat']):.4f} p.u. |" in row
        assert row.endswith(paper)
    assert "figures/overview.png)" in text


def test_method_comparison_on_case_a(runs):
    folder = runs("case_a_methods")
    summary = json.loads((folder / "summary.json").read_text())
    by_method = {}
    for case in summary["cases"]:
        sub = json.loads((folder / case["folder"] / "summary.json").read_text())
        method = sub["instances"]["vsc1"]["parameters"]["sync_method"]
        by_method[int(method)] = sub["verdicts"]["vsc1"]
    assert set(by_method) == set(range(6))
    # 1 freezing: locked frequency, wrong angle
    assert by_method[1]["fault"]["verdict"] == verdicts.STATIC_ERROR
    assert abs(by_method[1]["fault"]["final_u_q"]) > 0.05
    # 2 variable-structure PLL: no equilibrium, still slipping when the fault ends
    assert by_method[2]["fault"]["verdict"] == verdicts.LOSS_OF_SYNCHRONISM
    # 3 adaptive current injection and 4 PLL-frequency active current synchronize
    assert by_method[3]["fault"]["verdict"] == verdicts.SYNCHRONIZED
    assert by_method[4]["fault"]["verdict"] == verdicts.SYNCHRONIZED
    # 0 and 5 as in their own scenarios
    assert by_method[0]["fault"]["verdict"] == verdicts.LOSS_OF_SYNCHRONISM
    assert by_method[5]["fault"]["verdict"] == verdicts.SYNCHRONIZED
    # one overlay figure of all six runs (Fig. 15), and the report lists every case
    assert (folder / "sweep_vsc1.png").exists()
    out = folder / "report.md"
    assert main(["report", str(folder), "-o", str(out)]) == 0
    text = out.read_text()
    assert "](sweep_vsc1.png)" in text
    for case in summary["cases"]:
        v = case["verdicts"]["vsc1"]
        assert f"| {case['label']} | vsc1 | {v['fault']['verdict']} | {v['post_fault']['verdict']} |" in text


STEPS_US = (200, 100, 50)


@pytest.fixture(scope="module")
def case_b_steps(tmp_path_factory):
    """Case B SRF at each step with the default linear input extrapolation."""
    base = tmp_path_factory.mktemp("case_b_steps")
    return {h: _run(base / f"h{h}", "case_b_srf.toml", f"simulation.step={h}e-6") for h in STEPS_US}


@pytest.fixture(scope="module")
def case_b_held_steps(tmp_path_factory):
    """The same with the inputs held over each step."""
    base = tmp_path_factory.mktemp("case_b_held_steps")
    return {h: _run(base / f"h{h}", "case_b_srf.toml", f"simulation.step={h}e-6",
                    "simulation.input_extrapolation=hold") for h in STEPS_US}


@pytest.fixture(scope="module")
def case_b_errors(case_b_steps):
    table = compare.error_table(list(case_b_steps.values()), power_system_of,
                                SCENARIOS / "case_b_srf.toml")
    print("\n" + table.to_string(index=False))
    return table


@pytest.fixture(scope="module")
def case_b_held_errors(case_b_held_steps):
    table = compare.error_table(list(case_b_held_steps.values()), power_system_of,
                                SCENARIOS / "case_b_srf.toml")
    print("\n" + table.to_string(index=False))
    return table


def test_cosimulation_is_exactly_the_held_input_scheme(case_b_held_steps):
    # the reference emulating Gauss-Seidel with inputs held over 200 us: what is left is the
    # FMUs' own integration inside a step (measured 1e-10 rad; 2.5e-6 rad with an earlier RK4
    # build), while a master or FMU defect (a delay, a wrong order, a missed event) shows as
    # 1e-3 rad or more: 1e-5 rad and 1e-3 Hz separate the two
    folder = case_b_held_steps[200]
    emu, names = compare.reference_for(folder, power_system_of, SCENARIOS / "case_b_srf.toml",
                                       hold=200e-6)
    err = compare.trajectory_errors(pd.read_csv(folder / "results.csv"), emu, names)
    print("\n" + err.to_string())
    for name in names:
        assert err.loc[f"{name}.delta", "max_abs"] < 1e-5
        assert err.loc[f"{name}.f_pll", "max_abs"] < 1e-3


def test_held_input_error_shrinks_at_least_linearly(case_b_held_errors):
    # Gauss-Seidel with inputs held over the step is first order: halving the step must halve
    # the error; the observed order may fall short of 1 by pre-asymptotic effects, allow 10 %
    for var, g in case_b_held_errors.groupby("variable"):
        errs = g.sort_values("step_us", ascending=False)["max_abs"].tolist()
        orders = compare.convergence_orders(errs, list(STEPS_US))
        assert all(p >= 0.9 for p in orders), (var, errs, orders)


def test_cosimulation_f_pll_within_half_a_hertz_at_50_us(case_b_errors):
    # linear input extrapolation (FMI 2.0 input/output derivatives): measured 0.023 Hz at 50 us
    # (held inputs: 5.2 Hz)
    at50 = case_b_errors[(case_b_errors["step_us"] == 50)
                         & case_b_errors["variable"].str.endswith(".f_pll")]
    assert (at50["max_abs"] < 0.5).all(), at50.to_string()


def test_extrapolated_inputs_converge_at_second_order(case_b_errors, case_b_held_errors):
    # measured order 2.07 from 100 to 50 us and 2.03 from 50 to 25 us (f_pll and delta, both
    # converters): the asymptotic order is 2; 1.8 allows the same 10 % as the first-order test.
    # From 200 to 100 us the error does not shrink (0.068 -> 0.097 Hz): the scheme itself does
    # that on this system (the reference's hold_order=1 emulation patched to use exact slopes
    # equals the co-simulation to 5e-8), so 200 us is only held to be far below the held error
    for var, g in case_b_errors.groupby("variable"):
        errs = g.sort_values("step_us", ascending=False)["max_abs"].tolist()
        orders = compare.convergence_orders(errs[1:], list(STEPS_US[1:]))
        assert all(p >= 1.8 for p in orders), (var, errs, orders)
        held = case_b_held_errors[case_b_held_errors["variable"] == var]
        held = held.sort_values("step_us", ascending=False)["max_abs"].tolist()
        # at least 50 times smaller than held inputs at every step (measured 100 to 300)
        assert all(e < h / 50 for e, h in zip(errs, held)), (var, errs, held)


def test_report_tabulates_the_errors_against_the_reference(case_b_steps, case_b_errors, tmp_path):
    out = tmp_path / "report.md"
    args = ["report", *(str(case_b_steps[h]) for h in STEPS_US), "--reference", "-o", str(out)]
    assert main(args) == 0
    text = out.read_text()
    assert "## Co-simulation against the monolithic reference" in text
    for _, r in case_b_errors.iterrows():
        assert f"| {r['step_us']:g} | {r['variable']} | {r['max_abs']:.4g} |" in text


def test_cosim_compare_prints_the_error_table(case_b_steps, case_b_errors, capsys, tmp_path):
    """`cosim compare` (the application layer) gives the table the analysis computes; a folder
    that is no run is refused with exit 2 and its name."""
    folders = [str(case_b_steps[h]) for h in STEPS_US]
    assert main(["compare", *folders]) == 0
    printed = {}
    for line in capsys.readouterr().out.splitlines():
        cells = line.replace("|", " ").split()
        if len(cells) >= 3 and "." in cells[1] and cells[1].split(".")[-1] in ("f_pll", "delta"):
            printed[(float(cells[0]), cells[1])] = float(cells[2])
    expected = {(float(r["step_us"]), r["variable"]): r["max_abs"] for _, r in case_b_errors.iterrows()}
    assert printed.keys() == expected.keys()
    for key, value in expected.items():          # printed to 4 significant digits at least
        assert printed[key] == pytest.approx(value, rel=1e-3)
    assert main(["compare", str(tmp_path)]) == 2
    assert f"{tmp_path}: no summary.json" in capsys.readouterr().err
