"""End to end: Modelica (models/e2e/E2E.mo) -> cosim export -> FMU -> fmpy, against hand/analytic results."""
from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from harness.cli import main
from harness.export.pipeline import export

from backend_support import Driver

E2E = Path(__file__).parent / "models" / "e2e" / "E2E.mo"
MODELS = ("Lag", "Oscillator", "Counter", "Sawtooth", "EdgePre", "Feedthrough", "Machine", "Composition",
          "Guarded")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("e2e")
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a C compiler warning fails the tests
        return {m: export(E2E, f"E2E.{m}", out / f"{m}.fmu") for m in MODELS}


def run_to(d: Driver, t_end: float, h: float):
    n, start = 0, d.time
    while d.time < t_end - 1e-12:
        t_next = min(start + (n + 1) * h, t_end)
        d.fmu.doStep(d.time, t_next - d.time)
        d.time = t_next
        n += 1


@pytest.mark.parametrize("model", MODELS)
def test_every_fmu_validates_and_simulates(fmus, model):
    assert validate_fmu(str(fmus[model])) == []
    res = fmpy.simulate_fmu(str(fmus[model]), stop_time=0.3, output_interval=0.01)
    assert res["time"][-1] == pytest.approx(0.3)


def test_lag_against_analytic(fmus):
    res = fmpy.simulate_fmu(str(fmus["Lag"]))   # DefaultExperiment 0..2 s, 0.01 s; u at its start 1
    assert res["time"][-1] == pytest.approx(2.0)
    # RK4, h = 1e-3 (model annotation) on T = 0.5 s: error ~1e-13; 1e-10 is rounding headroom
    assert np.max(np.abs(res["y"] - (1 - np.exp(-res["time"] / 0.5)))) < 1e-10


def test_input_start_value_carried_over(fmus):
    md = read_model_description(str(fmus["Lag"]))
    assert {v.name: v.start for v in md.modelVariables}["u"] == "1.0"


def _osc_error(fmu, tmp_path, max_step):
    d = Driver(fmu, tmp_path, name=f"osc{max_step}")
    try:
        d.init(maxInternalStep=max_step)
        run_to(d, 1.0, 0.1)
        return abs(d.get("y") - math.cos(2.0))
    finally:
        d.close()


def test_oscillator_against_analytic_and_fourth_order(fmus, tmp_path):
    res = fmpy.simulate_fmu(str(fmus["Oscillator"]), stop_time=5.0, output_interval=0.05)
    # RK4 with w h = 0.02 over 500 steps: phase error ~1e-8
    assert np.max(np.abs(res["y"] - np.cos(2 * res["time"]))) < 1e-7
    e = [_osc_error(fmus["Oscillator"], tmp_path, h) for h in (0.1, 0.05, 0.025)]
    # error ratio 2^4 = 16 for fourth order; band 14..18 for the higher-order terms at w h <= 0.2
    assert 14 < e[0] / e[1] < 18 and 14 < e[1] / e[2] < 18, e


@pytest.mark.parametrize("h", [1e-3, 7e-4, 2.5e-3])
def test_sample_counter_1000_at_one_second(fmus, tmp_path, h):
    d = Driver(fmus["Counter"], tmp_path, name=f"cnt{h}")
    try:
        d.init()
        assert d.get("n") == 0          # sample(0, T) does not fire during initialization
        run_to(d, 1.0, h)
        assert d.get("n") == 1000
    finally:
        d.close()


def test_reinit_pre_and_time_in_when(fmus, tmp_path):
    d = Driver(fmus["Sawtooth"], tmp_path)
    try:
        d.init()
        run_to(d, 0.3, 0.01)
        # der(x) = 1 from 0; the condition noEvent(x > 0.2505) is not located as a state
        # event: it is seen at the first internal boundary after the crossing (maxStep 1e-3): t = 0.251, where x is reset: x(0.3) = 0.049
        assert (d.get("resets"), d.get("lastReset")) == (1, pytest.approx(0.251, abs=1e-12))
        assert d.get("y") == pytest.approx(0.049, abs=1e-9)
        run_to(d, 0.6, 0.01)
        # the next crossing 0.251 s later: reset at 0.502, x(0.6) = 0.098
        assert (d.get("resets"), d.get("lastReset")) == (2, pytest.approx(0.502, abs=1e-9))
        assert d.get("y") == pytest.approx(0.098, abs=1e-9)
    finally:
        d.close()


def test_edge_change_pre_initial(fmus, tmp_path):
    d = Driver(fmus["EdgePre"], tmp_path)
    try:
        d.init()
        # when initial() ran; sample(0, 0.1) did not fire at t = 0
        assert (d.get("k0"), d.get("k"), d.get("m"), d.get("changes"), d.get("b")) == (5, 0, 0, 0, False)
        run_to(d, 0.25, 0.05)
        # instants 0.1, 0.2: k = 2 and last = pre(k) = 1; b = (time > 0.25) still false at 0.25
        assert (d.get("k"), d.get("last"), d.get("m"), d.get("flag")) == (2, 1, 0, False)
        d.step(0.05)
        # b turns true at the boundary t = 0.26: edge(b) and change(b) fire once; at 0.3 k = 3,
        # and k > 2 fires in the next pass of that event iteration
        assert (d.get("k"), d.get("last"), d.get("m"), d.get("changes"), d.get("flag")) == (3, 2, 10, 1, True)
        run_to(d, 1.0, 0.05)
        assert (d.get("k"), d.get("m"), d.get("changes")) == (10, 10, 1)
    finally:
        d.close()


