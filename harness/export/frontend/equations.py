"""Flat pymoca equations and algorithms -> scalar equations, when-clauses, asserts.

For-loops are unrolled with their index as an export-time constant, array equations
are split element-wise, if-equations become if-expressions (each branch must assign
the same variables as ``v = expr``; export-time conditions select a branch).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

from pymoca import ast

from harness.export import ir

from .errors import Pos, fail, pos_of, where
from .evaluate import NotConstant, evaluate, refs
from .expressions import Converter, Scope, _show


@dataclass
class ScalarEq:
    lhs: ir.Expr
    rhs: ir.Expr
    pos: Pos


@dataclass
class When:
    #: (condition, body items) ; body items are ScalarEq / ir.Reinit / ir.Assert
    branches: list[tuple[ir.Expr, list]]
    pos: Pos


@dataclass
class Collected:
    equations: list[ScalarEq] = field(default_factory=list)
    whens: list[When] = field(default_factory=list)
    asserts: list[ir.Assert] = field(default_factory=list)


def _message(e, pos: Pos) -> str:
    if isinstance(e, ast.Primary) and isinstance(e.value, str):
        return where(pos) + e.value
    fail(pos, "assert() message must be a string literal")


def _assert(node: ast.Function, scope: Scope, pos: Pos) -> ir.Assert | None:
    """The assert, or None when its condition holds at export time."""
    if len(node.arguments) != 2:
        fail(pos, "assert(condition, \"message\") takes 2 arguments (an assertion level "
                  "is not supported: every failed assert is an error)")
    cond = Converter(scope, pos).scalar(node.arguments[0])
    message = _message(node.arguments[1], pos)
    try:
        holds = evaluate(cond)
    except NotConstant:
        return ir.Assert(cond, message)
    if not holds:      # reads only export-time values: fails for every instance of the FMU
        fail(pos, f"assert fails at export time: {message[len(where(pos)):]}")
    return None


def _export_time_value(cond):
    """True/False for a condition known at export time (`cond` None: the `else` branch,
    taken whenever it is reached), None for a run-time condition."""
    if cond is None:
        return True
    try:
        return bool(evaluate(cond))
    except NotConstant:
        return None


def _for_envs(node, scope: Scope, pos: Pos):
    names, ranges = [], []
    for idx in node.indices:
        names.append(idx.name)
        ranges.append(Converter(scope, pos).range(idx.expression))
    for combo in itertools.product(*ranges):
        yield scope.with_env(**dict(zip(names, combo)))


class EquationCollector:
    def __init__(self, scope: Scope):
        self.scope = scope

    def collect(self, equations) -> Collected:
        out = Collected()
        for eq in equations:
            self._item(eq, self.scope, out, in_when=False, pos=pos_of(eq))
        return out

    def _item(self, eq, scope: Scope, out: Collected, in_when: bool, pos: Pos):
        # pymoca makes new equations for declaration bindings ('Real y = 2*x;'): their
        # expressions still carry the declaration's position
        pos = pos_of(eq) or pos_of(getattr(eq, "right", None)) or \
            pos_of(getattr(eq, "left", None)) or pos
        if isinstance(eq, ast.Equation):
            first = len(out.equations)
            c = Converter(scope, pos)
            lhs, rhs = c.conv(eq.left), c.conv(eq.right)
            if isinstance(lhs, list) != isinstance(rhs, list):
                fail(pos, f"equation mixes an array and a scalar: {_show(eq.left)} = "
                          f"{_show(eq.right)}")
            if isinstance(lhs, list):
                if len(lhs) != len(rhs):
                    fail(pos, f"array sizes differ in equation: {len(lhs)} = {len(rhs)}")
                out.equations.extend(ScalarEq(a, b, pos) for a, b in zip(lhs, rhs))
            else:
                out.equations.append(ScalarEq(lhs, rhs, pos))
            if "_connect" in eq.__dict__:     # see connectors.py
                for se in out.equations[first:]:
                    se.connect = eq.__dict__["_connect"]
        elif isinstance(eq, ast.ForEquation):
            for env_scope in _for_envs(eq, scope, pos):
                for sub in eq.equations:
                    self._item(sub, env_scope, out, in_when, pos)
        elif isinstance(eq, ast.IfEquation):
            self._if(eq, scope, out, in_when, pos)
        elif isinstance(eq, ast.WhenEquation):
            if in_when:
                fail(pos, "nested when-equations are not allowed")
            out.whens.append(self._when(eq, scope, pos))
        elif isinstance(eq, ast.Function):
            if eq.name == "assert":
                a = _assert(eq, scope, pos)
                if a is not None:
                    out.asserts.append(a)
            elif eq.name == "reinit":
                if not in_when:
                    fail(pos, "reinit() is only allowed inside a when-equation")
                c = Converter(scope, pos)
                if len(eq.arguments) != 2:
                    fail(pos, "reinit(x, value) takes 2 arguments")
                target = c.scalar(eq.arguments[0])
                if not isinstance(target, ir.Ref):
                    fail(pos, "reinit() needs a state variable as first argument")
                out.equations.append(ir.Reinit(target.name, c.scalar(eq.arguments[1])))
            else:
                fail(pos, f"'{eq.name}(...)' is not supported as an equation; the subset "
                          "has assert() and, inside when-equations, reinit()")
        else:
            fail(pos, f"unsupported equation ({type(eq).__name__}); the subset has "
                      "'lhs = rhs', for, if, when, assert and reinit")

    def _if(self, eq: ast.IfEquation, scope, out: Collected, in_when, pos):
        conds = []
        for cnd in eq.conditions:
            conds.append(ir.Const(True) if cnd is True else Converter(scope, pos).scalar(cnd))
        # export-time conditions pick one branch: branches may then differ freely
        try:
            values = [evaluate(c) for c in conds]
        except NotConstant:
            values = None
        if values is not None:
            for v, block in zip(values, eq.blocks):
                if v:
                    for sub in block:
                        self._item(sub, scope, out, in_when, pos)
                    break
            return
        if not isinstance(eq.conditions[-1], bool):
            fail(pos, "an if-equation with a run-time condition needs an else branch "
                      "assigning the same variables")
        branches = []
        for block in eq.blocks:
            sub = Collected()
            for item in block:
                self._item(item, scope, sub, in_when, pos)
            if sub.whens:
                fail(pos, "when-equations inside if-equations are not supported")
            assigns = {}
            for e in sub.equations:
                if not isinstance(e, ScalarEq) or not isinstance(e.lhs, ir.Ref):
                    fail(pos, "each branch of an if-equation with a run-time condition "
                              "must consist of explicit equations 'v = expr;'")
                if e.lhs.name in assigns:
                    fail(pos, f"'{e.lhs.name}' is assigned twice in one if-branch")
                assigns[e.lhs.name] = e.rhs
            out.asserts.extend(sub.asserts)
            branches.append(assigns)
        targets = list(branches[0])
        for b in branches[1:]:
            if set(b) != set(targets):
                fail(pos, "every branch of an if-equation must assign the same variables "
                          f"(got {sorted(branches[0])} and {sorted(b)}); a condition on "
                          "parameters becomes an export-time choice between different "
                          "branches if they are declared with annotation(Evaluate=true)")
        for t in targets:
            value = branches[-1][t]
            for c, b in zip(reversed(conds[:-1]), reversed(branches[:-1])):
                value = ir.IfExpr(c, b[t], value)
            out.equations.append(ScalarEq(ir.Ref(t), value, pos))

    def _when(self, eq: ast.WhenEquation, scope: Scope, pos: Pos) -> When:
        branches = []
        for cnd, block in zip(eq.conditions, eq.blocks):
            if cnd is True:
                fail(pos, "'else' is not allowed in a when-equation")
            c = Converter(scope, pos).conv(cnd)
            body = Collected()
            for item in block:
                self._item(item, scope, body, True, pos)
            items = list(body.equations) + list(body.asserts)
            # a vector condition fires when any element does: one branch per element
            for ci in (c if isinstance(c, list) else [c]):
                branches.append((ci, items))
        return When(branches, pos)


# ---------------------------------------------------------------------- algorithms
@dataclass
class Algorithm:
    statements: tuple
    outputs: list[str]
    inputs: list[str]
    pos: Pos


class StatementConverter:
    """Model algorithm sections (for-loops unrolled) and function bodies (kept)."""

    def __init__(self, scope: Scope, in_function: bool = False):
        self.scope = scope
        self.in_function = in_function
        self.assigned: list[str] = []
        self.read: list[str] = []

    def block(self, statements, scope=None) -> tuple:
        scope = scope or self.scope
        out = []
        for st in statements:
            out.extend(self.statement(st, scope))
        return tuple(out)

    def _note_reads(self, e):
        for n in sorted(refs(e)):
            if n not in self.read:
                self.read.append(n)

    def _note_assign(self, name):
        if name not in self.assigned:
            self.assigned.append(name)

    def _multi_assign(self, st, scope: Scope, c: Converter, pos) -> ir.MultiAssign:
        """``(a, , c) := f(x);``: the outputs of the user function f to the targets."""
        e = st.right
        fname = str(e.operator) if isinstance(e, ast.Expression) else None
        if fname not in scope.functions:
            fail(pos, "the right-hand side of '(a, b) := ...' must be a call of a user "
                      "function with that many outputs")
        cname, ninputs = scope.functions[fname]
        n_out = len(scope.function_outputs.get(fname, ()))
        if len(st.left) > n_out:
            fail(pos, f"function {fname} has {n_out} output(s), but {len(st.left)} "
                      "targets are given")
        if len(e.operands) != ninputs:
            fail(pos, f"function {fname} takes {ninputs} argument(s), got "
                      f"{len(e.operands)} (positional arguments only, no defaults)")
        args = tuple(c.scalar(a) for a in e.operands)
        targets = []
        for t in st.left:
            if t is None:
                targets.append(None)
                continue
            r = c.conv(t)
            if not isinstance(r, ir.Ref):
                fail(pos, f"cannot assign to '{_show(t)}' in '(a, b) := f(x)': the "
                          "targets must be scalar variables")
            if r.name in targets:
                fail(pos, f"'{r.name}' is assigned twice in one '(a, b) := f(x)'")
            targets.append(r.name)
        for a in args:
            self._note_reads(a)
        for t in targets:
            if t is not None:
                self._note_assign(t)
        return ir.MultiAssign(tuple(targets), cname, args)

    def statement(self, st, scope: Scope) -> list:
        pos = pos_of(st)
        c = Converter(scope, pos)
        if isinstance(st, ast.AssignmentStatement):
            if len(st.left) != 1:
                if not st.left and isinstance(st.right, ast.Expression) and \
                        str(st.right.operator) == "assert":
                    node = ast.Function(name="assert", arguments=st.right.operands)
                    a = _assert(node, scope, pos)
                    if a is None:
                        return []
                    self._note_reads(a.cond)
                    return [a]
                if st.left:
                    return [self._multi_assign(st, scope, c, pos)]
                fail(pos, "only assignments 'v := expr;', '(a, b) := f(x);' and assert "
                          "are supported as statements")
            target = c.conv(st.left[0])
            value = c.conv(st.right)
            if isinstance(target, list) != isinstance(value, list):
                fail(pos, "assignment mixes an array and a scalar")
            pairs = list(zip(target, value)) if isinstance(target, list) else \
                [(target, value)]
            if isinstance(target, list) and len(target) != len(value):
                fail(pos, f"array sizes differ in assignment: {len(target)} := "
                          f"{len(value)}")
            out = []
            for t, v in pairs:
                self._note_reads(v)
                if isinstance(t, ir.IndexedRef) and self.in_function:
                    self._note_reads(t.index)
                    out.append(ir.Assign(t.name, v, t.index))
                    continue
                if not isinstance(t, ir.Ref):
                    fail(pos, f"cannot assign to '{_show(st.left[0])}'")
                self._note_assign(t.name)
                out.append(ir.Assign(t.name, v))
            return out
        if isinstance(st, ast.IfStatement):
            branches, else_ = [], ()
            for cnd, block in zip(st.conditions, st.blocks):
                cond = None if cnd is True else c.scalar(cnd)
                value = _export_time_value(cond)
                # an export-time condition keeps only its branch; the others are not
                # converted (they may index out of range, as in 'if p[k] > 0 then
                # v[p[k]] := ...' for an Evaluate=true p)
                if value is False:
                    continue
                body = self.block(block, scope)
                if value is True:
                    if not branches:
                        return list(body)
                    else_ = body
                    break
                self._note_reads(cond)
                branches.append((cond, body))
            if not branches:
                return list(else_)
            return [ir.If(tuple(branches), else_)]
        if isinstance(st, ast.ForStatement):
            if self.in_function:
                if len(st.indices) != 1 or not isinstance(st.indices[0].expression,
                                                          ast.Slice):
                    fail(pos, "function for-loops must have the form 'for i in a:b' or "
                              "'for i in a:s:b'")
                idx = st.indices[0]
                rng = idx.expression
                inner = Scope(**{**scope.__dict__})
                inner.func_locals = {**scope.func_locals, idx.name: ("Integer", 0)}
                ci = Converter(inner, pos)
                start, stop, step = (ci.scalar(rng.start), ci.scalar(rng.stop),
                                     ci.scalar(rng.step))
                for e in (start, stop, step):
                    self._note_reads(e)
                body = self.block(st.statements, inner)
                return [ir.For(idx.name, start, stop, step, body)]
            out = []
            for env_scope in _for_envs(st, scope, pos):
                out.extend(self.block(st.statements, env_scope))
            return out
        if isinstance(st, ast.WhileStatement):
            cond = c.scalar(st.condition)
            self._note_reads(cond)
            return [ir.While(cond, self.block(st.statements, scope))]
        fail(pos, f"unsupported statement ({type(st).__name__}); the subset has "
                  "assignments, if, for and while")


@dataclass
class WhenStatement:
    """``algorithm when c then <statements> end when;``: bodies run in order, as written."""
    branches: list[tuple[ir.Expr, tuple]]
    assigned: list[str]
    pos: Pos


def _when_statement(st: ast.WhenStatement, scope: Scope) -> WhenStatement:
    pos = pos_of(st)
    conv = StatementConverter(scope)
    branches = []
    for cnd, block in zip(st.conditions, st.blocks):
        if cnd is True:
            fail(pos, "'else' is not allowed in a when-statement")
        c = Converter(scope, pos).conv(cnd)
        body = conv.block(block)
        for ci in (c if isinstance(c, list) else [c]):
            branches.append((ci, body))
    return WhenStatement(branches, list(conv.assigned), pos)


def collect_algorithms(statements, scope: Scope):
    """(algorithm blocks, when-statements) of the model's algorithm sections."""
    sections: dict = {}
    whens = []
    for st in statements:
        if isinstance(st, ast.WhenStatement):
            whens.append(_when_statement(st, scope))
            continue
        key = st.__dict__.get("_section", (None, 0))
        sections.setdefault(key, []).append(st)
    out = []
    for (pos, _), sts in sections.items():
        conv = StatementConverter(scope)
        body = conv.block(sts)
        inputs = [n for n in conv.read if n not in conv.assigned]
        out.append(Algorithm(body, list(conv.assigned), inputs, pos or pos_of(sts[0])))
    return out, whens
