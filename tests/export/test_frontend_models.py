"""Front end: the FlatModel of each construct of the subset, checked against hand
derivations of what the Modelica semantics say."""
from pathlib import Path

import pytest

from harness.export import ir
from harness.export.frontend import ModelicaError, load_model
from harness.export.frontend.evaluate import evaluate

TEST_MO = Path(__file__).parent / "models" / "Test.mo"
R, C, B = ir.Ref, ir.Const, ir.Binary


def load(name, overrides=None):
    return load_model(TEST_MO, f"Test.{name}", overrides)


def targets(m):
    return [b.target if isinstance(b, ir.Equation) else b.outputs for b in m.equations]


def test_package_constant_inlined_and_start_from_parameter():
    m = load("Oscillator")
    assert m.variable("w").start == 4.0         # 2*K with K = 2.0
    assert m.variable("w").causality == "parameter"
    # x(start = x0): an initial equation so that changing x0 changes x(0)
    assert m.initial_equations == [ir.Equation("x", R("x0"), f"{TEST_MO}:19")]
    assert m.variable("x").start == 1.0
    assert m.output_dependencies == {"x": [], "v": []}
    assert {v.name for v in m.variables if v.is_state} == {"x", "v"}


def test_explicit_forms_are_matched_and_sorted():
    m = load("Gain")
    # 'k*u = a' is solved for a, 'z = y' is sorted after y's equation
    assert targets(m) == ["a", "y", "z"]
    assert m.equations[0].value == B("*", R("k"), R("u"))
    assert m.equations[1].value == B("+", R("a"), C(4.0))   # K2 = 2*K
    assert m.output_dependencies == {"y": ["u"], "z": ["u"]}
    k = m.variable("k")
    assert (k.causality, k.variability) == ("parameter", "tunable")
    assert m.variable("z").unit == "V"


def test_dependent_parameter_bindings_in_dependency_order():
    m = load("DependentParams")
    assert m.parameter_order == ["b", "c", "on"]
    c = m.variable("c")
    assert c.causality == "calculatedParameter"
    assert c.binding == B("+", R("b"), C(1))
    assert c.start == 4.0                        # c = 2*1.5 + 1
    assert m.variable("a").causality == "parameter"
    assert m.variable("on").start is True


def test_overrides_apply_before_evaluation():
    m = load("DependentParams", {"a": "2.5", "n": "0"})
    assert m.variable("a").start == 2.5
    assert m.variable("c").start == 6.0          # 2*2.5 + 1
    assert m.variable("on").start is False
    m = load("DependentParams", {"c": "a"})      # binding replaced by an override
    assert m.variable("c").binding == R("a")


def test_extends_with_modifiers_and_subcomponent():
    m = load("Derived")
    assert m.variable("T").start == 0.5 and m.variable("gain").start == 2.0
    assert m.variable("inner_lag.T").start == 0.25
    assert m.variable("inner_lag.gain").start == 1.0
    assert m.variable("inner_lag.x").start == 1.0
    # a sub-component's input is an ordinary local wired by an equation
    assert m.variable("inner_lag.u").causality == "local"
    order = targets(m)
    assert order.index("y") < order.index("inner_lag.u")
    assert order.index("inner_lag.y") < order.index("y2")
    assert m.output_dependencies == {"y2": [], "y": []}


def test_arrays_expanded_with_structural_N():
    m = load("Arrays", {"N": "5"})
    n = m.variable("N")
    assert (n.causality, n.variability, n.start) == ("local", "constant", 5)
    assert [v.name for v in m.variables if v.causality == "input"] == \
        [f"i_re[{k}]" for k in range(1, 6)]
    eqs = {b.target: b.value for b in m.equations}
    assert eqs["v[3]"] == B("*", R("g[3]"), R("i_re[3]"))
    assert eqs["acc[5]"] == B("+", R("acc[4]"), R("v[5]"))
    assert eqs["acc[1]"] == R("v[1]")
    # the running sum's order follows its dependencies
    order = targets(m)
    assert [order.index(f"acc[{k}]") for k in range(1, 6)] == \
        sorted(order.index(f"acc[{k}]") for k in range(1, 6))
    values = {f"g[{k}]": 2.0 for k in range(1, 6)}
    values.update({f"v[{k}]": float(k) for k in range(1, 6)})
    assert evaluate(eqs["total"], values) == 15.0
    assert m.output_dependencies["v[2]"] == ["i_re[2]"]
    assert m.output_dependencies["total"] == [f"i_re[{k}]" for k in range(1, 6)]


