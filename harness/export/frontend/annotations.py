"""Model annotations: ``experiment(...)`` and the GridSync vendor annotation.

``annotation(experiment(StartTime=0, StopTime=1, Interval=1e-4),
__GridSync(maxStep=1e-5))`` gives `FlatModel.default_experiment` and
`FlatModel.max_step` (the FMU's default maximum internal RK4 step).
"""
from __future__ import annotations

import re

from pymoca import ast

from .errors import fail, pos_of

_EXPERIMENT_KEYS = {"StartTime": "startTime", "StopTime": "stopTime",
                    "Interval": "stepSize", "Tolerance": "tolerance"}
DEFAULT_MAX_STEP = 1e-4
#: declaration annotations (pymoca drops them; `parse.py` keeps their text)
EVALUATE_RE = re.compile(r"\bEvaluate\s*=\s*true\b")
TUNABLE_RE = re.compile(r"__GridSync\s*\([^)]*\btunable\s*=\s*true\b")
#: an output declared to depend on every input: written as the FMI 2.0 default (no
#: `dependencies` attribute) instead of its exact list
DEPENDENCIES_RE = re.compile(r"__GridSync\s*\([^)]*\bdependencies\s*=\s*(\"[^\"]*\"|[^,)]*)")


def _number(expr, pos, what):
    neg = False
    if isinstance(expr, ast.Expression) and expr.operator == "-" and len(expr.operands) == 1:
        neg, expr = True, expr.operands[0]
    if isinstance(expr, ast.Primary) and isinstance(expr.value, (int, float)) and \
            not isinstance(expr.value, bool):
        return -float(expr.value) if neg else float(expr.value)
    fail(pos, f"annotation {what} must be a number literal")


def _args(mod: ast.ClassModification):
    for arg in mod.arguments:
        v = arg.value
        if isinstance(v, ast.ElementModification):
            yield v.component.name, v


def model_annotations(cls: ast.Class):
    """(max_step, default_experiment) from the model class's annotation."""
    pos = pos_of(cls)
    max_step, experiment = DEFAULT_MAX_STEP, {}
    ann = cls.annotation
    if ann is None:
        return max_step, experiment
    for name, em in _args(ann):
        sub = next((m for m in em.modifications if isinstance(m, ast.ClassModification)),
                   None)
        if sub is None:
            continue
        if name == "experiment":
            for key, item in _args(sub):
                if key in _EXPERIMENT_KEYS and item.modifications:
                    experiment[_EXPERIMENT_KEYS[key]] = _number(
                        item.modifications[0], pos, f"experiment({key}=...)")
        elif name == "__GridSync":
            for key, item in _args(sub):
                if key == "maxStep" and item.modifications:
                    max_step = _number(item.modifications[0], pos, "__GridSync(maxStep=...)")
                    if not max_step > 0:
                        fail(pos, "__GridSync(maxStep=...) must be positive")
                else:
                    fail(pos, f"unknown __GridSync annotation entry '{key}'; the model "
                              "annotation knows maxStep")
    return max_step, experiment
