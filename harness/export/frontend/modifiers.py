"""Work around pymoca resolving a modifier's value inside the modified component.

In ``SRFPLL pll(kp = kp);`` Modelica reads the right-hand ``kp`` in the enclosing
class; pymoca (0.12) resolves it inside ``pll``, so the flat model gets the
self-reference ``pll.kp = pll.kp``. A binding never legitimately reads the variable
it binds, so every reference of a flat symbol's value to the symbol itself is
redirected to the same name one level up (``pll.kp`` -> ``kp``), which is what the
modifier means. (A modifier naming a *different* variable that also exists inside
the component, ``b(k = x)`` with ``B`` declaring ``x``, is not caught: rename one.)
"""
from __future__ import annotations

from pymoca import ast


def _redirect(e, own: str, outer: str) -> None:
    if isinstance(e, ast.ComponentRef):
        if e.name == own and not e.child:
            e.name = outer
        for c in e.child:
            _redirect(c, own, outer)
    elif isinstance(e, ast.Expression):
        for x in e.operands:
            _redirect(x, own, outer)
    elif isinstance(e, ast.IfExpression):
        for x in list(e.conditions) + list(e.expressions):
            _redirect(x, own, outer)
    elif isinstance(e, ast.Array):
        for x in e.values:
            _redirect(x, own, outer)


def _reads(e, name: str) -> bool:
    if isinstance(e, ast.ComponentRef):
        return (e.name == name and not e.child) or any(_reads(c, name) for c in e.child)
    if isinstance(e, ast.Expression):
        return any(_reads(x, name) for x in e.operands)
    if isinstance(e, ast.IfExpression):
        return any(_reads(x, name) for x in list(e.conditions) + list(e.expressions))
    if isinstance(e, ast.Array):
        return any(_reads(x, name) for x in e.values)
    return False


def fix_modifier_self_references(flat: ast.Class) -> None:
    for name, sym in flat.symbols.items():
        if "." not in name or not _reads(sym.value, name):
            continue
        _redirect(sym.value, name, name.rsplit(".", 2)[0] + "." + name.rsplit(".", 1)[1]
                  if name.count(".") > 1 else name.rsplit(".", 1)[1])