def test_user_function():
    m = load("UseFunction")
    assert m.equations == [ir.Equation("y", ir.Call("Test_clampedSquare", (R("u"), C(4.0))),
                                       f"{TEST_MO}:114")]
    (f,) = m.functions
    assert f.name == "Test_clampedSquare"
    assert f.inputs == (("x", "Real"), ("limit", "Real"))
    assert f.outputs == (("y", "Real"),)
    assert f.locals == (("parts", "Real", 3), ("i", "Integer", 0))
    kinds = [type(s).__name__ for s in f.body]
    assert kinds == ["For", "Assign", "Assign", "While", "Assign", "If"]
    loop = f.body[0]
    assert (loop.var, loop.start, loop.stop, loop.step) == ("k", C(1), C(3), C(1))
    assert loop.body == (ir.Assign("parts", B("/", R("x"), C(3)), R("k")),)
    assert m.output_dependencies == {"y": ["u"]}


def test_sample_counter_is_discrete_and_independent_of_inputs():
    m = load("Counter")
    (w,) = m.when_clauses
    ((cond, body),) = w.branches
    assert cond == ir.Sample(0, C(0), R("period"))
    assert m.samples == [cond]
    assert body == (ir.Assign("count", B("+", ir.Pre("count"), C(1))),
                    ir.Assign("tick", ir.Time()))
    for name in ("count", "tick"):
        v = m.variable(name)
        assert (v.causality, v.variability) == ("output", "discrete")
    assert m.variable("tick").start == 0.0
    assert m.output_dependencies == {"count": [], "tick": []}
    assert m.equations == []


def test_event_operators_lowered():
    m = load("Events")
    w_edge, w_change, w_multi = m.when_clauses
    assert w_edge.branches[0][0] == B("and", R("high"), ir.Unary("not", ir.Pre("high")))
    assert w_change.branches[0][0] == B("<>", R("level"), ir.Pre("level"))
    # {initial(), sample(...)} fires on either: one branch per element, same body;
    # the body is sorted (held before doubled reads it), reinit comes last
    conds = [c for c, _ in w_multi.branches]
    assert conds == [ir.Initial(), ir.Sample(0, C(0.1), C(0.1)), B("<", R("x"), C(0.1))]
    assert w_multi.branches[0][1] == w_multi.branches[1][1] == (
        ir.Assign("held", R("x")), ir.Assign("doubled", B("*", C(2), R("held"))))
    assert w_multi.branches[2][1] == (ir.Assign("held", C(0)), ir.Assign("doubled", C(0)),
                                      ir.Reinit("x", C(1)))
    # Integer/Boolean variables are discrete even when defined by equations
    assert m.variable("high").variability == "discrete"
    assert m.variable("level").variability == "discrete"
    assert m.variable("held").start == -1.0
    assert targets(m) == ["der(x)", "high", "level"]
    assert m.output_dependencies == {"x": [], "rises": [], "changes": []}


def test_initial_equations_sorted():
    m = load("InitialEq")
    # 'b = 2*a' reads a, whose start reads x0: a's equation goes first
    assert [(e.target, e.value) for e in m.initial_equations] == [
        ("n", C(3)), ("a", R("x0")), ("b", B("*", C(2), R("a")))]


def test_algorithm_section_unrolled_with_exact_dependencies():
    m = load("Algorithmic", {"N": "3"})
    (blk,) = m.equations
    assert isinstance(blk, ir.AlgorithmBlock)
    assert set(blk.outputs) == {"s", "m"}
    assert set(blk.inputs) == {"u[1]", "u[2]", "u[3]"}
    values = {"u[1]": 1.0, "u[2]": 5.0, "u[3]": 2.0}
    env = dict(values)
    for st in blk.statements:          # run the unrolled statements by hand
        _exec(st, env)
    assert (env["s"], env["m"]) == (8.0, 5.0)


def _exec(st, env):
    if isinstance(st, ir.Assign):
        env[st.target] = evaluate(st.value, env)
    elif isinstance(st, ir.If):
        for cond, body in st.branches:
            if evaluate(cond, env):
                for s in body:
                    _exec(s, env)
                return
        for s in st.else_:
            _exec(s, env)


def test_asserts_carry_file_and_line():
    m = load("Asserts")
    assert m.asserts == [
        ir.Assert(B(">", R("T"), C(0)), f"{TEST_MO}:196: T must be positive"),
        ir.Assert(B("<", R("u"), C(10)), f"{TEST_MO}:197: u too large"),
    ]


def test_if_equation_becomes_if_expressions():
    m = load("IfEquation")
    eqs = {b.target: b.value for b in m.equations}
    for u, y, z in ((2.0, 2.0, 1), (-0.5, 0, 2), (-3.0, 3.0, 3)):
        assert evaluate(eqs["y"], {"u": u}) == y
        assert evaluate(eqs["z"], {"u": u}) == z


def test_annotations():
    m = load("Lag")
    assert m.max_step == 1e-5
    assert m.default_experiment == {"startTime": 0.0, "stopTime": 1.0, "stepSize": 1e-3}
    assert load("Gain").max_step == 1e-4      # default without the annotation


def test_deterministic():
    a = load("Events")
    b = load("Events")
    assert repr(a) == repr(b)


