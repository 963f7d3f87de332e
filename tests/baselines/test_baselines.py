"""Every scenario rerun on the committed FMUs matches its golden baseline (tolerances: harness.baseline)."""
from pathlib import Path

import pytest

from harness import baseline

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def test_every_scenario_has_a_baseline():
    records = {p.name for p in (ROOT / "tests" / "baselines").glob("*.json")}
    for scenario in SCENARIOS:
        assert any(r == f"{scenario.stem}.json" or r.startswith(f"{scenario.stem}__") for r in records), \
            f"no baseline for {scenario.name}: run `cosim baseline update {scenario.relative_to(ROOT)}`"


@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_matches_its_baseline(scenario, monkeypatch):
    monkeypatch.chdir(ROOT)
    problems = baseline.check([scenario.relative_to(ROOT)], Path("tests/baselines"))
    assert problems == [], "\n".join(map(str, problems))


def test_missing_scenario_is_a_clear_error(capsys):
    from harness.cli import main

    assert main(["baseline", "check", "no_such_case.toml"]) == 2
    assert "no_such_case.toml: no such scenario file" in capsys.readouterr().err


def test_scenario_without_baseline_says_how_to_make_one(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    problems = baseline.check([Path("scenarios/case_a_srf.toml")], tmp_path)
    assert len(problems) == 1
    assert "no baseline" in str(problems[0])
    assert "cosim baseline update scenarios/case_a_srf.toml" in str(problems[0])
