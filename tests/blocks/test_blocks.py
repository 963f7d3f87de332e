"""GridSync.Blocks wired with connect (models/BlockTests.mo), against analytic responses,
and the connect errors with their file:line.

Tolerances: the first-order lag is integrated by RK4 at maxInternalStep = 1e-3 with
T = 0.1 s, h/T = 0.01: the global error is about (h/T)^4/120 relative, < 1e-10, so the
analytic comparisons use 1e-9. Crossing times are located on that solution to 1e-13
of the step (state events), so they carry the same 1e-10 error divided by the slope
(>= 5 1/s here): 1e-9 s. Ramps (rate limiter, PI integrator with constant input) are
integrated exactly: 1e-12.
"""
from __future__ import annotations

import math
import textwrap
import warnings
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from harness.export.backend import build_fmu
from harness.export.frontend import ModelicaError, load_model

import sys
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "export"))
from backend_support import Driver  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
LIBRARY = ROOT / "modelica" / "GridSync"
TESTS = Path(__file__).parent / "models" / "BlockTests.mo"
MODELS = ("Chain", "Controls", "Outer")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("blocks")
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a C compiler warning fails the tests
        return {m: build_fmu(load_model([LIBRARY, TESTS], f"BlockTests.{m}"), out / f"{m}.fmu")
                for m in MODELS}


def advance(d: Driver, t_end: float, h: float = 0.01):
    n0, t0 = 0, d.time
    while d.time < t_end - 1e-12:
        n0 += 1
        t_next = min(t0 + n0 * h, t_end)
        d.fmu.doStep(d.time, t_next - d.time)
        d.time = t_next


@pytest.mark.parametrize("model", MODELS)
def test_every_fmu_validates_and_simulates(fmus, model):
    assert validate_fmu(str(fmus[model])) == []
    res = fmpy.simulate_fmu(str(fmus[model]), stop_time=0.5, output_interval=0.01)
    assert res["time"][-1] == pytest.approx(0.5)


def test_chain_against_the_analytic_response(fmus, tmp_path):
    # x = 2 (1 - exp(-t/0.1)) for u = 1; y = min(x, 1.5); the hysteresis switches on when
    # x rises above 1.0 (t = 0.1 ln 2) and, after u drops to 0 at t = 0.5, off when x falls
    # below 0.5: x(0.5) exp(-(t - 0.5)/0.1) = 0.5
    d = Driver(fmus["Chain"], tmp_path)
    try:
        d.init()
        for t in (0.05, 0.1, 0.2, 0.3, 0.5):
            advance(d, t)
            x = 2 * (1 - math.exp(-t / 0.1))
            assert d.get("x") == pytest.approx(x, abs=1e-9)
            assert d.get("y") == pytest.approx(min(x, 1.5), abs=1e-9)
        assert d.get("t_on") == pytest.approx(0.1 * math.log(2), abs=1e-9)
        assert d.get("on") and d.get("t_off") == -1
        x05 = 2 * (1 - math.exp(-5))
        d.set("u", 0.0)
        advance(d, 1.0)
        assert d.get("x") == pytest.approx(x05 * math.exp(-5), abs=1e-9)
        assert d.get("t_off") == pytest.approx(0.5 + 0.1 * math.log(x05 / 0.5), abs=1e-9)
        assert not d.get("on")
    finally:
        d.close()


def test_pi_anti_windup_and_reset_rate_limiter_sample_hold_sum(fmus, tmp_path):
    d = Driver(fmus["Controls"], tmp_path)
    try:
        d.init()
        advance(d, 0.25)
        # rate limiter: rises at Rising = 2 /s from 0 towards u = 1 (exact for a ramp)
        assert d.get("y_rate") == pytest.approx(0.5, abs=1e-12)
        assert d.get("y_sum") == pytest.approx(3 * 1.0 - 0.5, abs=1e-12)   # k1 = 3, k2 = -1
        # sample-and-hold of time, period 0.1: the value of the last instant, 0.2
        assert d.get("y_held") == pytest.approx(0.2, abs=1e-12)
        advance(d, 0.3)
        # PI: v = 1 + 10 t reaches yMax = 2 at t = 0.1; the integrator then stops at 1 (the
        # limit is a relation in a continuous equation, seen within one internal step: at
        # most ki*h = 0.01 more); without anti-windup x would be 1 + 10*0.3 = 4
        assert d.get("y_pi") == pytest.approx(2.0, abs=1e-12)
        x03 = d.get("x_pi")
        assert 1.0 <= x03 <= 1.0 + 10 * 1e-3
        d.set("e", -1.0)
        advance(d, 0.35)
        # unwinds at once: der(x) = ki*u = -10
        assert d.get("x_pi") == pytest.approx(x03 - 0.5, abs=1e-12)
        assert d.get("y_pi") == pytest.approx(-1.0 + x03 - 0.5, abs=1e-12)
        d.set("rst", True)                     # rising edge: x := x_reset = 0.25
        advance(d, 0.36)
        assert d.get("x_pi") == pytest.approx(0.25 - 10 * 0.01, abs=1e-12)
    finally:
        d.close()


