"""Flatten the chosen class with pymoca, keeping what the later passes need.

pymoca turns instance symbols into plain ``ast.Symbol``s and drops the link to the
declaration. We wrap that conversion to carry over, per flat symbol, the declaration's
position, raw (unevaluated) dimensions and annotation text.
"""
from __future__ import annotations

import contextlib
import copy
import re

from pymoca import ast
from pymoca import tree as pm_tree
from pymoca.tree import _flattening

from .errors import ModelicaError, fail, pos_of, where


class Opaque:
    """A value pymoca's TreeWalker does not descend into."""
    __slots__ = ("value",)

    def __init__(self, value):
        self.value = value


@contextlib.contextmanager
def _keep_declaration_info():
    original = _flattening._instance_to_ast_symbol

    def convert(isym):
        sym = original(isym)
        ref = getattr(isym, "ast_ref", None)
        if ref is not None:
            for key in ("_pos", "_annotation", "_causality"):
                if key in ref.__dict__:
                    sym.__dict__[key] = ref.__dict__[key]
            if "_rawdims" in ref.__dict__:
                # opaque to pymoca's tree walker, which would rename the references
                sym.__dict__["_rawdims"] = Opaque(copy.deepcopy(ref.__dict__["_rawdims"]))
        return sym

    _flattening._instance_to_ast_symbol = convert
    try:
        yield
    finally:
        _flattening._instance_to_ast_symbol = original


def find_class(tree: ast.Tree, name: str) -> ast.Class:
    node = tree
    for part in name.split("."):
        nxt = node.classes.get(part) if isinstance(node, ast.Class) else None
        if nxt is None:
            known = sorted(_class_names(tree, ("model", "block")))
            hint = f"; models found: {', '.join(known)}" if known else ""
            raise ModelicaError(f"model '{name}' not found{hint}")
        node = nxt
    return node


def _class_names(node: ast.Class, kinds, prefix=""):
    for cname, c in node.classes.items():
        full = f"{prefix}{cname}"
        if c.type in kinds:
            yield full
        if c.type == "package":
            yield from _class_names(c, kinds, full + ".")


def _locate(message: str, cls: ast.Class, texts: dict[str, str]):
    """Best-effort position of a pymoca error, which has none: the first line (from
    the model's declaration on) that contains the name the message complains about."""
    names = [a or b for a, b in re.findall(r'"([A-Za-z_][\w.]*)"|resolve ([A-Za-z_][\w.]*)',
                                           message)]
    start = pos_of(cls)
    order = ([start[0]] if start and start[0] in texts else []) + \
        [f for f in texts if not start or f != start[0]]
    for n in names:
        word = re.compile(rf"\b{re.escape(n.rsplit('.', 1)[-1])}\b")
        for f in order:
            first = start[1] if start and f == start[0] else 1
            for k, line in enumerate(texts[f].splitlines()[first - 1:], start=first):
                if word.search(line.split("//", 1)[0]):
                    return (f, k)
    return start


def flatten(tree: ast.Tree, name: str, texts: dict[str, str] | None = None):
    """(flat ast.Class of the model, {function flat name: flat ast.Class})."""
    cls = find_class(tree, name)
    if cls.type not in ("model", "block"):
        fail(pos_of(cls), f"'{name}' is a {cls.type}; export a model or block")
    try:
        with _keep_declaration_info():
            flat_tree = pm_tree.flatten(tree, name)
    except ModelicaError:
        raise
    except Exception as exc:  # pymoca raises many types, without positions
        pos = _locate(str(exc), cls, texts or {})
        raise ModelicaError(f"{where(pos)}cannot flatten '{name}': {exc}") from exc
    model = flat_tree.classes[name]
    functions = {k: c for k, c in flat_tree.classes.items()
                 if k != name and c.type == "function"}
    return cls, model, functions


def where_class(cls: ast.Class) -> str:
    pos = pos_of(cls)
    return f"{pos[0]}:{pos[1]}: " if pos else ""
