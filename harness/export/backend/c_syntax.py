"""How the C back end spells the IR: C types, variable arrays, built-ins, operators, literals,
comments. Shared by the value pass (`codegen`) and the derivative pass (`derivatives`)."""
from __future__ import annotations

import math

from harness.export.ir import BUILTINS

C_TYPES = {"Real": "double", "Integer": "int", "Boolean": "int"}
ARRAYS = {"Real": "r", "Integer": "i", "Boolean": "b"}
#: Modelica built-in -> (C function, number of arguments)
BUILTIN_C = {
    "sin": ("sin", 1), "cos": ("cos", 1), "tan": ("tan", 1), "asin": ("asin", 1), "acos": ("acos", 1),
    "atan": ("atan", 1), "atan2": ("atan2", 2), "sinh": ("sinh", 1), "cosh": ("cosh", 1),
    "tanh": ("tanh", 1), "sqrt": ("sqrt", 1), "exp": ("exp", 1), "log": ("log", 1), "log10": ("log10", 1),
    "abs": ("fabs", 1), "sign": ("gs_sign", 1), "min": ("fmin", 2), "max": ("fmax", 2),
    "floor": ("floor", 1), "ceil": ("ceil", 1), "integer": ("floor", 1), "mod": ("gs_mod", 2),
    "rem": ("gs_rem", 2), "div": ("gs_div", 2),
}
assert set(BUILTIN_C) == set(BUILTINS)
BINARY_C = {"+": "+", "-": "-", "*": "*", "<": "<", "<=": "<=", ">": ">", ">=": ">=", "==": "==",
             "<>": "!=", "and": "&&", "or": "||"}


def c_string(text: str) -> str:
    """A C string literal for `text` (printable ASCII kept, everything else escaped)."""
    out = []
    for ch in text.encode("utf-8"):
        c = chr(ch)
        if c in '"\\':
            out.append("\\" + c)
        elif 32 <= ch < 127 and c != "?":   # '?' escaped against trigraphs
            out.append(c)
        else:
            out.append(f"\\{ch:03o}")
    return '"' + "".join(out) + '"'


def c_number(value: float | int | bool) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    value = float(value)
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "HUGE_VAL" if value > 0 else "(-HUGE_VAL)"
    text = repr(value)
    if "e" not in text and "." not in text:
        text += ".0"
    return text


def comment(text: str) -> str:
    """`text` safe inside a C comment."""
    return text.replace("*/", "* /").replace("\n", " ")