def test_model_structure_dependencies(fmus):
    md = read_model_description(str(fmus["Feedthrough"]))
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert deps == {"y1": ["u1"], "y2": [], "y3": ["u1", "u2"]}
    md = read_model_description(str(fmus["Lag"]))
    assert [(u.variable.name, u.dependencies) for u in md.outputs] == [("y", [])]


def test_initialization_mode_reads_follow_parameters(fmus, tmp_path):
    d = Driver(fmus["Machine"], tmp_path)
    try:
        d.fmu.setupExperiment(startTime=0.0)
        d.fmu.enterInitializationMode()
        assert d.get("y") == pytest.approx(math.sin(0.1))
        d.set("u", 0.5)
        d.set("delta0", 0.7)                  # initial equation x = delta0 re-runs
        assert d.get("y") == pytest.approx(math.sin(0.7) + 1.0)
        d.set("gain", 3.0)                    # g2 = 2*gain recomputed
        assert (d.get("g2"), d.get("y")) == (pytest.approx(6.0), pytest.approx(math.sin(0.7) + 3.0))
        d.fmu.exitInitializationMode()
        d.step(0.1)
        assert d.get("x") == pytest.approx(0.7)
    finally:
        d.close()


def _cascade(t, a, n):
    """x: lag T1 = 0.2, K = 2 on u = 1; stage.x: lag T2 = 0.1, K = b = 2a on x; total = 3 N stage.x."""
    t1, t2 = 0.2, 0.1
    xs = 2 * (2 * a) * (1 - (t1 * math.exp(-t / t1) - t2 * math.exp(-t / t2)) / (t1 - t2))
    return xs, 3 * n * xs


def test_composition(fmus, tmp_path):
    d = Driver(fmus["Composition"], tmp_path)
    try:
        d.init(u=1.0, a=0.5)                  # dependent binding b = 2a follows the override
        run_to(d, 0.5, 0.01)
        xs, total = _cascade(0.5, 0.5, 5)
        # RK4 with h = 1e-4 on 0.1 s lags: error far below 1e-9
        assert d.get("xs") == pytest.approx(xs, abs=1e-9)
        assert d.get("total") == pytest.approx(total, abs=1e-8)
        assert d.get("limited") == 1.0        # clamp(total, -1, 1) through the user function
    finally:
        d.close()


def test_structural_override_at_export(tmp_path):
    fmu = export(E2E, "E2E.Composition", tmp_path / "C3.fmu", {"N": "3", "a": "0.25"})
    names = [v.name for v in read_model_description(str(fmu)).modelVariables]
    assert "z[3]" in names and "z[4]" not in names
    d = Driver(fmu, tmp_path)
    try:
        d.init(u=1.0)
        run_to(d, 0.05, 0.01)
        xs, total = _cascade(0.05, 0.25, 3)
        assert 0.1 < total < 1.0
        assert (d.get("xs"), d.get("total")) == (pytest.approx(xs, abs=1e-9), pytest.approx(total, abs=1e-8))
        assert d.get("limited") == pytest.approx(total, abs=1e-8)   # below 1: not clamped
    finally:
        d.close()


def test_two_exports_are_byte_identical(tmp_path):
    a = export(E2E, "E2E.EdgePre", tmp_path / "a" / "EdgePre.fmu")
    b = export(E2E, "E2E.EdgePre", tmp_path / "b" / "EdgePre.fmu")
    assert a.read_bytes() == b.read_bytes()


def test_cli_export_default_name_and_info(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["export", str(E2E), "--model", "E2E.Feedthrough"]) == 0
    assert (tmp_path / "Feedthrough.fmu").is_file()
    capsys.readouterr()
    assert main(["info", "Feedthrough.fmu"]) == 0
    text = capsys.readouterr().out
    assert "E2E.Feedthrough (FMI 2.0)" in text
    for row in (r"y1\s+u1\n", r"y2\s+none\n", r"y3\s+u1, u2\n"):
        assert re.search(row, text), text
    assert "canGetAndSetFMUstate" in text and "maxInternalStep" in text


