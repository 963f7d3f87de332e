"""Assemble the `FlatModel` from a flattened pymoca class (the front end's main pass)."""
from __future__ import annotations

import copy
import re

from pymoca import ast

from harness.export import ir

from . import functions as fn
from .annotations import EVALUATE_RE
from .assemble import assemble
from .connectors import check_connections
from .constants import PackageConstants
from .equations import EquationCollector, collect_algorithms
from .errors import ModelicaError, fail, pos_of, where
from .evaluate import NotConstant, evaluate, ordered_refs
from .expressions import Converter, Decl, Scope, _cref_parts
from .flatten import find_class
from .parse import parse_text
from .structure import crefs, size_crefs, walk_structure
from .toposort import find_cycle, stable_toposort

TYPES = ("Real", "Integer", "Boolean")


def _attr(sym: ast.Symbol, name: str):
    v = getattr(sym, name, None)
    if isinstance(v, ast.Primary) and v.value is None:
        return None
    return v


_NUMBER = re.compile(r"[0-9]+(\.[0-9]*)?([eE][+-]?[0-9]+)?")     # Modelica: no ".5"


def _literal(text: str):
    """A number or a `{...}` list of numbers as pymoca would parse it; None for anything else.
    (The parser takes about a millisecond per element: too slow for a topology of 1000 buses.)"""
    def number(item: str):
        item = item.strip()
        neg = item.startswith("-")
        body = item[1:].strip() if neg else item
        if not _NUMBER.fullmatch(body):
            return None
        is_int = body.isdigit()
        value = ast.Primary(value=int(body) if is_int else float(body))
        return ast.Expression(operator="-", operands=[value]) if neg else value

    text = text.strip()
    if text.startswith("{") and text.endswith("}"):
        items = [number(x) for x in text[1:-1].split(",")] if text[1:-1].strip() else [None]
        return None if any(x is None for x in items) else ast.Array(values=items)
    return number(text)


def _parse_override(name: str, text: str):
    fast = _literal(text)
    if fast is not None:
        return fast
    src = f"model __GridSyncSet parameter Real __v = {text}; end __GridSyncSet;"
    try:
        tree, _ = parse_text(src, f"--set {name}")
    except ModelicaError as exc:
        raise ModelicaError(f"--set {name}={text}: not a Modelica expression "
                            f"({str(exc).split(': ', 1)[-1]})") from None
    sym = tree.classes["__GridSyncSet"].symbols["__v"]
    return PackageConstants.binding(sym)


