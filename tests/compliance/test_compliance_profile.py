"""Compliance checks in a scenario and in a profile file: what is accepted, and the file:line
messages (exit status 2, no result folder) for what is not."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from harness.cli import main
from harness.scenario.compliance import checks, load_profile
from harness.scenario.load import ScenarioError, load

ROOT = Path(__file__).resolve().parents[2]
CASE_A = (ROOT / "scenarios" / "case_a_srf.toml").read_text()
EXAMPLE = ROOT / "scenarios" / "profiles" / "example_grid_code.toml"


def scenario(tmp_path: Path, extra: str, base: str = CASE_A) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(base + "\n" + extra)
    return path


def run_cli(path: Path, tmp_path: Path, capsys) -> tuple[int, str]:
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    if code == 2:
        assert not out.exists(), "a refused scenario must not leave a result folder"
    return code, err


def test_the_example_profile_is_labelled_and_loads():
    profile, text = load_profile(EXAMPLE)
    assert "EXAMPLE" in text and "check" in profile.profile.name.lower()
    assert {c.quantity for c in profile.compliance} == {
        "iq_rise_time_s", "iq_settling_time_s", "k_factor", "p_recovery_time_s",
        "time_to_first_slip_s"}


def test_profile_file_relative_to_the_scenario(tmp_path):
    (tmp_path / "profiles").mkdir()
    shutil.copy(EXAMPLE, tmp_path / "profiles" / "p.toml")
    got = checks(load(scenario(tmp_path, "", base='compliance = "profiles/p.toml"\n' + CASE_A)))
    assert len(got) == 5


def test_inline_checks(tmp_path):
    got = checks(load(scenario(tmp_path, '[[compliance]]\nquantity = "k_factor"\nmin = 2.0\n')))
    assert [(c.quantity, c.min, c.max, c.name) for c in got] == [("k_factor", 2.0, None, None)]


def test_check_without_threshold(tmp_path, capsys):
    path = scenario(tmp_path, '[[compliance]]\nquantity = "k_factor"\n')
    code, err = run_cli(path, tmp_path, capsys)
    line = CASE_A.count("\n") + 2
    assert code == 2 and f"s.toml:{line}:" in err and "needs min and/or max" in err


def test_unknown_quantity_names_the_line_and_the_choices(tmp_path, capsys):
    path = scenario(tmp_path, '[[compliance]]\nquantity = "iq_rise_time"\nmax = 0.03\n')
    code, err = run_cli(path, tmp_path, capsys)
    assert code == 2 and f"s.toml:{CASE_A.count(chr(10)) + 3}:" in err
    assert "iq_rise_time_s" in err and "'iq_rise_time'" in err


def test_missing_profile_file(tmp_path, capsys):
    path = scenario(tmp_path, "", base='compliance = "nowhere.toml"\n' + CASE_A)
    code, err = run_cli(path, tmp_path, capsys)
    assert code == 2 and "nowhere.toml: no such compliance profile" in err and "s.toml:1" in err


def test_bad_key_in_a_profile_names_the_profile_line(tmp_path, capsys):
    (tmp_path / "p.toml").write_text('[[compliance]]\nquantity = "k_factor"\nmin = 2.0\n'
                                     '\n[[compliance]]\nquantity = "k_factor"\nmaximum = 3.0\n')
    path = scenario(tmp_path, "", base='compliance = "p.toml"\n' + CASE_A)
    code, err = run_cli(path, tmp_path, capsys)
    assert code == 2 and "p.toml:7: compliance[1].maximum: unknown key" in err


def test_check_without_fault_needs_a_window(tmp_path, capsys):
    base = CASE_A.replace("[grid.fault]\nstart = 0.2\nclear = 0.7\nresidual = 0.05\n", "")
    assert "[grid.fault]" not in base
    path = scenario(tmp_path, '[[compliance]]\nquantity = "k_factor"\nmin = 2.0\n', base=base)
    code, err = run_cli(path, tmp_path, capsys)
    assert code == 2 and "no [grid.fault] to measure from" in err and "window" in err
    ok = scenario(tmp_path, '[[compliance]]\nquantity = "k_factor"\nmin = 2.0\n'
                            'window = [0.2, 0.7]\n', base=base)
    assert len(checks(load(ok))) == 1


def test_window_must_be_ordered(tmp_path):
    with pytest.raises(ScenarioError, match="window end"):
        load(scenario(tmp_path, '[[compliance]]\nquantity = "k_factor"\nmin = 2.0\n'
                                'window = [0.7, 0.2]\n'))
