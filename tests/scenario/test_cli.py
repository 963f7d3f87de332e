"""`cosim run` end to end on the committed FMUs, and its error paths."""
import json
import math
import shutil
from pathlib import Path

import pandas as pd
import pytest

from cases import CASE_A, write
from harness.cli import main

ROOT = Path(__file__).resolve().parents[2]
needs_fmus = pytest.mark.skipif(not (ROOT / "fmus" / "VSC.fmu").is_file(),
                                reason="committed FMUs not built yet")


def cosim(capsys, *argv):
    status = main(list(map(str, argv)))
    return status, capsys.readouterr().err


@needs_fmus
def test_case_a_end_to_end(tmp_path, capsys):
    out = tmp_path / "a"
    status, err = cosim(capsys, "run", ROOT / "scenarios" / "case_a_srf.toml", "--out", out)
    assert status == 0, err
    df = pd.read_csv(out / "results.csv")
    assert len(df) == round(1.2 / 1e-4) + 1              # every output interval, both ends
    assert df["time"].iloc[-1] == pytest.approx(1.2, abs=1e-12)
    assert {"vsc1.u_q", "vsc1.f_pll", "vsc1.i_d", "grid.u_re", "network.i0_re"} <= set(df.columns)
    # the same rows; Parquet keeps every column float64 (read_csv makes integral ones int64)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), df, check_dtype=False)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["rows"] == len(df)
    assert summary["options"]["step"] == 50e-6
    assert summary["instances"]["network"]["parameters"]["Rb[1]"] == pytest.approx(5 * 0.1153 / 612.5)
    # starts at rest (steady-state initialization through the FMUs): u_q = 0 before the fault
    assert abs(df.loc[df["time"] < 0.2, "vsc1.u_q"]).max() < 1e-9
    verdict = summary["verdicts"]["vsc1"]
    assert verdict["fault"]["verdict"] == "loss of synchronism"
    assert verdict["a_theory"] == pytest.approx(-0.1029, abs=5e-5)
    for name in ("vsc1.png", "overview.png"):
        assert (out / "figures" / name).stat().st_size > 10_000
    assert "results in" in err


