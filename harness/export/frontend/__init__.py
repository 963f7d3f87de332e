"""Modelica (documented subset) -> `harness.export.ir.FlatModel`.

    load_model("Test.mo", "Test.Lag", overrides={"T": "0.2"})

parses with pymoca (no cache), checks the subset with file:line errors, flattens,
expands arrays and for-loops, evaluates structural parameters, lowers events and
sorts the equations. Errors are `ModelicaError` (a `harness.errors.UserError`).
"""
from __future__ import annotations

from pathlib import Path

from harness.export import ir

from .errors import ModelicaError

__all__ = ["load_model", "ModelicaError"]


def load_model(source: str | Path | list, model: str,
               overrides: dict[str, str] | None = None) -> ir.FlatModel:
    """Load class ``model`` from a .mo file, a directory package or a list of files."""
    from .check import check_parse_tree
    from .connectors import lower_connectors
    from .flatten import flatten
    from .model import Builder
    from .modifiers import fix_modifier_self_references
    from .parse import parse_sources
    from .state_events import add_state_events

    tree, parsed = parse_sources(source, check_parse_tree)
    lower_connectors(tree)
    cls, flat, functions = flatten(tree, model, {f: text for f, _, text in parsed})
    fix_modifier_self_references(flat)
    builder = Builder(tree, cls, flat, functions, model, overrides or {})
    return add_state_events(builder.build(), builder._scope.no_event)