def test_cli_missing_compiler(tmp_path, monkeypatch, capsys):
    out = tmp_path / "Lag.fmu"
    monkeypatch.setenv("CC", "/nonexistent")
    assert main(["export", str(E2E), "--model", "E2E.Lag", "-o", str(out)]) == 2
    assert "$CC" in capsys.readouterr().err and not out.exists()
    monkeypatch.delenv("CC")
    monkeypatch.setenv("PATH", str(tmp_path / "nothing-here"))
    assert main(["export", str(E2E), "--model", "E2E.Lag", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no C compiler found" in err and "install" in err
    assert list(tmp_path.iterdir()) == []


def test_cli_bad_inputs_leave_no_file(tmp_path, capsys):
    bad = tmp_path / "Bad.mo"
    bad.write_text("model Bad\n  Real x\nequation\n  der(x) = -x;\nend Bad;\n")
    out = tmp_path / "Bad.fmu"
    assert main(["export", str(bad), "--model", "Bad", "-o", str(out)]) == 2
    assert "Bad.mo:" in capsys.readouterr().err and not out.exists()
    assert main(["export", str(E2E), "--model", "E2E.Lag", "-o", str(out), "--set", "nope=1"]) == 2
    assert "nope" in capsys.readouterr().err and not out.exists()
    assert main(["export", str(E2E), "--model", "E2E.Lag", "--set", "T"]) == 2
    assert "expected name=value" in capsys.readouterr().err
    assert main(["info", str(bad)]) == 2
    assert "not an FMU" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Bad.mo"]


def test_state_roundtrip_on_exported_model(fmus, tmp_path):
    d = Driver(fmus["EdgePre"], tmp_path)
    try:
        d.init()
        run_to(d, 0.22, 0.02)
        t1, s = d.time, d.fmu.getFMUstate()
        data = d.fmu.serializeFMUstate(s)
        names = ("b", "m", "k", "last", "changes", "flag")
        run_to(d, 0.61, 0.03)
        first = [d.get(n) for n in names]
        for restore in ("set", "serialized"):
            state = s if restore == "set" else d.fmu.deSerializeFMUstate(data)
            d.fmu.setFMUstate(state)
            d.time = t1
            run_to(d, 0.61, 0.03)
            assert [d.get(n) for n in names] == first, restore
    finally:
        d.close()


def test_cli_manifest_wiring(tmp_path, monkeypatch, capsys):
    import harness.export.manifest as manifest
    calls = []
    monkeypatch.setattr(manifest, "rebuild", lambda p, out_dir=None: calls.append(("rebuild", p, out_dir))
                        or [tmp_path / "A.fmu"])
    monkeypatch.setattr(manifest, "check", lambda p: calls.append(("check", p)) or problems)
    problems: list[str] = []
    m = tmp_path / "manifest.toml"
    assert main(["export", "--manifest", str(m)]) == 0
    assert main(["export", "--manifest", str(m), "--check"]) == 0
    problems.append("fmus/A.fmu: modelDescription.xml differs; run cosim export --manifest fmus/manifest.toml")
    assert main(["export", "--manifest", str(m), "--check"]) == 1
    assert "differs" in capsys.readouterr().out
    assert calls == [("rebuild", m, None), ("check", m), ("check", m)]
    assert main(["export", "--manifest", str(m), "--model", "E2E.Lag"]) == 2
    assert main(["export", str(E2E), "--model", "E2E.Lag", "--check"]) == 2


def test_assert_and_nan_reach_the_master_with_their_source_line(fmus, tmp_path):
    from fmpy.fmi1 import FMICallException
    line = next(k for k, text in enumerate(E2E.read_text().splitlines(), start=1) if "assert(x < 0.5" in text)
    d = Driver(fmus["Guarded"], tmp_path, name="assert")
    try:
        d.init()
        with pytest.raises(FMICallException):
            run_to(d, 1.0, 0.01)
        # x = t reaches 0.5 at t = 0.5: the failing step ends there (or one step later by rounding)
        assert 0.49 - 1e-9 <= d.time <= 0.5 + 1e-9
        assert any(f"E2E.mo:{line}: " in m and "x must stay below 0.5" in m for m in d.errors()), d.log
    finally:
        d.close()
    d = Driver(fmus["Guarded"], tmp_path, name="nan")
    try:
        d.init()
        d.step(0.1)
        d.set("u", -1.0)
        with pytest.raises(FMICallException):
            d.step(0.1)
        assert any("der(x) is" in m and "nan" in m for m in d.errors()), d.log
    finally:
        d.close()


def test_fmu_does_not_depend_on_the_checkout_location(tmp_path, monkeypatch):
    import shutil
    import zipfile
    for where in ("a/deep/copy", "b"):
        (tmp_path / where).mkdir(parents=True)
        shutil.copy(E2E, tmp_path / where / "E2E.mo")
    a = export(tmp_path / "a/deep/copy/E2E.mo", "E2E.Guarded", tmp_path / "a.fmu")
    monkeypatch.chdir(tmp_path / "b")
    b = export(Path("E2E.mo"), "E2E.Guarded", tmp_path / "b.fmu")     # a relative source
    assert a.read_bytes() == b.read_bytes()
    with zipfile.ZipFile(a) as zf:
        model_c = zf.read("sources/model.c").decode()
    assert str(tmp_path) not in model_c and '"E2E.mo:' in model_c