@needs_fmus
def test_default_out_and_overrides(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scenario = shutil.copy(ROOT / "scenarios" / "case_a_ffc.toml", tmp_path / "mine.toml")
    status, err = cosim(capsys, "run", scenario, "--quiet", "--set", "simulation.stop=0.1",
                        "--set", "converters.vsc1.kp=200")
    assert status == 0, err
    assert err == ""                                       # --quiet
    summary = json.loads((tmp_path / "results" / "mine" / "summary.json").read_text())
    assert summary["options"]["stop"] == 0.1
    assert summary["instances"]["vsc1"]["parameters"]["kp"] == 200


@needs_fmus
def test_sweep_runs_each_value(tmp_path, capsys):
    out = tmp_path / "sweep"
    status, err = cosim(capsys, "run", ROOT / "scenarios" / "case_a_methods.toml", "--out", out,
                        "--quiet", "--set", "simulation.stop=0.3", "--set", "sweep.values=[0, 5]",
                        "--set", 'sweep.labels=["srf", "ffc"]')
    assert status == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert [c["folder"] for c in summary["cases"]] == ["00_srf", "01_ffc"]
    a = pd.read_csv(out / "00_srf" / "results.csv")
    b = pd.read_csv(out / "01_ffc" / "results.csv")
    assert len(a) == len(b) == round(0.3 / 1e-4) + 1
    assert json.loads((out / "01_ffc" / "summary.json").read_text())[
        "instances"]["vsc1"]["parameters"]["sync_method"] == 5
    assert (out / "sweep_vsc1.png").stat().st_size > 10_000


def test_bad_sweep_value_fails_before_running(tmp_path, capsys):
    scenario = write(tmp_path, CASE_A + '\n[sweep]\nparameter = "converters.vsc1.kp"\n'
                                        'values = [1.0, "fast"]\n')
    status, err = cosim(capsys, "run", scenario, "--out", tmp_path / "o")
    assert status == 2
    assert "sweep value 1 (converters.vsc1.kp = 'fast')" in err and "expected a valid number" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("change, message", [
    (("kp = 150.0", "kpp = 150.0"), "unknown key converters[0]('vsc1').kpp (did you mean 'kp'?)"),
    (("stop = 1.0", 'stop = "long"'), "simulation.stop: expected a valid number, got 'long'"),
    (('rating_mw = 2.0', 'rating_mw = 2.0\nfmu = "missing.fmu"'), "missing.fmu: FMU file not found"),
])
def test_bad_input_exits_2_with_message(tmp_path, capsys, change, message):
    scenario = write(tmp_path, CASE_A.replace(*change))
    status, err = cosim(capsys, "run", scenario, "--out", tmp_path / "o")
    assert status == 2
    assert err.startswith("cosim run: error: ") and message in err


def test_missing_scenario_and_bad_set(tmp_path, capsys):
    status, err = cosim(capsys, "run", tmp_path / "none.toml")
    assert status == 2 and "no such scenario file" in err
    status, err = cosim(capsys, "run", write(tmp_path, CASE_A), "--set", "nonsense")
    assert status == 2 and "expected KEY=VALUE" in err


@needs_fmus
def test_dangling_input(tmp_path, capsys):
    from fakefmu import fake_fmu
    fake_fmu(tmp_path / "probe.fmu", [("x", "input"), ("y", "output")])
    scenario = write(tmp_path, CASE_A + '[[components]]\nname = "probe"\nfmu = "probe.fmu"\n')
    status, err = cosim(capsys, "run", scenario)
    assert status == 2 and "dangling input probe.x: no connection drives it" in err


FAILING = """\
model Failing "Passes u_q through; fails at 50 ms"
  input Real x(start = 0);
  output Real y;
equation
  y = x;
  assert(time < 0.05, "probe gave up at 50 ms");
end Failing;
"""


@needs_fmus
def test_failed_run_keeps_rows(tmp_path, capsys):
    pytest.importorskip("harness.export.pipeline")
    from harness.export.pipeline import export
    (tmp_path / "Failing.mo").write_text(FAILING)
    export(tmp_path / "Failing.mo", "Failing", tmp_path / "failing.fmu")
    scenario = write(tmp_path, CASE_A.replace("kp = 150.0", 'kp = 150.0\nfmu = "' +
                                              (ROOT / "fmus" / "VSC.fmu").as_posix() + '"')
                     + '[[components]]\nname = "probe"\nfmu = "failing.fmu"\n'
                       '[[connections]]\nfrom = "vsc1.u_q"\nto = "probe.x"\n')
    out = tmp_path / "o"
    status, err = cosim(capsys, "run", scenario, "--out", out, "--quiet")
    assert status == 2
    assert "run failed" in err and "probe gave up at 50 ms" in err
    assert f"are in {out / 'results.csv'}" in err
    df = pd.read_csv(out / "results.csv")
    assert 0.04 < df["time"].iloc[-1] < 0.05 + 1e-9       # rows up to the failure
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "probe gave up" in summary["error"]


THREE = """\
[system]
s_base_mva = 6.0

[grid]
r_pu = 0.1
x_pu = 0.3

[[nodes]]
name = "A"
kv = 35.0
[[nodes]]
name = "B"
kv = 35.0

[[branches]]
from = "GCP"
to = "A"
length_km = 5.0
r_ohm_per_km = 0.1153
x_ohm_per_km = 0.3299
[[branches]]
from = "A"
to = "B"
length_km = 20.0
r_ohm_per_km = 0.1153
x_ohm_per_km = 0.3299
""" + "".join(f"""
[[converters]]
name = "vsc{k}"
node = "{node}"
rating_mva = 2.0
transformer = {{ r_pu = 0.002, x_pu = 0.05 }}
i_normal = {{ d = 1.0, q = 0.0 }}
i_fault = {{ d = 0.0, q = -1.0 }}
""" for k, node in ((1, "A"), (2, "A"), (3, "B"))) + """
[simulation]
stop = 0.02
"""


@needs_fmus
def test_three_converters_export_their_network(tmp_path, capsys, monkeypatch):
    pytest.importorskip("harness.export.pipeline")
    if (ROOT / "fmus" / "CollectorNetwork_N3.fmu").exists():
        pytest.skip("N = 3 is committed")
    monkeypatch.setenv("GRIDSYNC_CACHE", str(tmp_path / "cache"))
    status, err = cosim(capsys, "run", write(tmp_path, THREE), "--out", tmp_path / "o")
    assert status == 0, err
    # two buses (A with vsc1 and vsc2, B with vsc3): the tree as described, no extra node
    assert "network: exported M = 2, N = 3" in err
    (cached,) = (tmp_path / "cache").glob("CollectorNetwork_M2_N3-*.fmu")
    df = pd.read_csv(tmp_path / "o" / "results.csv")
    # no fault: the steady-state start through the exported network holds (u_q = 0 throughout)
    for k in (1, 2, 3):
        assert abs(df[f"vsc{k}.u_q"]).max() < 1e-9
    # and the network is the one described: i0 is the sum of the three converter currents
    total = sum(df[f"vsc{k}.i_re"] for k in (1, 2, 3))
    assert (df["network.i0_re"] - total).abs().max() < 1e-12
    # terminal voltages from the bus tree by hand (6 MVA base: Z_base = 35^2/6 ohm; the
    # transformers 0.002 + j0.05 on 2 MVA are tripled); vsc2 shares bus A with vsc1
    z_base = 35.0 ** 2 / 6.0
    z1, z2 = (km * complex(0.1153, 0.3299) / z_base for km in (5.0, 20.0))
    zt = 3 * complex(0.002, 0.05)
    row = df.iloc[-1]
    i = {k: complex(row[f"vsc{k}.i_re"], row[f"vsc{k}.i_im"]) for k in (1, 2, 3)}
    u_gcp = complex(row["grid.u_re"], row["grid.u_im"])
    u_a = u_gcp + z1 * (i[1] + i[2] + i[3])
    expected = {1: u_a + zt * i[1], 2: u_a + zt * i[2], 3: u_a + z2 * i[3] + zt * i[3]}
    for k in (1, 2, 3):
        got = complex(row[f"vsc{k}.u_d"], row[f"vsc{k}.u_q"]) * complex(
            math.cos(row[f"vsc{k}.delta"]), math.sin(row[f"vsc{k}.delta"]))
        assert got == pytest.approx(expected[k], abs=1e-12)   # round-off of a few products
    status, err = cosim(capsys, "run", write(tmp_path, THREE), "--out", tmp_path / "o2")
    assert status == 0 and "cached export" in err
