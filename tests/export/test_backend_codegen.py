"""Generated C for expressions, built-ins and user functions, checked against Python references."""
from __future__ import annotations

import math

import pytest
from fmpy.fmi1 import FMICallException

from harness.export.backend import build_fmu
from harness.export.ir import (Assign, Binary, Call, Const, Equation, For, Function, If, IndexedRef, Ref, Unary,
                               Variable, While)

from backend_support import Driver, flat, real

# (name, Modelica built-in call, Python reference after the Modelica specification)
X, Y = -7.5, 2.0
BUILTIN_CASES = [
    ("mod", Call("mod", (Ref("a"), Ref("b"))), X - math.floor(X / Y) * Y),
    ("rem", Call("rem", (Ref("a"), Ref("b"))), X - math.trunc(X / Y) * Y),
    ("div", Call("div", (Ref("a"), Ref("b"))), float(math.trunc(X / Y))),
    ("sign", Call("sign", (Ref("a"),)), -1.0),
    ("min", Call("min", (Ref("a"), Ref("b"))), X),
    ("max", Call("max", (Ref("a"), Ref("b"))), Y),
    ("floor", Call("floor", (Ref("a"),)), -8.0),
    ("ceil", Call("ceil", (Ref("a"),)), -7.0),
    ("integer", Call("integer", (Ref("a"),)), -8.0),
    ("abs", Call("abs", (Ref("a"),)), 7.5),
    ("atan2", Call("atan2", (Ref("b"), Ref("a"))), math.atan2(Y, X)),
    ("log10", Call("log10", (Ref("b"),)), math.log10(Y)),
    ("pow", Binary("^", Ref("a"), Const(2)), X ** 2),
    ("intdiv", Binary("/", Const(7), Const(2)), 3.5),      # '/' is Real division, also on Integers
    ("neg", Unary("-", Ref("b")), -Y),
    ("tanh", Call("tanh", (Ref("b"),)), math.tanh(Y)),
]


def builtin_model():
    outs = [real(n, "output") for n, _, _ in BUILTIN_CASES]
    return flat("Test.Builtins", [real("a", "input", start=X), real("b", "input", start=Y), *outs],
                [Equation(n, e) for n, e, _ in BUILTIN_CASES],
                outputs={n: (["a", "b"]) for n, _, _ in BUILTIN_CASES})


def test_builtins_follow_the_modelica_definitions(tmp_path):
    d = Driver(build_fmu(builtin_model(), tmp_path / "B.fmu"), tmp_path)
    try:
        d.init()
        for name, _, expected in BUILTIN_CASES:
            assert d.get(name) == pytest.approx(expected, rel=1e-15, abs=1e-15), name
    finally:
        d.close()


def function_model():
    """powsum(x, n) = sum_{k=1..n} x^k through a local array, a for loop, a while loop and a call of
    clip(v, lo, hi) = min(max(v, lo), hi) (if-statements); count(n) counts down an Integer."""
    clip = Function("Test_clip", (("v", "Real"), ("lo", "Real"), ("hi", "Real")), (("y", "Real"),), (),
                    (Assign("y", Ref("v")),
                     If(((Binary("<", Ref("y"), Ref("lo")), (Assign("y", Ref("lo")),)),
                         (Binary(">", Ref("y"), Ref("hi")), (Assign("y", Ref("hi")),))))))
    powsum = Function(
        "Test_powsum", (("x", "Real"), ("n", "Integer")), (("s", "Real"),),
        (("p", "Real", 8), ("k", "Integer", 0)),
        (For("i", Const(1), Ref("n"), Const(1),
             (Assign("p", Binary("^", Ref("x"), Ref("i")), index=Ref("i")),)),
         Assign("s", Const(0.0)),
         Assign("k", Ref("n")),
         While(Binary(">", Ref("k"), Const(0)),
               (Assign("s", Binary("+", Ref("s"), IndexedRef("p", Ref("k")))),
                Assign("k", Binary("-", Ref("k"), Const(1))))),
         Assign("s", Call("Test_clip", (Ref("s"), Const(-100.0), Const(100.0))))))
    return flat("Test.Functions",
                [real("x", "input", start=1.5), Variable("n", "Integer", "parameter", "fixed", start=4),
                 real("y", "output")],
                [Equation("y", Call("Test_powsum", (Ref("x"), Ref("n"))))],
                functions=[clip, powsum], outputs={"y": ["x"]})


def test_user_functions(tmp_path):
    d = Driver(build_fmu(function_model(), tmp_path / "F.fmu"), tmp_path)
    try:
        d.init()
        assert d.get("y") == pytest.approx(sum(1.5 ** k for k in range(1, 5)), rel=1e-15)
        d.set("x", 3.0)
        assert d.get("y") == 100.0                 # 120 clipped by the nested call
    finally:
        d.close()


def test_array_index_out_of_range_is_an_error(tmp_path):
    d = Driver(build_fmu(function_model(), tmp_path / "F.fmu"), tmp_path)
    try:
        d.fmu.setupExperiment(startTime=0.0)
        d.fmu.enterInitializationMode()
        d.set("n", 9)                              # p has 8 elements
        with pytest.raises(FMICallException):
            d.get("y")
        assert any("index 9 of Test_powsum.p is outside 1..8" in m for m in d.errors()), d.log
    finally:
        d.close()


def test_repeated_math_calls_on_a_variable_are_hoisted():
    """sin(x) written twice is computed once, first; a variable the lines assign is left alone."""
    from harness.export.backend.codegen import _hoist_calls
    lines = ["    m->dr[3] = sin((double)m->r[1]) * m->dr[1];",
             "    m->dr[4] = cos((double)m->r[1]) + sin((double)m->r[1]);",
             "    m->r[2] = 1.0;",
             "    m->dr[5] = exp((double)m->r[2]) + exp((double)m->r[2]) + cos((double)m->r[7]);"]
    out = _hoist_calls(lines)
    assert out[0] == "    const double gs_call0 = sin((double)m->r[1]);"
    assert len(out) == len(lines) + 1
    assert out[1] == "    m->dr[3] = gs_call0 * m->dr[1];"
    assert out[2] == "    m->dr[4] = cos((double)m->r[1]) + gs_call0;"     # cos once: not hoisted
    assert out[4] == lines[3]                        # r[2] is assigned here; cos(r[7]) occurs once
