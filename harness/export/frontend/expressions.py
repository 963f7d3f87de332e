"""pymoca expressions -> IR expressions, with 1-D arrays expanded to scalar lists.

An array-valued expression converts to a Python list of scalar IR expressions;
element-wise operators, ``fill``/``zeros``/``ones``, ``sum``/``product``/``min``/``max``
and array constructors work on those lists. Export-time constants (package and model
constants, structural parameters, for-loop indices) are inlined as `ir.Const`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from pymoca import ast

from harness.export import ir

from .errors import Pos, fail
from .evaluate import NotConstant, evaluate

#: Modelica name -> (IR built-in, number of arguments)
BUILTIN_CALLS = {name: 1 for name in (
    "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "sqrt", "exp",
    "log", "log10", "abs", "sign", "floor", "ceil", "integer")}
BUILTIN_CALLS.update({"atan2": 2, "mod": 2, "rem": 2, "div": 2})

_ELEMENTWISE = {".+": "+", ".-": "-", ".*": "*", "./": "/", ".^": "^"}
_BINOPS = set(ir.BINARY_OPS)
_KNOWN_BUILTIN_CONSTANTS = {"Modelica.Constants.pi": 3.141592653589793,
                            "Modelica.Constants.e": 2.718281828459045}


@dataclass
class Decl:
    """One flat (possibly array) variable of the model."""
    name: str
    type: str                     # Real / Integer / Boolean
    size: int | None              # None: scalar
    prefixes: list[str]
    symbol: ast.Symbol
    pos: Pos

    def scalars(self) -> list[str]:
        if self.size is None:
            return [self.name]
        return [f"{self.name}[{i}]" for i in range(1, self.size + 1)]


@dataclass
class Scope:
    decls: dict[str, Decl]
    #: export-time values: structural parameters, constants (scalars or lists)
    values: dict[str, object]
    #: name -> value for names not among decls (package constants); None if unknown
    resolve_constant: Callable[[str], object]
    #: Modelica function name -> (C name, number of inputs)
    functions: dict[str, tuple[str, int]] = field(default_factory=dict)
    #: Modelica function name -> the types of its outputs, in order
    function_outputs: dict[str, tuple[str, ...]] = field(default_factory=dict)
    samples: dict[tuple, ir.Sample] = field(default_factory=dict)
    states: set[str] = field(default_factory=set)
    env: dict[str, int] = field(default_factory=dict)
    #: inside a function: local name -> (type, array size or 0)
    func_locals: dict[str, tuple[str, int]] | None = None
    #: names of parameters referenced (to classify calculated parameters)
    on_ref: Callable[[str], None] | None = None

    #: relations written inside noEvent(...), by id (see `_mark_no_event`)
    no_event: dict[int, ir.Expr] = field(default_factory=dict)

    def with_env(self, **env) -> "Scope":
        s = Scope(**{**self.__dict__})
        s.env = {**self.env, **env}
        return s


def _mark_no_event(marked: dict, value) -> None:
    """Remember the relations inside noEvent(...) by identity (IR nodes compare by
    value); `state_events` leaves them out of the zero crossings. The dict keeps the
    nodes alive, so their ids stay unique."""
    stack = list(value) if isinstance(value, list) else [value]
    while stack:
        e = stack.pop()
        if isinstance(e, ir.Binary):
            marked[id(e)] = e
        for child in getattr(e, "__dict__", {}).values():
            if isinstance(child, tuple):
                stack.extend(child)
            elif isinstance(child, (ir.Unary, ir.Binary, ir.Call, ir.IfExpr)):
                stack.append(child)


def _cref_parts(cref: ast.ComponentRef):
    """(dotted name, index expression or None) of a flattened component reference."""
    names, index = [], None
    node = cref
    while True:
        names.append(node.name)
        for group in node.indices or []:
            for idx in group or []:
                if idx is not None:
                    if index is not None:
                        return ".".join(names), "multi"
                    index = idx
        if not node.child:
            break
        node = node.child[0]
    return ".".join(names), index


def _const(v) -> ir.Const:
    if isinstance(v, bool):
        return ir.Const(v)
    if isinstance(v, int):
        return ir.Const(int(v))
    return ir.Const(float(v))


def _lift(v):
    return [_const(x) for x in v] if isinstance(v, list) else _const(v)


class Converter:
    def __init__(self, scope: Scope, pos: Pos):
        self.s = scope
        self.pos = pos

    def fail(self, msg: str):
        fail(self.pos, msg)

    # ------------------------------------------------------------------ scalars
    def scalar(self, e) -> ir.Expr:
        r = self.conv(e)
        if isinstance(r, list):
            self.fail(f"array expression used where a scalar is expected: {_show(e)}")
        return r

    def const_int(self, e, what: str) -> int:
        x = self.scalar(e)
        try:
            v = evaluate(x)
        except NotConstant as exc:
            self.fail(f"{what} '{_show(e)}' is not an export-time constant (it reads "
                      f"'{exc.name}'); indices and loop bounds may use only literals, "
                      "constants, structural parameters (array sizes, for-loop bounds, "
                      "or declared with annotation(Evaluate=true)) and for-loop "
                      "variables; for a runtime choice use an if-chain such as "
                      "'if p == 1 then v[1] elseif p == 2 then v[2] else ...'")
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        if not isinstance(v, int) or isinstance(v, bool):
            self.fail(f"{what} '{_show(e)}' must be an Integer, got {v!r}")
        return v

    def range(self, expr) -> list[int]:
        """Values of a for-loop range ``a:b`` or ``a:s:b``."""
        if isinstance(expr, ast.Slice):
            a = self.const_int(expr.start, "for-loop bound")
            b = self.const_int(expr.stop, "for-loop bound")
            st = self.const_int(expr.step, "for-loop step")
            if st == 0:
                self.fail("for-loop step must not be 0")
            return list(range(a, b + 1 if st > 0 else b - 1, st))
        r = self.conv(expr)
        if isinstance(r, list):
            return [self.const_int_ir(x) for x in r]
        self.fail(f"for-loop range '{_show(expr)}' must be 'a:b', 'a:s:b' or an array")

    def const_int_ir(self, x):
        try:
            return int(evaluate(x))
        except NotConstant as exc:
            self.fail(f"for-loop range reads '{exc.name}', not an export-time constant")

    # ------------------------------------------------------------------ main
    def conv(self, e):
        if isinstance(e, ast.Primary):
            if isinstance(e.value, str):
                self.fail(f"string \"{e.value}\" is only allowed as an assert message")
            if e.value is None:
                self.fail("missing expression")
            return _const(e.value)
        if isinstance(e, ast.ComponentRef):
            return self.cref(e)
        if isinstance(e, ast.Array):
            out = []
            for v in e.values:
                r = self.conv(v)
                if isinstance(r, list):
                    self.fail("nested arrays are not supported (1-D arrays only)")
                out.append(r)
            return out
        if isinstance(e, ast.IfExpression):
            return self.ifexpr(e)
        if isinstance(e, ast.Expression):
            return self.expression(e)
        if isinstance(e, (bool, int, float)):
            return _const(e)
        self.fail(f"unsupported expression {_show(e)}")

    def cref(self, cref: ast.ComponentRef):
        name, index = _cref_parts(cref)
        if index == "multi":
            self.fail(f"'{_show(cref)}': only 1-D arrays with one subscript are supported")
        s = self.s
        if name in s.env and index is None:
            return ir.Const(s.env[name])
        if name == "time" and index is None:
            if s.func_locals is not None:
                self.fail("'time' cannot be used inside a function; pass it as an input")
            return ir.Time()
        if s.func_locals is not None and name in s.func_locals:
            typ, size = s.func_locals[name]
            if size and index is not None:
                return ir.IndexedRef(name, self.scalar(index))
            if size:
                self.fail(f"whole-array use of local array '{name}' is not supported in "
                          "functions; index it")
            if index is not None:
                self.fail(f"'{name}' is a scalar and cannot be indexed")
            return ir.Ref(name)
        if name in s.values:
            value = s.values[name]
            return self._index_value(name, value, index)
        decl = s.decls.get(name) if s.func_locals is None else None
        if decl is not None:
            if s.on_ref:
                s.on_ref(name)
            if decl.size is None:
                if index is not None:
                    self.fail(f"'{name}' is a scalar and cannot be indexed")
                return ir.Ref(name)
            if index is None:
                return [ir.Ref(n) for n in decl.scalars()]
            i = self.const_int(index, f"index of '{name}'")
            if not 1 <= i <= decl.size:
                self.fail(f"index {i} out of range 1..{decl.size} for '{name}'")
            return ir.Ref(f"{name}[{i}]")
        value = _KNOWN_BUILTIN_CONSTANTS.get(name)
        if value is None:
            value = s.resolve_constant(name)
        if value is None:
            where = "in this function" if s.func_locals is not None else "in the model"
            self.fail(f"undefined name '{name}': not a variable, parameter or constant "
                      f"{where}")
        return self._index_value(name, value, index)

    def _index_value(self, name, value, index):
        if index is None:
            return _lift(value)
        if not isinstance(value, list):
            self.fail(f"'{name}' is a scalar and cannot be indexed")
        i = self.const_int(index, f"index of '{name}'")
        if not 1 <= i <= len(value):
            self.fail(f"index {i} out of range 1..{len(value)} for '{name}'")
        return _const(value[i - 1])

    def ifexpr(self, e: ast.IfExpression):
        # export-time conditions select their branch; the others are not converted
        # (they may index out of range, as in 'if parent[k] == 0 then ... else
        # v[parent[k]]')
        conds, exprs = [], []
        for c, x in zip(e.conditions, e.expressions):
            cond = self.scalar(c)
            try:
                value = evaluate(cond)
            except NotConstant:
                conds.append(cond)
                exprs.append(self.conv(x))
                continue
            if value:
                if not conds:
                    return self.conv(x)
                exprs.append(self.conv(x))
                return self._chain(conds, exprs)
        exprs.append(self.conv(e.expressions[-1]))
        return self._chain(conds, exprs)

    def _chain(self, conds, exprs):
        result = exprs[-1]
        for c, x in zip(reversed(conds), reversed(exprs[:-1])):
            result = self._map2(lambda a, b, c=c: ir.IfExpr(c, a, b), x, result)
        return result

    def _map2(self, f, a, b):
        la, lb = isinstance(a, list), isinstance(b, list)
        if la and lb:
            if len(a) != len(b):
                self.fail(f"array sizes differ: {len(a)} and {len(b)}")
            return [f(x, y) for x, y in zip(a, b)]
        if la:
            return [f(x, b) for x in a]
        if lb:
            return [f(a, y) for y in b]
        return f(a, b)

    def expression(self, e: ast.Expression):
        op = e.operator
        args = e.operands
        if isinstance(op, ast.ComponentRef):
            return self.call(str(op), args)
        if op in _ELEMENTWISE:
            op = _ELEMENTWISE[op]
        if op == "der" or op == "initial":
            return self.call(op, args)
        if op in ("-", "+") and len(args) == 1:
            a = self.conv(args[0])
            if op == "+":
                return a
            return self._map1(lambda x: _fold(ir.Unary("-", x)), a)
        if op == "not":
            return self._map1(lambda x: _fold(ir.Unary("not", x)), self.conv(args[0]))
        if op in _BINOPS and len(args) == 2:
            a, b = self.conv(args[0]), self.conv(args[1])
            if op in ("*", "/", "^") and isinstance(a, list) and isinstance(b, list) \
                    and e.operator not in (".*", "./", ".^"):
                if op == "*":  # scalar product of two vectors
                    prods = self._map2(lambda x, y: ir.Binary("*", x, y), a, b)
                    return _sum(prods)
                self.fail(f"operator '{op}' between two arrays is not supported; use "
                          f"'.{op}' for element-wise")
            if op == "/":   # Modelica '/' is always Real division, also on Integers
                a, b = self._map1(_real, a), self._map1(_real, b)
            return self._map2(lambda x, y: _fold(ir.Binary(op, x, y)), a, b)
        if isinstance(op, str):
            return self.call(op, args)
        self.fail(f"unsupported operator {op!r}")

    def _map1(self, f, a):
        return [f(x) for x in a] if isinstance(a, list) else f(a)

    # ------------------------------------------------------------------ calls
    def call(self, fname: str, args):
        s = self.s
        n = len(args)

        def need(k):
            if n != k:
                self.fail(f"{fname}() takes {k} argument(s), got {n}")

        if s.func_locals is not None and fname in ("sample", "initial", "pre", "edge",
                                                   "change", "der"):
            self.fail(f"{fname}() cannot be used inside a function")
        if fname == "der":
            need(1)
            if s.func_locals is not None:
                self.fail("der() cannot be used inside a function")
            target = self.conv(args[0])

            def d(x):
                if not isinstance(x, ir.Ref) or s.decls.get(_base(x.name)) is None:
                    self.fail(f"der() needs a Real variable, got {_show(args[0])}; "
                              "introduce a variable for the expression")
                if s.decls[_base(x.name)].type != "Real":
                    self.fail(f"der({x.name}): '{x.name}' is not Real")
                s.states.add(x.name)
                return ir.Ref(f"der({x.name})")
            return self._map1(d, target)
        if fname in ("pre", "edge", "change"):
            need(1)
            target = self.conv(args[0])

            def lower(x):
                if not isinstance(x, ir.Ref) or s.decls.get(_base(x.name)) is None:
                    self.fail(f"{fname}() needs a variable, got '{_show(args[0])}'; "
                              "introduce a Boolean/discrete variable for the expression")
                if fname == "pre":
                    return ir.Pre(x.name)
                if fname == "edge":
                    return ir.Binary("and", x, ir.Unary("not", ir.Pre(x.name)))
                return ir.Binary("<>", x, ir.Pre(x.name))
            return self._map1(lower, target)
        if fname == "initial":
            need(0)
            return ir.Initial()
        if fname == "sample":
            need(2)
            start, interval = self.scalar(args[0]), self.scalar(args[1])
            key = (start, interval)
            if key not in s.samples:
                s.samples[key] = ir.Sample(len(s.samples), start, interval)
            return s.samples[key]
        if fname in ("noEvent", "smooth"):
            need(1 if fname == "noEvent" else 2)
            value = self.conv(args[-1])
            if fname == "noEvent":
                _mark_no_event(s.no_event, value)
            return value
        if fname in ("sum", "product"):
            need(1)
            a = self.conv(args[0])
            if not isinstance(a, list):
                self.fail(f"{fname}() needs an array argument")
            return _sum(a) if fname == "sum" else _fold_list("*", a, ir.Const(1.0))
        if fname in ("min", "max"):
            if n == 1:
                a = self.conv(args[0])
                if not isinstance(a, list) or not a:
                    self.fail(f"{fname}(array) needs a non-empty array")
                r = a[0]
                for x in a[1:]:
                    r = ir.Call(fname, (r, x))
                return r
            need(2)
            return self._map2(lambda x, y: ir.Call(fname, (x, y)),
                              self.conv(args[0]), self.conv(args[1]))
        if fname in ("fill", "zeros", "ones"):
            if fname == "fill":
                need(2)
                v = self.scalar(args[0])
                k = self.const_int(args[1], "fill() size")
            else:
                need(1)
                v = ir.Const(0) if fname == "zeros" else ir.Const(1)
                k = self.const_int(args[0], f"{fname}() size")
            return [v] * k
        if fname == "size":
            a = self.conv(args[0])
            if not isinstance(a, list):
                self.fail("size() needs an array")
            return ir.Const(len(a))
        if fname == "abs" and n == 1:
            return self._map1(lambda x: ir.Call("abs", (x,)), self.conv(args[0]))
        if fname in BUILTIN_CALLS:
            need(BUILTIN_CALLS[fname])
            conv = [self.conv(a) for a in args]
            if len(conv) == 1:
                return self._map1(lambda x: ir.Call(fname, (x,)), conv[0])
            return self._map2(lambda x, y: ir.Call(fname, (x, y)), conv[0], conv[1])
        if fname in ("reinit", "assert", "terminate"):
            self.fail(f"{fname}() is not allowed inside an expression")
        if fname in s.functions:
            cname, ninputs = s.functions[fname]
            if n != ninputs:
                self.fail(f"function {fname} takes {ninputs} argument(s), got {n} "
                          "(positional arguments only, no defaults)")
            return ir.Call(cname, tuple(self.scalar(a) for a in args))
        self.fail(f"unknown function '{fname}'; the subset has the built-ins "
                  f"{', '.join(sorted(BUILTIN_CALLS))}, min, max, sum, product, fill, "
                  "zeros, ones, size, noEvent, smooth, pre, edge, change, sample, "
                  "initial, der and user functions")


def _real(e):
    if isinstance(e, ir.Const) and isinstance(e.value, int) and not isinstance(e.value, bool):
        return ir.Const(float(e.value))
    return e


def _base(name: str) -> str:
    return name.split("[", 1)[0]


def _sum(items):
    return _fold_list("+", items, ir.Const(0.0))


def _fold_list(op, items, empty):
    if not items:
        return empty
    r = items[0]
    for x in items[1:]:
        r = ir.Binary(op, r, x)
    return r


def _fold(e):
    """Fold operations on literals (indices such as k-1 become constants)."""
    if isinstance(e, ir.Unary) and isinstance(e.arg, ir.Const):
        return _const(evaluate(e))
    if isinstance(e, ir.Binary) and isinstance(e.left, ir.Const) and \
            isinstance(e.right, ir.Const) and e.op not in ("/",):
        try:
            return _const(evaluate(e))
        except (ZeroDivisionError, OverflowError, ValueError, TypeError):
            return e
    return e


def _show(e) -> str:
    """Modelica-like text of a pymoca expression, for messages."""
    if isinstance(e, ast.Primary):
        return repr(e.value) if isinstance(e.value, str) else str(e.value)
    if isinstance(e, ast.ComponentRef):
        name, index = _cref_parts(e)
        return name if index is None or index == "multi" else f"{name}[{_show(index)}]"
    if isinstance(e, ast.Expression):
        op = e.operator
        if isinstance(op, ast.ComponentRef) or op in ("der", "initial") or \
                (isinstance(op, str) and op.isalpha() and op not in ("and", "or", "not")):
            return f"{op}({', '.join(_show(a) for a in e.operands)})"
        if len(e.operands) == 1:
            return f"{op} {_show(e.operands[0])}" if op == "not" else \
                f"{op}{_show(e.operands[0])}"
        return f" {op} ".join(_show(a) for a in e.operands)
    if isinstance(e, ast.Array):
        return "{" + ", ".join(_show(v) for v in e.values) + "}"
    if isinstance(e, ast.IfExpression):
        return "if ..."
    if isinstance(e, ast.Slice):
        return f"{_show(e.start)}:{_show(e.stop)}"
    return str(e)
