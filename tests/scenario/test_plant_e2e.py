"""A plant end to end through `cosim run`: substation transformer, a collector bus without
converter, three `[[feeders]]` (scenarios/plants/plant_three_feeders.toml, two turbines per
feeder to keep it short), the network FMU exported on demand for that topology."""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.cli import main
from harness.powersystem.operating import offset_terms
from harness.powersystem.tree import bus_voltages, converter_terminals
from harness.scenario.load import load
from harness.scenario.powersystem import power_system

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "plants" / "plant_three_feeders.toml"
SETS = ("--set", "feeders.*.count=2", "--set", "simulation.stop=0.9")
#: p.u.; the FMU and the tree algebra add the same few products in double precision (a
#: different order of summation): round-off of order 1e-16 per term
ROUND_OFF = 1e-12

pytestmark = pytest.mark.skipif(not (ROOT / "fmus" / "VSC.fmu").is_file(),
                                reason="committed FMUs not built yet")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    pytest.importorskip("harness.export.pipeline")
    tmp = tmp_path_factory.mktemp("plant")
    mp = pytest.MonkeyPatch()
    mp.setenv("GRIDSYNC_CACHE", str(tmp / "cache"))
    import io
    from contextlib import redirect_stderr
    err = io.StringIO()
    try:
        with redirect_stderr(err):
            status = main(["run", str(SCENARIO), "--out", str(tmp / "out"), *SETS])
    finally:
        mp.undo()
    power, _ = power_system(load(SCENARIO, [s for s in SETS if s != "--set"]).model)
    return status, err.getvalue(), tmp / "out", power


def test_runs_and_prints_the_plant_summary(run):
    status, err, out, power = run
    assert status == 0, err
    assert "network: exported M = 7, N = 6" in err              # MV + 3 x 2 feeder buses
    assert "  plant: 6 converters" in err
    summary = json.loads((out / "summary.json").read_text())
    plant = summary["plant"]
    assert plant["converters"] == 6
    assert sum(plant["counts"]["fault"].values()) == 6
    assert sum(plant["counts"]["post_fault"].values()) == 6
    # the offsets ranked are the domain's, against the 0.05 p.u. residual
    a = np.abs(offset_terms(power, "fault"))
    k = int(np.argmax(a))
    assert power.converters[k].name == "F3_2"                    # the farthest out
    assert plant["worst"]["offset"][0] == {"name": "F3_2", "a_theory": pytest.approx(-a[k]),
                                           "ratio": pytest.approx(a[k] / 0.05)}
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert len(figures) == 4 and "overview.png" in figures       # 3 worst + the overview
    assert set(summary["verdicts"]) == {c.name for c in power.converters}


def test_the_network_is_the_plant_described(run):
    status, err, out, power = run
    assert status == 0, err
    assert power.bus_names == ("MV", "F1_1", "F1_2", "F2_1", "F2_2", "F3_1", "F3_2")
    df = pd.read_csv(out / "results.csv")
    rows = df.iloc[::200]                                       # pre-fault, fault, after
    for _, row in rows.iterrows():
        x = np.array([complex(row[f"{c.name}.i_re"], row[f"{c.name}.i_im"])
                      for c in power.converters])
        u0 = complex(row["grid.u_re"], row["grid.u_im"])
        assert abs(complex(row["network.i0_re"], row["network.i0_im"]) - x.sum()) < ROUND_OFF
        ub = np.array([complex(row[f"network.ub_re[{m}]"], row[f"network.ub_im[{m}]"])
                       for m in range(1, power.m + 1)])
        np.testing.assert_allclose(ub, bus_voltages(power, u0, x), rtol=0, atol=ROUND_OFF)
        u = np.array([complex(row[f"network.u_re[{k}]"], row[f"network.u_im[{k}]"])
                      for k in range(1, power.n + 1)])
        np.testing.assert_allclose(u, converter_terminals(power, u0, x), rtol=0, atol=ROUND_OFF)
