"""Forward-mode time derivatives of the sorted equations, for fmi2GetRealOutputDerivatives.

`gs_model_output_derivatives(m)` fills `m->dr[vr] = d v / dt` for every continuous Real
variable at the current instant: the runtime seeds the states (`dr[x] = der(x)`) and the
inputs (`dr[u] = du/dt` as set by fmi2SetRealInputDerivatives), then the equations are
differentiated in their sorted order, so ``dy/dt = dy/dx der(x) + dy/du du/dt + dy/dt|explicit``
exactly (no finite differences). Discrete variables, ``pre``, parameters and constants have
derivative 0; an if-expression has the derivative of its active branch; piecewise-constant
built-ins (``floor``, ``sign``, ...) have derivative 0 between their jumps.
"""
from __future__ import annotations

from harness.export.ir import (AlgorithmBlock, Assert, Assign, Binary, Call, Const, Equation, Expr,
                               Function, IfExpr, IndexedRef, Initial, MultiAssign, Pre, Ref, Reinit, Sample,
                               Stmt, Time, Unary)

from .c_syntax import ARRAYS, BUILTIN_C, C_TYPES
from .c_syntax import comment as _comment
from .control_flow import c_ident, control_flow
from .variables import ModelError

ZERO = "0.0"
#: algorithms with at least this many statements may get a derivative pass without their values
LEAN_ALGORITHM_STATEMENTS = 200


def _d(x: str) -> str:
    return f"(double){x}"


def _scale(factor: str, d: str) -> str:
    """factor * d, folded when d is zero."""
    return ZERO if d == ZERO else f"(({factor}) * {d})"


def _add(a: str, b: str, op: str = "+") -> str:
    if b == ZERO:
        return a
    if a == ZERO:
        return b if op == "+" else f"(-{b})"
    return f"({a} {op} {b})"