def test_connector_arrays_in_for_loops_and_connects_inside_a_sub_component(fmus, tmp_path):
    # z[k] = k*u (u = 2); w: gain 3 then a lag T = 0.2 s of fan.y[1] = 2, inside 'sub'
    d = Driver(fmus["Outer"], tmp_path)
    try:
        d.init()
        advance(d, 0.4)
        assert [d.get(f"z[{k}]") for k in (1, 2, 3)] == [2.0, 4.0, 6.0]
        assert d.get("w") == pytest.approx(6 * (1 - math.exp(-0.4 / 0.2)), abs=1e-9)
    finally:
        d.close()


def test_connects_become_the_equations_they_mean():
    flat = load_model([LIBRARY, TESTS], "BlockTests.Chain")
    by_target = {e.target: e for e in flat.equations if hasattr(e, "target")}
    assert by_target["g.u"].value.name == "u"             # connect(u, g.u)
    assert by_target["lag.u"].value.name == "g.y"         # connect(g.y, lag.u)
    assert by_target["y"].value.name == "lim.y"           # connect(lim.y, y)
    assert {v.name: v.causality for v in flat.variables}["on"] == "output"


# ---------------------------------------------------------------------------- errors

def _load(tmp_path, text: str, model: str = "P.M"):
    path = tmp_path / "P.mo"
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return path, lambda: load_model([LIBRARY, path], model)


def _line(path: Path, needle: str) -> int:
    return next(k for k, t in enumerate(path.read_text().splitlines(), 1) if needle in t)


ERRORS = {
    "two outputs": ("""
        package P
          model M
            GridSync.Blocks.Gain a;
            GridSync.Blocks.Gain b;
          equation
            a.u = 1;
            b.u = 2;
            connect(a.y, b.y);
          end M;
        end P;
        """, "connect(a.y, b.y);", "connect(a.y, b.y) connects two outputs (signal sources): "
                                   "the output 'a.y' of a sub-component and the output 'b.y'"),
    "two inputs": ("""
        package P
          model M
            GridSync.Blocks.Gain a;
            GridSync.Blocks.Gain b;
          equation
            connect(a.u, b.u);
          end M;
        end P;
        """, "connect(a.u, b.u);", "connect(a.u, b.u) connects two inputs (signal sinks) and "
                                   "no output drives them"),
    "own input to a sub-component output": ("""
        package P
          model M
            GridSync.Blocks.RealInput u;
            GridSync.Blocks.Gain a;
          equation
            a.u = 1;
            connect(u, a.y);
          end M;
        end P;
        """, "connect(u, a.y);", "connect(u, a.y) connects two outputs (signal sources): the "
                                 "input 'u' and the output 'a.y' of a sub-component"),
    "dangling input": ("""
        package P
          model M
            GridSync.Blocks.RealOutput y;
            GridSync.Blocks.Gain a;
            GridSync.Blocks.Gain b;
          equation
            a.u = 1;
            connect(a.y, y);
          end M;
        end P;
        """, "GridSync.Blocks.Gain b;", "input 'b.u' of sub-component 'b' is not connected"),
    "flow": ("""
        package P
          connector Pin
            Real v;
            flow Real i;
          end Pin;
          model M
            Pin p;
          end M;
        end P;
        """, "flow Real i;", "'flow'/'stream' variables (acausal connectors) are not supported"),
    "flow in a model": ("""
        package P
          model M
            flow Real i;
          end M;
        end P;
        """, "flow Real i;", "'flow' variables (acausal connectors) are not supported"),
}


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_connect_errors_with_file_and_line(tmp_path, case):
    text, needle, words = ERRORS[case]
    path, load = _load(tmp_path, text)
    with pytest.raises(ModelicaError) as info:
        load()
    message = str(info.value)
    assert message.startswith(f"{path}:{_line(path, needle)}: "), message
    assert words in message, message


def test_connect_error_through_the_cli(tmp_path, capsys):
    from harness.cli import main
    path = tmp_path / "Q.mo"
    path.write_text(textwrap.dedent("""
        package Q
          connector RealInput = input Real;
          connector RealOutput = output Real;
          block G
            RealInput u;
            RealOutput y;
          equation
            y = 2*u;
          end G;
          model M
            G g;
          end M;
        end Q;
        """).lstrip("\n"))
    out = tmp_path / "M.fmu"
    assert main(["export", str(path), "--model", "Q.M", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:11: input 'g.u' of sub-component 'g' is not connected" in err, err
    assert "(the input is declared at " + f"{path}:5)" in err, err
    assert "Traceback" not in err and not out.exists()
