"""User functions (positional arguments, one algorithm section) -> `ir.Function`."""
from __future__ import annotations

from pymoca import ast

from harness.export import ir

from .equations import StatementConverter
from .errors import fail, pos_of
from .expressions import Converter, Scope

_TYPES = ("Real", "Integer", "Boolean")


def c_name(name: str) -> str:
    return name.replace(".", "_")


def _io(c: ast.Class, prefix: str):
    return [s for s in c.symbols.values() if prefix in s.prefixes]


def n_inputs(c: ast.Class) -> int:
    return len(_io(c, "input"))


def output_types(c: ast.Class) -> tuple[str, ...]:
    return tuple(s.type.name if isinstance(s.type, ast.ComponentRef) else str(s.type)
                 for s in _io(c, "output"))


def convert(name: str, c: ast.Class, model_scope: Scope, pos=None) -> ir.Function:
    """``pos``: the function's declaration (the flat class pymoca returns has none)."""
    pos = pos or pos_of(c)
    inputs, outputs, locals_ = [], [], []
    func_locals: dict[str, tuple[str, int]] = {}
    scope = Scope(decls={}, values=model_scope.values,
                  resolve_constant=model_scope.resolve_constant,
                  functions=model_scope.functions,
                  function_outputs=model_scope.function_outputs, func_locals=func_locals)
    for s in c.symbols.values():
        t = s.type.name if isinstance(s.type, ast.ComponentRef) else str(s.type)
        spos = pos_of(s) or pos
        if t not in _TYPES:
            fail(spos, f"function {name}: '{s.name}' has type '{t}'; functions use Real, "
                       "Integer and Boolean")
        dims = [d for g in s.dimensions for d in g
                if not (isinstance(d, ast.Primary) and d.value is None)]
        size = 0
        if dims:
            if "input" in s.prefixes or "output" in s.prefixes:
                fail(spos, f"function {name}: array input/output '{s.name}' is not "
                           "supported; pass scalars")
            size = Converter(scope, spos).const_int(dims[0], f"size of '{s.name}'")
        func_locals[s.name] = (t, size)
        if "input" in s.prefixes:
            inputs.append((s.name, t))
        elif "output" in s.prefixes:
            outputs.append((s.name, t))
        else:
            locals_.append((s.name, t, size))
    if not outputs:
        fail(pos, f"function {name} has no output")
    conv = StatementConverter(scope, in_function=True)
    # pymoca appends declaration bindings ('output Real y = 0;') as statements *after*
    # the algorithm; Modelica evaluates them first
    bindings, statements = [], []
    for st in c.statements:
        if isinstance(st, ast.AssignmentStatement) and st.left and \
                isinstance(st.left[0], ast.Symbol):
            st = ast.AssignmentStatement(left=[ast.ComponentRef(name=st.left[0].name)],
                                         right=_unqualified(st.right, name.rsplit(".", 1)[-1],
                                                            set(c.symbols)))
            bindings.append(st)
        else:
            statements.append(st)
    body = conv.block(bindings + statements)
    for n in conv.assigned:
        if n in dict(inputs):
            fail(pos, f"function {name} assigns its input '{n}'")
    return ir.Function(c_name(name), tuple(inputs), tuple(outputs), tuple(locals_), body)


def _unqualified(e, short: str, names: set[str]):
    """A binding's expression with pymoca's 'f.x' references to the function's own inputs
    (`output Real y = x;`) written as 'x'."""
    if isinstance(e, ast.ComponentRef):
        if e.name.startswith(short + ".") and e.name[len(short) + 1:] in names:
            return ast.ComponentRef(name=e.name[len(short) + 1:], indices=e.indices,
                                    child=e.child)
        return e
    if isinstance(e, ast.Expression):
        return ast.Expression(operator=e.operator,
                              operands=[_unqualified(o, short, names) for o in e.operands])
    if isinstance(e, ast.IfExpression):
        return ast.IfExpression(
            conditions=[_unqualified(x, short, names) for x in e.conditions],
            expressions=[_unqualified(x, short, names) for x in e.expressions])
    return e


def _calls(stmts, out: set[str]):
    def expr(e):
        if isinstance(e, ir.Call):
            out.add(e.func)
            for a in e.args:
                expr(a)
        elif isinstance(e, ir.Unary):
            expr(e.arg)
        elif isinstance(e, ir.Binary):
            expr(e.left)
            expr(e.right)
        elif isinstance(e, ir.IfExpr):
            expr(e.cond)
            expr(e.then)
            expr(e.else_)
        elif isinstance(e, ir.IndexedRef):
            expr(e.index)

    for st in stmts:
        if isinstance(st, ir.Assign):
            expr(st.value)
            if st.index is not None:
                expr(st.index)
        elif isinstance(st, ir.MultiAssign):
            out.add(st.func)
            for a in st.args:
                expr(a)
        elif isinstance(st, ir.If):
            for c, body in st.branches:
                expr(c)
                _calls(body, out)
            _calls(st.else_, out)
        elif isinstance(st, (ir.For,)):
            for e in (st.start, st.stop, st.step):
                expr(e)
            _calls(st.body, out)
        elif isinstance(st, ir.While):
            expr(st.cond)
            _calls(st.body, out)
        elif isinstance(st, ir.Assert):
            expr(st.cond)
    return out


def callees_first(functions: list[ir.Function]) -> list[ir.Function]:
    """Order functions so that each comes after the functions it calls (recursion is
    an error: the generated C has no recursion guard)."""
    by_name = {f.name: f for f in functions}
    done: list[ir.Function] = []
    state: dict[str, int] = {}

    def visit(f: ir.Function, path):
        if state.get(f.name) == 2:
            return
        if state.get(f.name) == 1:
            fail(None, f"recursive functions are not supported: {' -> '.join(path)}")
        state[f.name] = 1
        for callee in sorted(_calls(f.body, set())):
            if callee in by_name:
                visit(by_name[callee], path + [callee])
        state[f.name] = 2
        done.append(f)

    for f in functions:
        visit(f, [f.name])
    return done
