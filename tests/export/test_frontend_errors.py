"""Front end: every rejected construct and every model error names its file and line."""
import textwrap

import pytest

from harness.errors import UserError
from harness.export.frontend import ModelicaError, load_model


def _load(tmp_path, text, model="P.M", overrides=None, name="P.mo"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return path, lambda: load_model(path, model, overrides)


# (source, 1-based line of the offending construct, words the message must contain)
CASES = {
    "syntax error": ("""
        package P
          model M
            Real x
          equation
            x = 1;
          end M;
        end P;
        """, 4, "syntax error"),
    "undefined name": ("""
        package P
          model M
            output Real y;
          equation
            y = 2*nosuch;
          end M;
        end P;
        """, 5, "undefined name 'nosuch'"),
    "named argument": ("""
        package P
          function f
            input Real a;
            input Real k;
            output Real b;
          algorithm
            b := k*a;
          end f;
          model M
            output Real y;
          equation
            y = f(1, k=2);
          end M;
        end P;
        """, 12, "named function argument"),
    "default input": ("""
        package P
          function f
            input Real a;
            input Real k = 2;
            output Real b;
          algorithm
            b := k*a;
          end f;
          model M
            output Real y;
          equation
            y = f(1, 3);
          end M;
        end P;
        """, 4, "has a default value"),
    "short-class connector with a modifier": ("""
        package P
          connector RealInput = input Real(unit = "V");
          model M
            RealInput u;
            output Real y;
          equation
            y = u;
          end M;
        end P;
        """, 2, "without modifiers or dimensions"),
    "connect": ("""
        package P
          model A
            output Real y;
          equation
            y = 1;
          end A;
          model M
            A a;
            A b;
          equation
            connect(a.y, b.y);
          end M;
        end P;
        """, 11, "connect(a.y, b.y) connects two outputs"),
    "inner": ("""
        package P
          model M
            inner Real g = 9.81;
            output Real y;
          equation
            y = g;
          end M;
        end P;
        """, 3, "inner/outer"),
    "outer": ("""
        package P
          model M
            output Real y;
            outer Real g;
          equation
            y = g;
          end M;
        end P;
        """, 4, "inner/outer"),
    "conditional component": ("""
        package P
          model A
            output Real y = 1;
          end A;
          model M
            parameter Boolean use_a = true;
            A a if use_a;
          end M;
        end P;
        """, 7, "conditional component"),
    "algebraic loop": ("""
        package P
          model M
            input Real u;
            output Real y;
            Real a;
          equation
            a = u + 0.5*y;
            y = 2*a;
          end M;
        end P;
        """, 7, "algebraic loop between"),
    "implicit equation": ("""
        package P
          model M
            output Real y;
          equation
            y*y = 2;
          end M;
        end P;
        """, 5, "not in explicit form"),
    "missing equation": ("""
        package P
          model M
            output Real y;
            Real z;
          equation
            y = 1;
          end M;
        end P;
        """, 4, "'z' has no equation"),
    "over-determined": ("""
        package P
          model M
            output Real y;
          equation
            y = 1;
            y = 2;
          end M;
        end P;
        """, 6, "over-determined"),
    "runtime index": ("""
        package P
          model M
            parameter Integer N = 2;
            parameter Integer parent[N] = {0, 1};
            input Real u[N];
            output Real v[N];
          equation
            v[1] = u[1];
            for k in 2:N loop
              v[k] = v[parent[k]] + u[k];
            end for;
          end M;
        end P;
        """, 10, "if-chain"),
    "parameter cycle": ("""
        package P
          model M
            parameter Real a = b;
            parameter Real b = a + 1;
            output Real y;
          equation
            y = a;
          end M;
        end P;
        """, 3, "cycle"),
    "assign a state in when": ("""
        package P
          model M
            output Real x(start = 0);
          equation
            der(x) = 1;
            when x > 1 then
              x = 0;
            end when;
          end M;
        end P;
        """, 7, "use reinit"),
    "edge of expression": ("""
        package P
          model M
            output Real x(start = 0);
            discrete Integer n(start = 0);
          equation
            der(x) = 1;
            when edge(x > 1) then
              n = pre(n) + 1;
            end when;
          end M;
        end P;
        """, 7, "introduce a Boolean"),
    "two whens assign one variable": ("""
        package P
          model M
            discrete Real a(start = 0);
          equation
            when time > 1 then
              a = 1;
            end when;
            when time > 2 then
              a = 2;
            end when;
          end M;
        end P;
        """, 9, "two when"),
    "if-equation branches differ": ("""
        package P
          model M
            input Real u;
            output Real y;
            output Real z;
          equation
            z = u;
            if u > 0 then
              y = 1;
            else
              z = 2;
            end if;
          end M;
        end P;
        """, 8, "same variables"),
    "unknown function": ("""
        package P
          model M
            output Real y;
          equation
            y = gamma(2.0);
          end M;
        end P;
        """, 5, "unknown function 'gamma'"),
    "wrong argument count": ("""
        package P
          function f
            input Real a;
            output Real b;
          algorithm
            b := a;
          end f;
          model M
            output Real y;
          equation
            y = f(1, 2);
          end M;
        end P;
        """, 11, "takes 1 argument"),
    "2-D array": ("""
        package P
          model M
            Real a[2, 2];
          end M;
        end P;
        """, 3, "1-D arrays only"),
    "String variable": ("""
        package P
          model M
            parameter String s = "x";
            output Real y = 1;
          end M;
        end P;
        """, 3, "type 'String'"),
    "index out of range": ("""
        package P
          model M
            parameter Integer N = 2;
            input Real u[N];
            output Real y;
          equation
            y = u[3];
          end M;
        end P;
        """, 7, "out of range"),
    "type alias": ("""
        package P
          type Voltage = Real(unit = "V");
          model M
            output Voltage y = 1;
          end M;
        end P;
        """, 2, "type alias"),
    "import": ("""
        package P
          model M
            import Modelica.Constants;
            output Real y = 1;
          end M;
        end P;
        """, 3, "import is not supported"),
    "array comprehension": ("""
        package P
          model M
            parameter Integer N = 3;
            output Real y;
          equation
            y = sum(k for k in 1:N);
          end M;
        end P;
        """, 6, "comprehension"),
    "reinit outside when": ("""
        package P
          model M
            Real x(start = 0);
          equation
            der(x) = 1;
            reinit(x, 0);
          end M;
        end P;
        """, 6, "only allowed inside a when"),
    "initial equation on algebraic": ("""
        package P
          model M
            output Real x(start = 0);
            Real a;
          initial equation
            a = 1;
          equation
            der(x) = -x;
            a = 2*x;
          end M;
        end P;
        """, 6, "states and discrete variables only"),
    "when-statement inside if": ("""
        package P
          model M
            discrete Real a(start = 0);
          algorithm
            if time > 0 then
              when time > 1 then
                a := 1;
              end when;
            end if;
          end M;
        end P;
        """, 6, "directly in an algorithm"),
    "flow variable": ("""
        package P
          model M
            flow Real i;
          end M;
        end P;
        """, 3, "'flow' variables"),
    "structural parameter without value": ("""
        package P
          model M
            parameter Integer N;
            Real a[N];
          equation
            a = fill(1.0, N);
          end M;
        end P;
        """, 3, "needs a value"),
    "modifier of a missing element (pymoca message, line recovered)": ("""
        package P
          model A
            parameter Real k = 1;
            output Real y = k;
          end A;
          model M
            A a(nosuch = 2);
          end M;
        end P;
        """, 7, "nosuch"),
    "undefined name in a declaration binding": ("""
        package P
          model M
            output Real y = 1;
            Real w = undefined2;
          end M;
        end P;
        """, 4, "undefined2"),
    "enumeration": ("""
        package P
          type Mode = enumeration(off, on);
          model M
            output Real y = 1;
          end M;
        end P;
        """, 2, "enumerations"),
    "replaceable": ("""
        package P
          model A
            output Real y = 1;
          end A;
          model M
            replaceable A a;
          end M;
        end P;
        """, 6, "replaceable"),
    "external function": ("""
        package P
          function f
            input Real a;
            output Real b;
          external "C";
          end f;
          model M
            output Real y = f(1);
          end M;
        end P;
        """, 5, "external functions"),
    "assertion level": ("""
        package P
          model M
            output Real y = time;
          equation
            assert(y < 1, "late", AssertionLevel.warning);
          end M;
        end P;
        """, 5, "assertion level"),
    "when inside initial equation": ("""
        package P
          model M
            discrete Real a(start = 0);
          initial equation
            when time > 1 then
              a = 1;
            end when;
          equation
            when time > 2 then
              a = 2;
            end when;
          end M;
        end P;
        """, 5, "not allowed in 'initial equation'"),
    "named argument in a sub-component modifier expression": ("""
        package P
          function f
            input Real a;
            output Real b;
          algorithm
            b := a;
          end f;
          model A
            parameter Real k = 1;
            output Real y = k;
          end A;
          model M
            A a(k = f(a=2));
          end M;
        end P;
        """, 13, "named function argument"),
    "when-body cycle": ("""
        package P
          model M
            discrete Real a(start = 0);
            discrete Real b(start = 0);
          equation
            when time > 1 then
              a = b + 1;
              b = a + 1;
            end when;
          end M;
        end P;
        """, 6, "read each other in a cycle: a, b"),
    "initial-equation cycle": ("""
        package P
          model M
            Real x;
            Real z;
          initial equation
            x = z;
            z = x;
          equation
            der(x) = 1;
            der(z) = 1;
          end M;
        end P;
        """, 6, "initial equations form a cycle: x, z"),
    "equation reading its own unknown": ("""
        package P
          model M
            input Real u;
            output Real y;
          equation
            y = 0.5*y + u;
          end M;
        end P;
        """, 6, "reads 'y' itself"),
    "pre of a continuous variable": ("""
        package P
          model M
            Real x(start = 1);
            Real a;
          equation
            der(x) = -x;
            a = pre(x);
          end M;
        end P;
        """, 7, "pre(x): 'x' is continuous; pre() of a continuous variable is allowed only "
                "inside a when-clause"),
    "function without output": ("""
        package P
          function f
            input Real a;
          algorithm
          end f;
          model M
            output Real y = f(1);
          end M;
        end P;
        """, 2, "has no output"),
    "undefined name in a function": ("""
        package P
          function f
            input Real a;
            output Real b;
          algorithm
            b := a + nope;
          end f;
          model M
            output Real y = f(1);
          end M;
        end P;
        """, 6, "undefined name 'nope'"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_rejected_with_file_and_line(tmp_path, case):
    text, line, words = CASES[case]
    path, load = _load(tmp_path, text)
    with pytest.raises(ModelicaError) as info:
        load()
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: "), message
    assert words in message, message
    assert isinstance(info.value, UserError)


def test_unknown_override_lists_parameters(tmp_path):
    _, load = _load(tmp_path, """
        package P
          model M
            parameter Real T = 1;
            output Real y = T;
          end M;
        end P;
        """, overrides={"nosuch": "2"})
    with pytest.raises(ModelicaError, match=r"--set nosuch: .*parameters: T"):
        load()


def test_override_that_is_not_an_expression(tmp_path):
    _, load = _load(tmp_path, """
        package P
          model M
            parameter Real T = 1;
            output Real y = T;
          end M;
        end P;
        """, overrides={"T": "2 +"})
    with pytest.raises(ModelicaError, match=r"--set T=2 \+: not a Modelica expression"):
        load()


def test_unknown_model_lists_models(tmp_path):
    _, load = _load(tmp_path, """
        package P
          model M
            output Real y = 1;
          end M;
        end P;
        """, model="P.Nope")
    with pytest.raises(ModelicaError, match=r"model 'P.Nope' not found; models found: P.M"):
        load()


def test_missing_source(tmp_path):
    with pytest.raises(ModelicaError, match="no such Modelica file"):
        load_model(tmp_path / "nothing.mo", "P.M")


def test_error_in_second_file_of_a_directory_package(tmp_path):
    pkg = tmp_path / "Pk"
    pkg.mkdir()
    (pkg / "package.mo").write_text("within;\npackage Pk\nend Pk;\n")
    (pkg / "M.mo").write_text("within Pk;\nmodel M\n  output Real y;\nequation\n"
                              "  y = undefined_thing;\nend M;\n")
    with pytest.raises(ModelicaError) as info:
        load_model(pkg, "Pk.M")
    assert str(info.value).startswith(f"{pkg / 'M.mo'}:5: undefined name")


@pytest.mark.parametrize("case", sorted(CASES))
def test_cli_rejects_with_file_line_status_and_no_output(tmp_path, case, capsys):
    from harness.cli import main

    text, line, words = CASES[case]
    path, _ = _load(tmp_path, text)
    out = tmp_path / "M.fmu"
    assert main(["export", str(path), "--model", "P.M", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{line}: " in err and words in err, err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["P.mo"]