class Differentiator:
    """C code of d/dt of IR expressions and statements, next to the value code of `gen`."""

    def __init__(self, gen):
        self.gen = gen           # codegen._Gen: value expressions, scopes, statements

    # ---- names ----

    def dref(self, name: str, s) -> str:
        if s.function is not None:
            if name in s.loop_vars and name not in s.locals:
                return ZERO
            if name not in s.locals:
                raise ModelError(f"{s.where}: unknown name {name!r}")
            type_, size = s.locals[name]
            if size:
                raise ModelError(f"{s.where}: array {name!r} used without an index")
            return f"d_{c_ident(name)}" if type_ == "Real" else ZERO
        fv = s.var(name)
        v = fv.var
        if (v.type != "Real" or fv.discrete or v.causality in ("parameter", "calculatedParameter")
                or v.variability in ("constant", "fixed", "tunable", "discrete")):
            return ZERO
        return f"m->dr[{fv.vr}]"

    # ---- expressions ----

    def expr(self, e: Expr, s) -> str:
        val = self.gen.expr
        if isinstance(e, (Const, Pre, Sample, Initial)):
            return ZERO
        if isinstance(e, Time):
            if s.function is not None:
                raise ModelError(f"{s.where}: 'time' is not available inside a function")
            return "1.0"
        if isinstance(e, Ref):
            return self.dref(e.name, s)
        if isinstance(e, IndexedRef):
            if s.function is None or e.name not in s.locals or not s.locals[e.name][1]:
                raise ModelError(f"{s.where}: {e.name!r} is not a local array")
            if s.locals[e.name][0] != "Real":
                return ZERO
            return "d_" + self.gen.indexed(e.name, e.index, s)[2:]
        if isinstance(e, Unary):
            if e.op == "-":
                d = self.expr(e.arg, s)
                return ZERO if d == ZERO else f"(-{d})"
            if e.op == "not":
                return ZERO
            raise ModelError(f"{s.where}: unknown unary operator {e.op!r}")
        if isinstance(e, Binary):
            if e.op in ("<", "<=", ">", ">=", "==", "<>", "and", "or"):
                return ZERO
            da, db = self.expr(e.left, s), self.expr(e.right, s)
            if da == ZERO and db == ZERO:
                return ZERO
            a, b = _d(val(e.left, s)), _d(val(e.right, s))
            if e.op in ("+", "-"):
                return _add(da, db, e.op)
            if e.op == "*":
                return _add(_scale(b, da), _scale(a, db))
            if e.op == "/":
                # (da - (a/b) db) / b
                return f"(({da} - {_scale(f'{a} / {b}', db) if db != ZERO else ZERO}) / {b})"
            if e.op == "^":
                return f"gs_dpow({a}, {b}, {da}, {db})"
            raise ModelError(f"{s.where}: unknown binary operator {e.op!r}")
        if isinstance(e, Call):
            return self.call(e, s)
        if isinstance(e, IfExpr):
            dt, de = self.expr(e.then, s), self.expr(e.else_, s)
            if dt == ZERO and de == ZERO:
                return ZERO
            return f"({val(e.cond, s)} ? {dt} : {de})"
        raise ModelError(f"{s.where}: unknown expression {e!r}")

    def call(self, e: Call, s) -> str:
        val = self.gen.expr
        ds = [self.expr(a, s) for a in e.args]
        xs = [_d(val(a, s)) for a in e.args]
        f = e.func
        if f in BUILTIN_C:
            arity = BUILTIN_C[f][1]
            if len(ds) != arity:
                raise ModelError(f"{s.where}: {f}() takes {arity} argument(s), got {len(ds)}")
            if all(d == ZERO for d in ds) or f in ("sign", "floor", "ceil", "integer", "div"):
                return ZERO
            x, dx = xs[0], ds[0]
            one = {
                "sin": lambda: _scale(f"cos({x})", dx),
                "cos": lambda: _scale(f"-sin({x})", dx),
                "tan": lambda: _scale(f"1.0 / (cos({x}) * cos({x}))", dx),
                "asin": lambda: _scale(f"1.0 / sqrt(1.0 - {x} * {x})", dx),
                "acos": lambda: _scale(f"-1.0 / sqrt(1.0 - {x} * {x})", dx),
                "atan": lambda: _scale(f"1.0 / (1.0 + {x} * {x})", dx),
                "sinh": lambda: _scale(f"cosh({x})", dx),
                "cosh": lambda: _scale(f"sinh({x})", dx),
                "tanh": lambda: _scale(f"1.0 - tanh({x}) * tanh({x})", dx),
                "sqrt": lambda: f"gs_dsqrt({x}, {dx})",
                "exp": lambda: _scale(f"exp({x})", dx),
                "log": lambda: f"({dx} / {x})",
                "log10": lambda: f"({dx} / ({x} * 2.302585092994045684))",
                "abs": lambda: _scale(f"gs_sign({x})", dx),
            }
            if f in one:
                return one[f]()
            y, dy = xs[1], ds[1]
            if f == "atan2":   # atan2(y = x, x = y) in the argument order of the call
                return f"gs_datan2({x}, {y}, {dx}, {dy})"
            if f == "min":
                return f"({x} <= {y} ? {dx} : {dy})"
            if f == "max":
                return f"({x} >= {y} ? {dx} : {dy})"
            if f == "mod":     # x - floor(x/y)*y
                return _add(dx, _scale(f"floor({x} / {y})", dy), "-")
            if f == "rem":     # x - trunc(x/y)*y
                return _add(dx, _scale(f"trunc({x} / {y})", dy), "-")
            raise ModelError(f"{s.where}: no derivative rule for the built-in {f}()")
        fn = self.gen.functions.get(f)
        if fn is None:
            raise ModelError(f"{s.where}: call of unknown function {f!r}")
        if len(ds) != len(fn.inputs):
            raise ModelError(f"{s.where}: {fn.name}() takes {len(fn.inputs)} argument(s), got {len(ds)}")
        if fn.outputs[0][1] != "Real" or all(d == ZERO for d in ds):
            return ZERO
        args = [val(a, s) for a in e.args]
        rest = ["NULL"] * (len(fn.outputs) - 1)
        return f"fnd_{c_ident(fn.name)}({', '.join(['m'] + args + ds + rest)})"

    # ---- statements: the derivative line before the value line (both read the old values) ----

    def stmts(self, body: tuple[Stmt, ...], s, ind: str) -> list[str]:
        out: list[str] = []
        for st in body:
            out += self.stmt(st, s, ind)
        return out

    def stmt(self, st: Stmt, s, ind: str) -> list[str]:
        g = self.gen
        if isinstance(st, Assign):
            lines = []
            if st.index is not None:
                if s.locals[st.target][0] == "Real":
                    lvalue = g.indexed(st.target, st.index, s)
                    lines.append(f"{ind}d_{lvalue[2:]} = {self.expr(st.value, s)};")
            elif s.function is not None:
                if s.locals.get(st.target, ("Real", 0))[0] == "Real" and st.target in s.locals:
                    lines.append(f"{ind}d_{c_ident(st.target)} = {self.expr(st.value, s)};")
            else:
                d = self.dref(st.target, s)
                if d != ZERO:
                    lines.append(f"{ind}{d} = {self.expr(st.value, s)};")
            return lines + g.stmt(st, s, ind)
        if isinstance(st, MultiAssign):
            return self.multi_assign(st, s, ind) + g.stmt(st, s, ind)
        if isinstance(st, (Assert, Reinit)):
            return []        # checked by the value pass; nothing to differentiate
        # the value code's control flow, with the derivative bodies spliced in
        flow = control_flow(st, s, ind, g.expr, self.stmts)
        if flow is not None:
            return flow
        raise ModelError(f"{s.where}: unknown statement {st!r}")

    def _target_dref(self, name: str, s) -> str:
        if s.function is not None:
            return f"d_{c_ident(name)}" if s.locals.get(name, ("Real", 0))[0] == "Real" else ZERO
        return self.dref(name, s)

    def multi_assign(self, st: MultiAssign, s, ind: str) -> list[str]:
        """The derivatives of the targets of ``(a, b) := f(x)``, before its value line."""
        g = self.gen
        fn = g.functions.get(st.func)
        if fn is None:
            raise ModelError(f"{s.where}: call of unknown function {st.func!r}")
        drefs = [None if t is None else
                 self._target_dref(t, s) if fn.outputs[k][1] == "Real" else ZERO
                 for k, t in enumerate(st.targets)]
        # a target of a non-Real output has derivative 0
        zero = [f"{ind}{d} = 0.0;" for k, d in enumerate(drefs)
                if d == ZERO and st.targets[k] is not None and self._target_dref(st.targets[k], s) != ZERO]
        if all(d in (None, ZERO) for d in drefs):
            return zero
        ds = [self.expr(a, s) for a in st.args]
        if all(d == ZERO for d in ds):
            return zero + [f"{ind}{d} = 0.0;" for d in drefs if d not in (None, ZERO)]
        args = [g.expr(a, s) for a in st.args]
        wanted = [k for k, d in enumerate(drefs) if d not in (None, ZERO)]
        outs = [f"&md_{k}" if k in wanted else "NULL" for k in range(1, len(fn.outputs))]
        lines = [f"{ind}{{"] + [f"{ind}    double md_{k} = 0.0;" for k in wanted if k > 0]
        call = f"fnd_{c_ident(fn.name)}({', '.join(['m'] + args + ds + outs)})"
        lines.append(f"{ind}    {drefs[0]} = {call};" if 0 in wanted else f"{ind}    (void){call};")
        lines += [f"{ind}    {drefs[k]} = md_{k};" for k in wanted if k > 0]
        return zero + lines + [f"{ind}}}"]

    def block(self, b, s, ind: str) -> list[str]:
        return [line for part in self.block_parts(b, s, ind) for line in part]

    def block_parts(self, b, s, ind: str) -> list[list[str]]:
        """Like `codegen._Gen.block_parts`: self-contained parts of the block's lines."""
        g = self.gen
        if isinstance(b, Equation):
            d = self.dref(b.target, s)
            if d == ZERO:
                return []
            return [[f"{ind}{d} = {self.expr(b.value, s)};  /* d/dt {_comment(b.target)} */"]]
        if isinstance(b, AlgorithmBlock):
            lean = self._derivatives_only(b, s, ind)
            if lean is not None:
                return lean
            # run the algorithm again (same values) with the derivatives alongside
            head = [f"{ind}/* algorithm: {_comment(', '.join(b.outputs))} */"]
            resets = []
            for name in b.outputs:
                d = self.dref(name, s)
                if d != ZERO:
                    resets.append(f"{ind}    {d} = 0.0;")
            # and the outputs reset as the value pass does (from pre() or the start value)
            resets += g.algorithm_prologue(b, s, ind + "    ")
            return ([head, [f"{ind}{{"]] + [[line] for line in resets]
                    + [self.stmt(st, s, ind + "    ") for st in b.statements]
                    + [[f"{ind}}}"]])
        raise ModelError(f"{s.where}: unknown equation block {b!r}")

    def _derivatives_only(self, b: AlgorithmBlock, s, ind: str) -> list[list[str]] | None:
        """A long algorithm of plain assignments whose derivatives read no value the algorithm
        assigns (sums and products with parameters, as the collector network's sweeps): its
        derivative lines alone, without running its values again, which the value pass has
        left final. None where that does not hold, or for a short algorithm (written as it
        always was)."""
        if len(b.statements) < LEAN_ALGORITHM_STATEMENTS or \
                not all(isinstance(st, Assign) and st.index is None for st in b.statements):
            return None
        assigned = set()
        for name in b.outputs:
            fv = s.var(name)
            assigned.add(f"m->{ARRAYS[fv.var.type]}[{fv.vr}]")
        parts = []
        for st in b.statements:
            d = self.dref(st.target, s)
            if d == ZERO:
                continue
            value = self.expr(st.value, s)
            if any(a in value for a in assigned):
                return None
            parts.append([f"{ind}{d} = {value};"])
        resets = [[f"{ind}{self.dref(n, s)} = 0.0;"] for n in b.outputs if self.dref(n, s) != ZERO]
        return [[f"{ind}/* algorithm, derivatives only: {_comment(', '.join(b.outputs))} */"]] \
            + resets + parts

    # ---- functions ----

    def function(self, f: Function, scope_factory) -> tuple[str, list[str]]:
        """`fnd_<name>(m, inputs..., d_inputs..., od_outputs...)`: d/dt of the first output,
        of the others through the pointers (NULL: not wanted)."""
        s = scope_factory(f)
        params = ["gs_model *m"] + [f"{C_TYPES[t]} v_{c_ident(n)}" for n, t in f.inputs] + \
                 [f"double d_{c_ident(n)}" for n, _ in f.inputs] + \
                 [f"double *od_{c_ident(n)}" for n, _ in f.outputs[1:]]
        proto = f"static double fnd_{c_ident(f.name)}({', '.join(params)})"
        body = [proto, "{"]
        for name, type_ in f.outputs:
            body.append(f"    {C_TYPES[type_]} v_{c_ident(name)} = 0;")
            body.append(f"    double d_{c_ident(name)} = 0.0;")
        for name, type_, size in f.locals:
            if size:
                body.append(f"    {C_TYPES[type_]} v_{c_ident(name)}[{size}] = {{0}};")
                body.append(f"    double d_{c_ident(name)}[{size}] = {{0}};")
            else:
                body.append(f"    {C_TYPES[type_]} v_{c_ident(name)} = 0;")
                body.append(f"    double d_{c_ident(name)} = 0.0;")
        body.append("    (void)m;")
        body += [f"    (void)d_{c_ident(n)};" for n, _ in f.inputs]
        body += [f"    (void)v_{c_ident(n)}; (void)d_{c_ident(n)};" for n, _, _ in f.locals]
        body += [f"    (void)d_{c_ident(n)};" for n, _ in f.outputs[1:]]
        if len(f.outputs) > 1:
            body += [f"    (void)v_{c_ident(n)};" for n, _ in f.outputs]
        body += self.stmts(f.body, s, "    ")
        for n, _ in f.outputs[1:]:
            body.append(f"    if (od_{c_ident(n)}) *od_{c_ident(n)} = d_{c_ident(n)};")
        body += [f"    return d_{c_ident(f.outputs[0][0])};", "}", ""]
        return proto + ";", body
