"""A String parameter of a wrapped DLL set from a scenario, in process and isolated.

The test controller's SyncMode ("srf", "freeze", "ffc") names the synchronization method in
place of its integer SyncMethod: Case A in EMT with `parameters = { SyncMode = "freeze" }`
(and SyncMethod left at the front end's 0 for "srf") must give the rows of the run with
`sync_method = "freeze"`, bit for bit, in process and in a host process. The reference is the
integer parameter's run of the same DLL: an independent path to the same control law."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from test_case_a_dll import EMT, NO_FIGURES, dll_scenario  # noqa: E402

from harness.cli import main  # noqa: E402

#: through the fault's first 40 ms (it starts at 0.2 s): PLL freezing acts from the fault
#: ride-through's start, so SRF and freezing rows part
STOP = "simulation.stop=0.24"
SET = 'converters.vsc1.parameters={SyncMode="freeze"}'


def _run(sc: Path, out: Path, *sets: str) -> pd.DataFrame:
    assert main(["run", str(sc), "--quiet", "--set", EMT, "--set", NO_FIGURES, "--set", STOP,
                 *[a for s in sets for a in ("--set", s)], "--out", str(out)]) == 0
    return pd.read_csv(out / "results.csv")


@pytest.fixture(scope="module")
def runs(tmp_path_factory, gfl_fmu):
    folder = tmp_path_factory.mktemp("string_parameters")
    sc = dll_scenario(folder, gfl_fmu)
    none, proc = 'converters.vsc1.isolation="none"', 'converters.vsc1.isolation="process"'
    return {
        "integer": _run(sc, folder / "integer", none, 'converters.vsc1.sync_method="freeze"'),
        "string": _run(sc, folder / "string", none, SET),
        "isolated": _run(sc, folder / "isolated", proc, SET),
        "srf": _run(sc, folder / "srf", none),
    }


def test_a_string_parameter_from_the_scenario_reaches_the_dll(runs):
    assert list(runs["string"].columns) == list(runs["integer"].columns)
    assert np.array_equal(runs["string"].to_numpy(), runs["integer"].to_numpy())
    # the method matters in this window: a string that did not arrive would give the SRF rows
    f = "vsc1.f_pll"
    assert np.max(np.abs(runs["string"][f].to_numpy() - runs["srf"][f].to_numpy())) > 0.1


def test_the_same_scenario_isolated_gives_identical_rows(runs):
    assert list(runs["isolated"].columns) == list(runs["string"].columns)
    assert np.array_equal(runs["isolated"].to_numpy(), runs["string"].to_numpy())


@pytest.mark.parametrize("given, expected", [
    ('SyncMode = 5', "'SyncMode' is a String variable, expected a quoted string"),
    ('KpPLL = "fast"', "'KpPLL' is a Real variable, expected a number or boolean, not a string"),
    ('FailAt = "1"', "'FailAt' is an Integer variable, expected a number or boolean, not a string"),
])
def test_a_value_of_the_wrong_kind_is_refused_with_its_line(tmp_path, gfl_fmu, capsys, given, expected):
    sc = dll_scenario(tmp_path, gfl_fmu)
    lines = sc.read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("fmu = ")) + 1
    lines.insert(at, f"parameters = {{ {given} }}")
    sc.write_text("\n".join(lines) + "\n")
    out = tmp_path / "o"
    rc = main(["run", str(sc), "--quiet", "--set", EMT, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert f"{sc}:{at + 1}: vsc1: parameters.{given.split()[0]}" in err
    assert expected in err
    assert "Traceback" not in err and not (out / "results.csv").exists()


def test_a_campaign_axis_over_a_string_parameter(runs, tmp_path, gfl_fmu):
    """`converters.vsc1.parameters.SyncMode` as a grid axis: each case gives the rows of the
    single run with that value."""
    sc = dll_scenario(tmp_path, gfl_fmu)
    sc.write_text(sc.read_text() + '\n[campaign]\nworkers = 1\nkeep = "all"\n\n[[campaign.grid]]\n'
                  'parameter = "converters.vsc1.parameters.SyncMode"\nvalues = ["freeze", "srf"]\n')
    out = tmp_path / "campaign"
    assert main(["run", str(sc), "--quiet", "--set", EMT, "--set", NO_FIGURES, "--set", STOP,
                 "--set", 'converters.vsc1.isolation="none"', "--out", str(out)]) == 0
    table = pd.read_csv(out / "cases.csv")
    assert (table["status"] == "ok").all()
    by_value = dict(zip(table["converters.vsc1.parameters.SyncMode"], table["case"]))
    for value, single in (("freeze", "string"), ("srf", "srf")):
        rows = pd.read_csv(out / "cases" / by_value[value] / "results.csv")
        assert list(rows.columns) == list(runs[single].columns)
        assert np.array_equal(rows.to_numpy(), runs[single].to_numpy())


def test_a_string_parameter_survives_an_ssp_round_trip(runs, tmp_path, gfl_fmu):
    """`cosim ssp export` writes the String parameter as <ssv:String> on an ssc:String connector,
    and the archive runs the same rows as the scenario."""
    import re
    import zipfile
    sc = dll_scenario(tmp_path, gfl_fmu)
    archive = tmp_path / "dll.ssp"
    assert main(["ssp", "export", str(sc), "-o", str(archive), "--set", EMT, "--set", NO_FIGURES,
                 "--set", STOP, "--set", 'converters.vsc1.isolation="none"', "--set", SET]) == 0
    with zipfile.ZipFile(archive) as zf:
        ssd = zf.read("SystemStructure.ssd").decode()
    assert re.search(r'<ssv:Parameter name="SyncMode">\s*<ssv:String value="freeze" />', ssd)
    assert re.search(r'<ssd:Connector name="SyncMode" kind="parameter">\s*<ssc:String />', ssd)
    out = tmp_path / "from_ssp"
    assert main(["run", str(archive), "--quiet", "--out", str(out)]) == 0
    rows = pd.read_csv(out / "results.csv")
    assert list(rows.columns) == list(runs["string"].columns)
    assert np.array_equal(rows.to_numpy(), runs["string"].to_numpy())
