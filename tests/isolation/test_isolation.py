"""Isolated instances behave exactly like in-process ones: same values bit for bit (the output
cache of the shim honours ModelStructure), vendor FMUs isolated by default, GridSync FMUs not,
and several instances of an FMU that allows only one per process."""
from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.cli import main
from harness.fmu import FmuArchive, Instance
from harness.master.engine import Master
from harness.master.system import Component, Options, System

from vendor_fmu import scenario

ROOT = Path(__file__).resolve().parents[2]


def script(archive: FmuArchive, isolated: bool, seed: int, n: int = 400) -> list:
    """Every value read in a random sequence of sets, gets and steps, then every message the
    FMU logged."""
    rng = random.Random(seed)
    inst = Instance(archive, "x", isolated=isolated)
    seen: list[float] = []
    try:
        inst.setup_experiment(0.0, 10.0)
        inst.enter_initialization_mode()
        ins = [archive.variables[n] for n in archive.inputs if archive.variables[n].type == "Real"]
        outs = [archive.variables[n] for n in archive.outputs]
        seen += inst.get(outs)
        inst.exit_initialization_mode()
        t = 0.0
        for _ in range(n):
            action = rng.random()
            if action < 0.4:
                inst.set(rng.choice(ins), rng.uniform(-1, 1))
            elif action < 0.8:
                seen += inst.get(rng.sample(outs, rng.randint(1, len(outs))))
            else:
                inst.do_step(t, 1e-4)
                t += 1e-4
        return seen + list(inst.messages)
    finally:
        inst.close()


@pytest.mark.parametrize("seed", [1, 2])
def test_values_of_an_isolated_vendor_fmu_equal_in_process(acme, seed):
    archive = FmuArchive(acme)
    try:
        assert script(archive, True, seed) == script(archive, False, seed)
    finally:
        archive.close()


def test_values_and_messages_of_the_isolated_reference_vsc_equal_in_process():
    # outputs with and without direct feedthrough, a real RK4 step, messages it logs
    archive = FmuArchive(ROOT / "fmus" / "VSC.fmu")
    try:
        isolated = script(archive, True, 3, 200)
        assert isolated == script(archive, False, 3, 200)
        assert any(isinstance(m, tuple) and "fmi2Instantiate" in m[1] for m in isolated)
    finally:
        archive.close()


def test_set_of_an_input_refreshes_the_outputs_that_depend_on_it(acme):
    # z = k u depends on u, y does not: z must follow a set at once, y only after a step
    archive = FmuArchive(acme)
    inst = Instance(archive, "a", isolated=True)
    try:
        v = archive.variables
        inst.setup_experiment(0.0, 1.0)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        inst.set(v["u"], 1.5)
        assert inst.get([v["z"], v["y"]]) == [3.0, 0.0]
        inst.set(v["k"], 4.0)               # a parameter: everything is read again
        assert inst.get([v["z"]]) == [6.0]
        inst.do_step(0.0, 1e-3)
        assert inst.get([v["y"]])[0] == pytest.approx(1.5 * (1 - (1 - 1e-4 / 0.01) ** 10), rel=1e-12)
    finally:
        inst.close()
        archive.close()


def _notes(fmu: Path, **kw) -> list[str]:
    system = System((Component("acme1", fmu, {"u": 0.0}, **kw),), (),
                    options=Options(stop=0.01, step=1e-3, initialization="none"))
    with Master(system) as m:
        return m.notes


def test_vendor_fmus_are_isolated_by_default_and_gridsync_fmus_are_not(acme):
    assert "isolation: in their own processes: acme1" in _notes(acme)
    assert not any(n.startswith("isolation") for n in _notes(acme, isolation="none"))
    vsc = System((Component("vsc1", ROOT / "fmus" / "VSC.fmu"),), (),
                 options=Options(stop=0.01, step=1e-3, initialization="none"))
    with Master(vsc) as m:
        assert not any(n.startswith("isolation") for n in m.notes)
    from dataclasses import replace
    with Master(replace(vsc, options=replace(vsc.options, isolation="process"))) as m:
        assert "isolation: in their own processes: vsc1" in m.notes


def test_step_timeout_note_names_in_process_components(acme):
    system = System((Component("acme1", acme, {"u": 0.0}, isolation="none"),), (),
                    options=Options(stop=0.01, step=1e-3, initialization="none", step_timeout=2.0))
    with Master(system) as m:
        assert any("step_timeout applies to isolated FMUs only" in n and "acme1" in n
                   for n in m.notes)


def test_an_fmu_allowed_once_per_process_runs_twice_isolated(tmp_path, acme_once, capsys):
    path = scenario(tmp_path, acme_once, instances={"acme1": {"T": 0.01}, "acme2": {"T": 0.05}})
    status = main(["run", str(path), "--out", str(tmp_path / "iso"), "--quiet"])
    assert status == 0, capsys.readouterr().err
    both = pd.read_csv(tmp_path / "iso" / "results.csv")
    # each instance alone, in-process: its state is static, so alone it is right
    for name, T in (("acme1", 0.01), ("acme2", 0.05)):
        folder = tmp_path / name
        folder.mkdir()
        alone = scenario(folder, acme_once, instances={name: {"T": T}})
        assert main(["run", str(alone), "--out", str(folder / "out"), "--quiet",
                     "--isolation", "none"]) == 0
        ref = pd.read_csv(folder / "out" / "results.csv")
        np.testing.assert_array_equal(both[f"{name}.y"].to_numpy(), ref[f"{name}.y"].to_numpy())
    # first-order lag: y reaches 1 - e^-((t - 0.1) / T) after the step of u at t = 0.1 s
    # (explicit Euler with 10 substeps of 0.1 ms: within 1e-3 of the exact response)
    t = both["time"].to_numpy()
    exact = np.where(t > 0.1, 1 - np.exp(-(t - 0.1) / 0.05), 0.0)
    assert np.max(np.abs(both["acme2.y"].to_numpy() - exact)) < 1e-2


def test_an_fmu_allowed_once_per_process_is_refused_twice_in_process(tmp_path, acme_once, capsys):
    path = scenario(tmp_path, acme_once, instances={"acme1": {}, "acme2": {}})
    status = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet", "--isolation", "none"])
    err = capsys.readouterr().err
    assert status == 2
    assert ("acme_once.fmu: canBeInstantiatedOnlyOncePerProcess is set, cannot create a second "
            "instance 'acme2' in this process; run it in its own process (isolation = \"process\")"
            ) in err
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "failed"


@pytest.mark.slow
def test_case_a_with_the_reference_vsc_isolated_is_bit_identical(tmp_path, capsys):
    case = ROOT / "scenarios" / "case_a_ffc.toml"
    common = ["--quiet", "--set", "simulation.stop=0.8"]
    assert main(["run", str(case), "--out", str(tmp_path / "inproc"), *common]) == 0
    assert main(["run", str(case), "--out", str(tmp_path / "iso"), *common,
                 "--set", 'converters.vsc1.isolation="process"']) == 0
    a = (tmp_path / "inproc" / "results.csv").read_bytes()
    b = (tmp_path / "iso" / "results.csv").read_bytes()
    assert a == b
    sa = json.loads((tmp_path / "inproc" / "summary.json").read_text())
    sb = json.loads((tmp_path / "iso" / "summary.json").read_text())
    assert sa["verdicts"] == sb["verdicts"]
    assert "isolation: in their own processes: vsc1" in sb["notes"]
