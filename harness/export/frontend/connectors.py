"""Causal connectors and connect().

``connector RealInput = input Real;`` (or ``output``; ``Integer``, ``Boolean``) is a
short class whose causality pymoca drops. `parse.py` stamps each such class with
its causality (``_causality``) from the parse tree; `lower_connectors` then, before
flattening, declares every component of a connector type as the plain ``input
Real`` / ``output Real`` it stands for, and replaces every ``connect(a, b)`` by the
equation ``a = b`` marked ``_connect`` (pymoca's own connect handling would turn it
into ``a.Real = b.Real``). After the equations are collected (for-loops expanded),
`check_connections` checks the directions: in a connect written in class C, an
input of C itself or an output of a sub-component of C drives (is a source), an
output of C or an input of a sub-component is driven (a sink). Every connection
set needs exactly one source; every sub-component input must be connected or
given an equation. Causalization then orients each ``sink = source`` equation.
"""
from __future__ import annotations

from pymoca import ast

from harness.export import ir

from .errors import fail, pos_of, where


def _dotted(cref) -> str:
    parts = []
    while isinstance(cref, ast.ComponentRef):
        parts.append(cref.name)
        cref = cref.child[0] if cref.child else None
    return ".".join(parts)


def _depth(cref) -> int:
    n = 0
    while isinstance(cref, ast.ComponentRef):
        n += 1
        cref = cref.child[0] if cref.child else None
    return n


def _classes(node, prefix: str = ""):
    for name, c in node.classes.items():
        yield prefix + name, c
        yield from _classes(c, prefix + name + ".")


def _lookup(table: dict, name: str, scope: str):
    """Modelica-style: ``name`` in the enclosing scopes of class ``scope``, innermost first."""
    parts = scope.split(".") if scope else []
    for k in range(len(parts), -1, -1):
        full = ".".join(parts[:k] + [name])
        if full in table:
            return full
    return None


def _lower_equations(equations):
    out = []
    for e in equations:
        if isinstance(e, ast.ConnectClause):
            eq = ast.Equation(left=e.left, right=e.right)
            eq.__dict__["_pos"] = pos_of(e)
            eq.__dict__["_connect"] = (_depth(e.left), _depth(e.right),
                                       f"connect({_dotted(e.left)}, {_dotted(e.right)})")
            out.append(eq)
            continue
        if isinstance(e, ast.ForEquation):
            e.equations = _lower_equations(e.equations)
        elif isinstance(e, ast.IfEquation):
            e.blocks = [_lower_equations(b) for b in e.blocks]
        out.append(e)
    return out


def lower_connectors(tree: ast.Tree) -> None:
    """Components of causal connector types become plain inputs/outputs; connect
    clauses become marked equations (in place, before flattening)."""
    classes = dict(_classes(tree))
    connectors = {full: c for full, c in classes.items() if "_causality" in c.__dict__}
    for full, c in classes.items():
        for sym in c.symbols.values():
            for word in ("input", "output"):
                if word in sym.prefixes:
                    # pymoca drops input/output of sub-components' symbols: keep it
                    sym.__dict__["_causality"] = word
            if not isinstance(sym.type, ast.ComponentRef):
                continue
            hit = _lookup(connectors, _dotted(sym.type), full)
            if hit is None:
                continue
            conn = connectors[hit]
            causality, base = conn.__dict__["_causality"], conn.__dict__["_base"]
            if {"input", "output"} & set(sym.prefixes):
                fail(pos_of(sym), f"'{sym.name}' has the connector type '{hit}', which is "
                                  f"already an {causality}; drop the input/output prefix")
            sym.type = ast.ComponentRef(name=base)
            sym.prefixes = [causality] + list(sym.prefixes)
            sym.__dict__["_causality"] = causality
        c.equations = _lower_equations(c.equations)


class _Sets:
    """Union-find over scalar connector names."""

    def __init__(self):
        self.parent: dict[str, str] = {}

    def find(self, x: str) -> str:
        self.parent.setdefault(x, x)
        while self.parent[x] != x:
            self.parent[x] = self.parent[self.parent[x]]
            x = self.parent[x]
        return x

    def union(self, a: str, b: str) -> None:
        self.parent[self.find(a)] = self.find(b)


def _io(decl) -> str | None:
    """'input', 'output' or None, also for sub-components' variables."""
    io = decl.symbol.__dict__.get("_causality")
    if io is None:
        io = next((w for w in ("input", "output") if w in decl.prefixes), None)
    return io