class Builder:
    def __init__(self, tree, cls, flat, functions, model_name: str, overrides):
        self.tree, self.cls, self.flat = tree, cls, flat
        self.model_name = model_name
        self.overrides = dict(overrides or {})
        self.flat_functions = functions
        self.consts = PackageConstants(tree, model_name)
        self.consts.evaluate_binding = self._package_constant
        self.decls: dict[str, Decl] = {}
        self.values: dict[str, object] = {}      # export-time values
        self.structural: list[str] = []
        self._busy: set[str] = set()
        self._sized: set[str] = set()

    # ------------------------------------------------------------------ helpers
    def _package_constant(self, sym: ast.Symbol, full: str):
        binding = PackageConstants.binding(sym)
        if binding is None:
            fail(pos_of(sym), f"constant '{full}' has no value")
        context = full.rsplit(".", 1)[0]
        scope = Scope(decls={}, values={},
                      resolve_constant=lambda n: self.consts.value(n, context))
        v = Converter(scope, pos_of(sym)).conv(binding)
        return self._value_of(v, pos_of(sym), f"constant '{full}'")

    def _value_of(self, v, pos, what):
        try:
            if isinstance(v, list):
                return [evaluate(x) for x in v]
            return evaluate(v)
        except NotConstant as exc:
            fail(pos, f"{what} must have an export-time value, but it reads '{exc.name}'")
        except (ZeroDivisionError, ValueError, OverflowError) as exc:
            fail(pos, f"{what}: cannot evaluate: {exc}")

    # ------------------------------------------------------------------ build
    def build(self) -> ir.FlatModel:
        self._check_functions_raw()
        self._declarations()
        self._apply_overrides()
        self._scope = Scope(decls=self.decls, values=self.values,
                            resolve_constant=lambda n: self.consts.value(n))
        self._scope.functions = {name: (fn.c_name(name), fn.n_inputs(c))
                                 for name, c in self.flat_functions.items()}
        self._scope.function_outputs = {name: fn.output_types(c)
                                        for name, c in self.flat_functions.items()}
        self._structural()
        for name in self.decls:
            self._ensure_size(name)
        self._parameters()
        collected = EquationCollector(self._scope).collect(self.flat.equations)
        initial = EquationCollector(self._scope).collect(self.flat.initial_equations)
        if initial.whens:
            fail(initial.whens[0].pos, "when-equations are not allowed in 'initial "
                                        "equation'; use 'when initial() then'")
        algorithms, self.when_statements = collect_algorithms(self.flat.statements,
                                                              self._scope)
        check_connections(collected, algorithms, self.when_statements, self.decls, self.cls)
        functions = fn.callees_first([fn.convert(name, c, self._scope,
                                                 pos_of(find_class(self.tree, name)))
                                      for name, c in self.flat_functions.items()])
        return assemble(self, collected, initial, algorithms, functions)

    def _check_functions_raw(self):
        def walk(node: ast.Class):
            for c in node.classes.values():
                if c.type == "function":
                    for s in c.symbols.values():
                        if "input" in s.prefixes and PackageConstants.binding(s) is not None:
                            fail(pos_of(s), f"function input '{s.name}' of '{c.name}' has "
                                            "a default value; the subset calls functions "
                                            "with all arguments given by position, so "
                                            "remove the default")
                walk(c)
        walk(self.tree)

    def _declarations(self):
        for name, sym in self.flat.symbols.items():
            tname = sym.type.name if isinstance(sym.type, ast.ComponentRef) else str(sym.type)
            pos = pos_of(sym)
            if tname not in TYPES:
                fail(pos, f"'{name}' has type '{tname}'; the subset has Real, Integer and "
                          "Boolean variables (and models as sub-components)")
            self.decls[name] = Decl(name, tname, None, list(sym.prefixes), sym, pos)

    def _apply_overrides(self):
        for name, text in self.overrides.items():
            d = self.decls.get(name)
            if d is None or not ({"parameter", "constant"} & set(d.prefixes)):
                params = [n for n, x in self.decls.items() if "parameter" in x.prefixes]
                raise ModelicaError(
                    f"--set {name}: '{name}' is not a parameter of {self.model_name} "
                    f"(parameters: {', '.join(params) or 'none'})")
            if "constant" in d.prefixes:
                raise ModelicaError(f"--set {name}: '{name}' is a constant; only "
                                    "parameters can be set")
            d.symbol.value = _parse_override(name, str(text))
            d.symbol.__dict__["_overridden"] = True

    def _rel(self, decl: Decl, name: str) -> str:
        """A name written in decl's declaration, as a flat name."""
        prefix = decl.name.rsplit(".", 1)[0] + "." if "." in decl.name else ""
        while True:
            if prefix + name in self.decls:
                return prefix + name
            if not prefix:
                return name
            prefix = prefix[:-1].rsplit(".", 1)[0] + "." if "." in prefix[:-1] else ""

    def _relativize(self, decl: Decl, expr):
        """A copy of an expression from decl's declaration, with flat names."""
        expr = copy.deepcopy(expr)
        stack = [expr]
        while stack:
            e = stack.pop()
            if isinstance(e, ast.ComponentRef):
                name, index = _cref_parts(e)
                if index is None:
                    e.name, e.child = self._rel(decl, name), []
                elif index != "multi":
                    stack.append(index)
            elif isinstance(e, ast.Expression):
                stack.extend(e.operands)
            elif isinstance(e, ast.IfExpression):
                stack.extend(list(e.conditions) + list(e.expressions))
            elif isinstance(e, ast.Array):
                stack.extend(e.values)
        return expr

    def _rawdims(self, decl: Decl):
        raw = decl.symbol.__dict__.get("_rawdims")
        dims = raw.value if raw is not None else decl.symbol.dimensions
        out = [d for group in dims for d in group
               if not (isinstance(d, ast.Primary) and d.value is None)]
        return out

    def _structural(self):
        seeds: list[str] = []
        for d in self.decls.values():
            for dim in self._rawdims(d):
                seeds.extend(self._rel(d, n) for n in crefs(dim, []))
            if EVALUATE_RE.search(d.symbol.__dict__.get("_annotation", "")):
                seeds.append(d.name)
            if "constant" in d.prefixes:
                seeds.append(d.name)
        names: list[str] = []
        walk_structure(self.flat.equations, names)
        walk_structure(self.flat.initial_equations, names)
        walk_structure(self.flat.statements, names)
        seeds.extend(names)
        for d in self.decls.values():
            if d.symbol.value is not None:
                size_crefs(d.symbol.value, names)
        seeds.extend(names)
        for s in seeds:
            if s in self.decls:
                self._make_structural(s, None)

    def _make_structural(self, name: str, user):
        if name in self.values:
            return
        d = self.decls[name]
        if not ({"parameter", "constant"} & set(d.prefixes)):
            fail(user.pos if user else d.pos,
                 f"'{name}' is used as an array size, for-loop bound or structural value "
                 "but is not a parameter or constant")
        if name in self._busy:
            fail(d.pos, f"structural parameter '{name}' depends on itself")
        self._busy.add(name)
        binding = _attr(d.symbol, "value")
        if binding is None:
            fail(d.pos, f"structural parameter '{name}' (an array size, for-loop bound, or "
                        "Evaluate=true) needs a value: declare it with '= value' or set it "
                        f"with --set {name}=...")
        for r in crefs(binding, []):
            if r in self.decls and r != name:
                rd = self.decls[r]
                if {"parameter", "constant"} & set(rd.prefixes):
                    self._make_structural(r, d)
                self._ensure_size(r)
        self._ensure_size(name)
        v = Converter(self._scope, d.pos).conv(binding)
        value = self._value_of(v, d.pos, f"structural parameter '{name}'")
        if d.size is not None:
            if not isinstance(value, list):
                value = [value] * d.size
            if len(value) != d.size:
                fail(d.pos, f"'{name}' has size {d.size} but its value has {len(value)} "
                            "elements")
        elif isinstance(value, list):
            fail(d.pos, f"'{name}' is a scalar but its value is an array")
        value = self._typed(d, value)
        self._busy.discard(name)
        self.values[name] = value
        self.structural.append(name)

    def _typed(self, d: Decl, value):
        def one(x):
            if d.type == "Integer":
                if isinstance(x, float) and not x.is_integer():
                    fail(d.pos, f"Integer '{d.name}' gets the non-integer value {x}")
                return int(x)
            if d.type == "Boolean":
                return bool(x)
            return float(x)
        return [one(x) for x in value] if isinstance(value, list) else one(value)

    def _ensure_size(self, name: str):
        if name in self._sized:
            return
        d = self.decls[name]
        self._sized.add(name)
        dims = self._rawdims(d)
        if not dims:
            return
        if len(dims) > 1:
            fail(d.pos, f"'{name}' has several dimensions; the subset has 1-D arrays only")
        for r in crefs(dims[0], []):
            rr = self._rel(d, r)
            if rr in self.decls:
                self._make_structural(rr, d)
        dim = self._relativize(d, dims[0])
        d.size = Converter(self._scope, d.pos).const_int(dim, f"size of '{name}'")
        if d.size < 0:
            fail(d.pos, f"size of '{name}' is negative ({d.size})")

    # ------------------------------------------------------------------ parameters
    def _parameters(self):
        """Non-structural parameters: values, bindings and evaluation order."""
        self.param_info: dict[str, dict] = {}
        scope = self._scope
        for d in self.decls.values():
            if "parameter" not in d.prefixes or d.name in self.values:
                continue
            names = d.scalars()
            binding = _attr(d.symbol, "value")
            if binding is None:
                start = _attr(d.symbol, "start")
                exprs = None
                if start is not None:
                    exprs = Converter(scope, d.pos).conv(start)
                if exprs is None:
                    zero = {"Real": 0.0, "Integer": 0, "Boolean": False}[d.type]
                    exprs = [ir.Const(zero)] * len(names) if d.size is not None \
                        else ir.Const(zero)
            else:
                exprs = Converter(scope, d.pos).conv(binding)
            if d.size is None:
                if isinstance(exprs, list):
                    fail(d.pos, f"scalar parameter '{d.name}' has an array value")
                exprs = [exprs]
            elif not isinstance(exprs, list):
                exprs = [exprs] * d.size
            if len(exprs) != len(names):
                fail(d.pos, f"'{d.name}' has size {len(names)} but its value has "
                            f"{len(exprs)} elements")
            for n, e in zip(names, exprs):
                self.param_info[n] = {"decl": d, "expr": e}
        # classify and order
        for n, info in self.param_info.items():
            reads = ordered_refs(info["expr"])
            for r in reads:
                if r not in self.param_info:
                    what = "a variable" if r in self.decls or "[" in r else "unknown"
                    fail(info["decl"].pos, f"the value of parameter '{n}' reads '{r}', "
                                           f"{what}; parameter bindings may read only "
                                           "parameters and constants")
            if isinstance(info["expr"], (ir.Time, ir.Pre, ir.Sample, ir.Initial)):
                fail(info["decl"].pos, f"parameter '{n}' must not depend on time or events")
            info["reads"] = reads
        calculated = [n for n, i in self.param_info.items() if i["reads"]]
        self.parameter_order = self._order_parameters(calculated)
        self.param_values: dict[str, object] = {}
        for n, i in self.param_info.items():
            if not i["reads"]:
                self.param_values[n] = self._typed(
                    i["decl"], self._value_of(i["expr"], i["decl"].pos, f"parameter '{n}'"))
        for n in self.parameter_order:
            i = self.param_info[n]
            try:
                self.param_values[n] = self._typed(i["decl"],
                                                   evaluate(i["expr"], self.param_values))
            except (ZeroDivisionError, ValueError, OverflowError) as exc:
                fail(i["decl"].pos, f"parameter '{n}': cannot evaluate its default: {exc}")
            except NotConstant as exc:
                # a user function call: the default is needed at export (the FMU's start value)
                fail(i["decl"].pos, f"parameter '{n}': its value cannot be evaluated at export "
                                    f"({exc.name} is not an export-time expression; a parameter "
                                    "binding may call built-in functions, not user functions)")

    def _order_parameters(self, calculated: list[str]) -> list[str]:
        index = {n: k for k, n in enumerate(calculated)}
        deps = {k: [index[r] for r in self.param_info[n]["reads"] if r in index]
                for n, k in index.items()}
        order, left = stable_toposort(range(len(calculated)), deps)
        if left:
            cycle = [calculated[k] for k in find_cycle(left, deps)]
            d = self.param_info[cycle[0]]["decl"]
            raise ModelicaError(f"{where(d.pos)}parameter bindings form a cycle: "
                                f"{' -> '.join(cycle + cycle[:1])}")
        return [calculated[k] for k in order]
