"""The search scheduler with a stand-in for the Dask runner: steps submitted as results come in,
runs shared by case id (between searches, and with the grid), failed runs, the run budget, and
the scenario checks of `[[campaign.search]]`."""
from __future__ import annotations

from pathlib import Path

import pytest

from harness.campaign import critical
from harness.campaign.search import step_count
from harness.campaign.table import COLUMNS, COMPLIANCE
from harness.cli import main
from harness.scenario.load import load

ROOT = Path(__file__).resolve().parents[2]
BASE = (ROOT / "scenarios" / "case_a_srf.toml").read_text()
SEARCH = '''
[campaign]
[[campaign.grid]]
parameter = "converters.vsc1.sync_method"
values = ["srf", "ffc"]

[[campaign.search]]
parameter = "grid.fault.residual"
low = 0.05
high = 0.3
tolerance = 0.005
stable_when = { fault_verdict = "synchronized" }
'''


def scenario(tmp_path: Path, extra: str = SEARCH) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(BASE + extra)
    return path


class FakeRunner:
    """Runs a submitted case only when `step()` is called, in submission order, with a
    synthetic verdict: stable above a critical residual that depends on the method."""

    def __init__(self, critical_residual: dict, fail_at=None):
        self.queue, self.ran = [], []
        self.critical_residual, self.fail_at = critical_residual, fail_at

    def submit(self, case):
        self.queue.append(case)

    def step(self):
        case = self.queue.pop(0)
        self.ran.append(case.id)
        m = case.scenario.model
        r = m.grid.fault.residual
        if self.fail_at is not None and abs(r - self.fail_at) < 1e-12:
            return case, {"case": case.id, "status": "failed", "error": "run failed: NaN",
                          "converters": [{"converter": "vsc1"}]}
        stable = r > self.critical_residual[m.converters[0].sync_method]
        return case, {"case": case.id, "status": "ok", "error": "", "converters": [
            {"converter": "vsc1", "fault_verdict": "synchronized" if stable
             else "loss of synchronism", "slips": 0 if stable else 3}]}


def run(tmp_path, runner, extra=SEARCH, known=None):
    loaded = load(scenario(tmp_path, extra))
    tasks = critical.plan(loaded, COLUMNS + COMPLIANCE)
    sched = critical.Scheduler(loaded, tasks, runner.submit, known=known)
    sched.start()
    while runner.queue:
        sched.offer(*runner.step())
    assert sched.done
    return tasks, sched


def test_each_grid_point_gets_its_search_and_steps_follow_the_results(tmp_path):
    runner = FakeRunner({"srf": 0.1262, "ffc": 0.0})
    tasks, sched = run(tmp_path, runner)
    df = critical.frame(tasks)
    by = {r["converters.vsc1.sync_method"]: r for _, r in df.iterrows()}
    assert by["srf"]["status"] == "found"
    assert by["srf"]["critical_low"] <= 0.1262 <= by["srf"]["critical_high"]
    assert by["srf"]["runs"] == step_count(0.05, 0.3, 0.005) == 9
    assert by["ffc"]["status"] == "stable_at_both_bounds" and by["ffc"]["runs"] == 5
    assert len(runner.ran) == len(set(runner.ran)) == 14 == sched.submitted
    assert critical.budget(tasks) == 18
    assert list(df.columns[:2]) == ["search", "converters.vsc1.sync_method"]
    for col in ("converter", "parameter", "status", "critical_low", "critical_high",
                "critical", "runs"):
        assert col in df.columns


def test_known_cases_are_not_run_again(tmp_path):
    first = FakeRunner({"srf": 0.1262, "ffc": 0.0})
    tasks, sched = run(tmp_path, first)
    second = FakeRunner({"srf": 0.1262, "ffc": 0.0})
    tasks2, _ = run(tmp_path, second, known=sched.records)
    assert second.ran == []
    assert critical.frame(tasks2)["critical"].equals(critical.frame(tasks)["critical"])


def test_a_failed_run_fails_its_search_only(tmp_path):
    runner = FakeRunner({"srf": 0.1262, "ffc": 0.0}, fail_at=0.1125)
    tasks, _ = run(tmp_path, runner)
    status = {t.point["converters.vsc1.sync_method"]: t.group.searches["vsc1"] for t in tasks}
    # 0.1125 is a scan point of both searches: both fail, with the run's reason, no critical
    assert {k: s.status for k, s in status.items()} == {"srf": "failed", "ffc": "failed"}
    assert "NaN" in status["srf"].reason and status["srf"].critical is None


def test_set_fixes_keys_and_removes_them_from_the_combinations(tmp_path):
    extra = SEARCH.replace('stable_when = { fault_verdict = "synchronized" }',
                           'stable_when = { slips = 0 }\n'
                           'set = { "converters.vsc1.sync_method" = "srf" }')
    runner = FakeRunner({"srf": 0.2, "ffc": 0.0})
    tasks, _ = run(tmp_path, runner, extra)
    assert len(tasks) == 1 and tasks[0].point == {"converters.vsc1.sync_method": "srf"}


@pytest.mark.parametrize("edit,message", [
    (('stable_when = { fault_verdict = "synchronized" }', 'stable_when = { verdict = "ok" }'),
     "unknown cases column 'verdict'"),
    (("high = 0.3", "high = 0.01"), "must be above low"),
    (("tolerance = 0.005", "tolerance = 0.5"), "tolerance (0.5) must be below high - low"),
    (("low = 0.05", "low = -0.05"), "search critical residual"),
])
def test_bad_search_definitions_are_refused_before_running(tmp_path, capsys, edit, message):
    extra = SEARCH.replace(*edit).replace("[[campaign.search]]",
                                          '[[campaign.search]]\nname = "critical residual"')
    path = scenario(tmp_path, extra)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and "c.toml:" in err
    assert not out.exists(), "a refused campaign must not leave a result folder"