@pytest.mark.parametrize("model, N", [("GridSync.CollectorNetwork", "5")])
def test_gridsync_collector_network(model, N):
    root = Path(__file__).parents[2] / "modelica" / "GridSync"
    if not root.is_dir():
        pytest.skip("GridSync models not present")
    m = load_model(root, model, {"M": "4", "N": N, "bus_parent": "{0, 1, 2, 2}",
                                 "conv_bus": "{2, 3, 3, 4, 4}"})
    assert m.variable("N").start == 5 and m.variable("M").start == 4
    assert len([v for v in m.variables if v.causality == "input"]) == 2 + 2 * 5
    # i0_re is the sum of the real parts of the currents only (listed exactly); the voltages
    # are declared on every input (None: the FMI 2.0 default)
    assert m.output_dependencies["i0_re"] == [f"i_re[{k}]" for k in range(1, 6)]
    assert m.output_dependencies["u_re[3]"] is None and m.output_dependencies["ub_im[4]"] is None
    # the topology is structural: the sweeps are straight-line code, O(M + N)
    (sweep,) = [b for b in m.equations if isinstance(b, ir.AlgorithmBlock)]
    assert not any(isinstance(st, ir.If) for st in sweep.statements)
    assert len(sweep.statements) == 2 * 4 + 2 * 5 + 2 + 2 * 4


def test_function_binding_first_and_callees_first():
    m = load("UseOffset")
    assert [f.name for f in m.functions] == ["Test_clampedSquare", "Test_offset"]
    offset = m.functions[1]
    assert offset.body == (
        ir.Assign("b", C(1)),
        ir.Assign("b", B("+", R("b"), ir.Call("Test_clampedSquare", (R("a"), C(100))))))
    (eq,) = m.equations
    assert eq.target == "y" and eq.source == f"{TEST_MO}:227"
    assert m.variable("y").description == "a declaration equation"


def test_same_model_under_different_hash_seeds():
    import os
    import subprocess
    import sys
    code = ("import sys; from harness.export.frontend import load_model; "
            "print(repr(load_model(sys.argv[1], 'Test.Events')) + "
            "repr(load_model(sys.argv[1], 'Test.Arrays', {'N': '5'})))")
    outs = set()
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        outs.add(subprocess.run([sys.executable, "-c", code, str(TEST_MO)], env=env,
                                check=True, capture_output=True, text=True,
                                cwd=Path(__file__).parents[2]).stdout)
    assert len(outs) == 1


def test_if_equation_in_when_body():
    m = load("WhenIf")
    ((cond, body),) = m.when_clauses[0].branches
    big = B(">", R("u"), C(3))
    assert body == (ir.Assign("s", ir.IfExpr(big, C(1), C(2))),
                    ir.Assign("t", ir.IfExpr(big, B("+", ir.Pre("t"), C(1)), ir.Pre("t"))))
    # sampled outputs hold their value: no direct feedthrough from u
    assert m.output_dependencies == {"s": [], "t": []}


def test_export_time_parent_array_selects_branches():
    m = load("Tree")
    assert [m.variable(f"parent[{k}]").variability for k in range(1, 5)] == ["constant"] * 4
    eqs = {b.target: b.value for b in m.equations}
    assert eqs["v[1]"] == B("-", R("u0"), R("d[1]"))
    assert eqs["v[4]"] == B("-", R("v[3]"), R("d[4]"))
    # v[4] = v[3] - d[4] = (v[1] - d[3]) - d[4] = u0 - d[1] - d[3] - d[4]
    assert m.output_dependencies["v[4]"] == ["u0", "d[1]", "d[3]", "d[4]"]
    order = targets(m)
    assert order.index("v[1]") < order.index("v[3]") < order.index("v[4]")
    m = load("Tree", {"parent": "{0, 1, 2, 3}"})
    assert m.output_dependencies["v[4]"] == ["u0", "d[1]", "d[2]", "d[3]", "d[4]"]


def test_when_equation_per_array_element():
    m = load("Counters")
    assert [c for w in m.when_clauses for c, _ in w.branches] == [
        ir.Sample(k, C(0), R(f"period[{k + 1}]")) for k in range(3)]
    assert m.when_clauses[2].branches[0][1] == (
        ir.Assign("n[3]", B("+", ir.Pre("n[3]"), C(3))),)
    assert len(m.samples) == 3


def test_structural_size_of_a_subcomponent():
    m = load("TwoArrays")
    assert m.variable("a.N").start == 2
    assert [v.name for v in m.variables if v.name.startswith("a.v[")] == ["a.v[1]", "a.v[2]"]
    # a.i_re = {1.0, 2.0} fixes the size: N = 3 is an error with the equation's line
    with pytest.raises(ModelicaError, match=r"Test.mo:\d+: array sizes differ in equation: 3 = 2"):
        load("TwoArrays", {"a.N": "3"})
