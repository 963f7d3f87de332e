"""User functions with several outputs: ``(a, , c) := f(x)`` in algorithm sections, in
when-statements and inside functions, with their values, derivatives and errors."""
from __future__ import annotations

import textwrap
import warnings

import pytest

from harness.export.frontend import ModelicaError, load_model
from harness.export.pipeline import export

from backend_support import Driver

SOURCE = """
package P
  function polar "magnitude, angle and a flag of a point"
    input Real x;
    input Real y;
    output Real r;
    output Real phi;
    output Boolean right;
  algorithm
    r := sqrt(x*x + y*y);
    phi := atan2(y, x);
    right := x > 0;
  end polar;

  function swap "the outputs in the other order: the targets are read as arguments"
    input Real a;
    input Integer b;
    output Integer c;
    output Real d;
  algorithm
    c := b;
    d := a;
  end swap;

  function rotated "(x, y) turned by phi, through polar: a call with several outputs in a function"
    input Real x;
    input Real y;
    input Real phi;
    output Real xr;
    output Real yr;
  protected
    Real r;
    Real a;
  algorithm
    (r, a) := polar(x, y);
    xr := r*cos(a + phi);
    yr := r*sin(a + phi);
  end rotated;

  function hold "the state unless set: an output's binding reads an input"
    input Real state;
    input Boolean set;
    input Real value;
    output Real y = state;
  algorithm
    if set then
      y := value;
    end if;
  end hold;

  model M
    input Real u;
    input Real v;
    output Real r;
    output Real phi;
    output Real xr;
    output Real yr;
    output Real first "polar(u, v) as an expression: its first output";
    output Real flag;
    discrete output Real held(start = 0.5);
    discrete output Integer n(start = 3);
    discrete output Real latch(start = 2);
  protected
    Boolean right;
  algorithm
    (r, phi, right) := polar(u, v);
    (xr, yr) := rotated(u, v, 0.25);
    first := polar(u, v);
    flag := if right then 1 else 0;
  algorithm
    when sample(0, 0.1) then
      (n, held) := swap(held + 1, n + 1);
      latch := hold(latch, n > 4, 7);
    end when;
  end M;

  model Partial
    input Real u;
    output Real phi;
  algorithm
    (, phi) := polar(u, 1);
  end Partial;
end P;
"""


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("multi")
    src = out / "P.mo"
    src.write_text(textwrap.dedent(SOURCE).lstrip("\n"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a C compiler warning fails the tests
        return {m: export(src, f"P.{m}", out / f"{m}.fmu") for m in ("M", "Partial")}


def test_every_output_reaches_its_target(fmus, tmp_path):
    import math
    d = Driver(fmus["M"], tmp_path)
    try:
        d.init(u=-3.0, v=4.0)
        assert d.get("r") == 5.0
        assert d.get("phi") == math.atan2(4.0, -3.0)
        assert d.get("flag") == 0.0
        assert d.get("first") == 5.0
        # rotated() calls polar() with two outputs: r (cos, sin)(phi + 0.25), the same bits
        assert d.get("xr") == 5.0 * math.cos(math.atan2(4.0, -3.0) + 0.25)
        assert d.get("yr") == 5.0 * math.sin(math.atan2(4.0, -3.0) + 0.25)
        d.set("u", 3.0)
        assert d.get("flag") == 1.0
    finally:
        d.close()


def test_arguments_are_read_before_any_target_is_set(fmus, tmp_path):
    # (n, held) := swap(held + 1, n + 1) at every sample: n <- n + 1, held <- held + 1,
    # each from the values before the statement (a target set first would feed the other)
    d = Driver(fmus["M"], tmp_path)
    try:
        d.init(u=1.0, v=0.0)
        d.fmu.doStep(0.0, 0.15)             # the sample at 0.1
        assert d.get("n") == 4
        assert d.get("latch") == 2.0        # hold() kept its input through the binding
        d.fmu.doStep(0.15, 0.2)             # samples at 0.2, 0.3
        d.time = 0.35
        assert d.get("n") == 6
        assert d.get("held") == 3.5
        assert d.get("latch") == 7.0
    finally:
        d.close()


def test_derivatives_of_every_output(fmus, tmp_path):
    d = Driver(fmus["M"], tmp_path)
    try:
        d.init()
        u, v, du, dv = 1.2, -0.7, 0.3, 0.9
        d.set("u", u)
        d.set("v", v)
        d.fmu.setRealInputDerivatives([d.vr("u"), d.vr("v")], [1, 1], [du, dv])
        names = ["r", "phi", "xr", "yr", "first"]
        got = dict(zip(names, d.fmu.getRealOutputDerivatives([d.vr(n) for n in names], [1] * 5)))
        r2 = u * u + v * v
        dr = (u * du + v * dv) / r2 ** 0.5
        dphi = (u * dv - v * du) / r2
        assert got["r"] == pytest.approx(dr, rel=1e-14)
        assert got["first"] == pytest.approx(dr, rel=1e-14)
        assert got["phi"] == pytest.approx(dphi, rel=1e-14)
        # xr + j yr = (u + j v) exp(j 0.25): a rotation of the input derivative
        import math
        c, s = math.cos(0.25), math.sin(0.25)
        assert got["xr"] == pytest.approx(c * du - s * dv, rel=1e-13)
        assert got["yr"] == pytest.approx(s * du + c * dv, rel=1e-13)
    finally:
        d.close()


def test_an_empty_slot_skips_an_output(fmus, tmp_path):
    import math
    d = Driver(fmus["Partial"], tmp_path)
    try:
        d.init(u=-1.0)
        assert d.get("phi") == math.atan2(1.0, -1.0)
    finally:
        d.close()


BAD = {
    "too many targets": ("""
        package P
          function f
            input Real x;
            output Real a;
            output Real b;
          algorithm
            a := x;
            b := x;
          end f;
          model M
            output Real y1;
            output Real y2;
            output Real y3;
          algorithm
            (y1, y2, y3) := f(time);
          end M;
        end P;
        """, 15, "function P.f has 2 output(s), but 3 targets are given"),
    "not a function call": ("""
        package P
          model M
            output Real y1;
            output Real y2;
          algorithm
            (y1, y2) := sin(time);
          end M;
        end P;
        """, 6, "must be a call of a user function"),
    "wrong argument count": ("""
        package P
          function f
            input Real x;
            output Real a;
            output Real b;
          algorithm
            a := x;
            b := x;
          end f;
          model M
            output Real y1;
            output Real y2;
          algorithm
            (y1, y2) := f(time, 1);
          end M;
        end P;
        """, 14, "takes 1 argument(s), got 2"),
    "target twice": ("""
        package P
          function f
            input Real x;
            output Real a;
            output Real b;
          algorithm
            a := x;
            b := x;
          end f;
          model M
            output Real y1;
          algorithm
            (y1, y1) := f(time);
          end M;
        end P;
        """, 13, "'y1' is assigned twice"),
    "user function in a parameter binding": ("""
        package P
          function f
            input Real x;
            output Real a;
          algorithm
            a := 2*x;
          end f;
          model M
            parameter Real p = 1;
            parameter Real q = f(p);
            output Real y = q*time;
          end M;
        end P;
        """, 10, "parameter 'q': its value cannot be evaluated at export"),
    "tuple equation": ("""
        package P
          function f
            input Real x;
            output Real a;
            output Real b;
          algorithm
            a := x;
            b := x;
          end f;
          model M
            output Real y1;
            output Real y2;
          equation
            (y1, y2) = f(time);
          end M;
        end P;
        """, 14, "'(a, b) := f(x);' in an algorithm section"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_multiple_assignments_name_the_line(tmp_path, case):
    text, line, words = BAD[case]
    path = tmp_path / "P.mo"
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    with pytest.raises(ModelicaError) as exc:
        load_model(path, "P.M", None)
    msg = str(exc.value)
    assert f"P.mo:{line}:" in msg, msg
    assert words in msg, msg