def _role(decl, depth: int, name: str, pos, text: str) -> str:
    if depth > 2:
        fail(pos, f"{text}: '{name}' is a connector of a sub-component's sub-component; "
                  "connect only the class's own connectors and those of its direct "
                  "sub-components")
    own = depth == 1
    if _io(decl) == "input":
        return "source" if own else "sink"
    if _io(decl) == "output":
        return "sink" if own else "source"
    fail(pos, f"{text}: '{name}' is not a connector (neither input nor output); connect "
              "joins connectors such as 'RealInput u;' / 'RealOutput y;'")


def _what(decl, depth: int, name: str) -> str:
    kind = _io(decl)
    return f"the {kind} '{name}'" + (" of a sub-component" if depth == 2 else "")


def _decl_of(decls: dict, name: str):
    d = decls.get(name)
    if d is None and name.endswith("]"):
        d = decls.get(name[:name.rindex("[")])
    return d


def _otherwise_defined(collected, algorithms, when_statements) -> set[str]:
    """Names some non-connect equation, algorithm or when-clause could define."""
    defined: set[str] = set()
    for se in collected.equations:
        if getattr(se, "connect", None) is not None:
            continue
        for side in (getattr(se, "lhs", None), getattr(se, "rhs", None)):
            if isinstance(side, ir.Ref):
                defined.add(side.name)
    for a in algorithms:
        defined.update(a.outputs)
    for w in when_statements:
        defined.update(w.assigned)
    for w in collected.whens:
        for _, items in w.branches:
            defined.update(it.lhs.name for it in items
                           if isinstance(getattr(it, "lhs", None), ir.Ref))
    return defined


def check_connections(collected, algorithms, when_statements, decls: dict, cls) -> None:
    """File:line errors for wrong connections and unconnected sub-component inputs.

    A variable can be a sink in one connect and a source in another: ``sub.u`` is
    driven from outside ``sub`` and drives inside it. The source of a connection set
    is the member that is a source somewhere and a sink nowhere."""
    sets = _Sets()
    roles: dict[str, set[str]] = {}
    what: dict[str, str] = {}
    where_: dict[str, tuple] = {}                # name -> (pos, connect text) of its first connect
    for se in collected.equations:
        info = getattr(se, "connect", None)
        if info is None:
            continue
        (d_l, d_r, text), pos = info, se.pos
        if not (isinstance(se.lhs, ir.Ref) and isinstance(se.rhs, ir.Ref)):
            fail(pos, f"{text} needs two connector references")
        sides = []
        for ref, depth in ((se.lhs, d_l), (se.rhs, d_r)):
            d = _decl_of(decls, ref.name)
            if d is None:
                fail(pos, f"{text}: unknown connector '{ref.name}'")
            sides.append((ref.name, _role(d, depth, ref.name, pos, text), _what(d, depth, ref.name)))
        (a, ra, wa), (b, rb, wb) = sides
        if ra == rb == "source":
            fail(pos, f"{text} connects two outputs (signal sources): {wa} and {wb}; an "
                      "output may drive inputs but not another output")
        for n, r, w in sides:
            roles.setdefault(n, set()).add(r)
            what.setdefault(n, w)
            where_.setdefault(n, (pos, text))
        sets.union(a, b)
    defined = _otherwise_defined(collected, algorithms, when_statements)
    groups: dict[str, list[str]] = {}
    for n in roles:
        groups.setdefault(sets.find(n), []).append(n)
    for names in groups.values():
        sources = [n for n in names if roles[n] == {"source"}]
        if len(sources) > 1:
            pos, text = max((where_[n] for n in sources), key=lambda p: (p[0] or ("", 0))[1])
            fail(pos, f"{text} joins two outputs (signal sources) in one connection: "
                      f"{what[sources[0]]} and {what[sources[1]]}")
        if not sources and not set(names) & defined:
            pos, text = where_[names[0]]
            fail(pos, f"{text} connects two inputs (signal sinks) and no output drives "
                      "them; connect an output (or an input of the enclosing class) to them")
    driven = defined | {n for n, r in roles.items() if "sink" in r}
    _check_unconnected(decls, driven, cls)


def _check_unconnected(decls, driven: set, cls) -> None:
    for d in decls.values():
        if "." not in d.name or _io(d) != "input":
            continue
        for n in d.scalars():
            if n not in driven:
                comp = d.name.rsplit(".", 1)[0]
                top = cls.symbols.get(d.name.split(".", 1)[0])
                pos = pos_of(top) if top is not None and pos_of(top) else d.pos
                declared = where(d.pos).rstrip(": ")
                fail(pos, f"input '{n}' of sub-component '{comp}' is not connected: "
                          f"connect it (connect(..., {n})) or give it an equation "
                          f"'{n} = ...;'" + (f" (the input is declared at {declared})"
                                             if declared else ""))
