"""The FMU's view of a FlatModel's variables: value references, FMI attributes, set rules.

Shared by the C code generator and the modelDescription.xml writer so that both
agree on every value reference and on which variables may be set when.
"""
from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass

from harness.errors import UserError
from harness.export.ir import (AlgorithmBlock, Assign, Block, FlatModel, For, If, MultiAssign, Reinit, Stmt,
                               Variable, While)

MAX_STEP_NAME = "maxInternalStep"

#: variable kinds of the C runtime (enum in gridsync_runtime.h)
KIND_CALCULATED, KIND_PARAM_FIXED, KIND_PARAM_TUNABLE, KIND_INPUT, KIND_START = range(5)


class ModelError(UserError):
    """The FlatModel handed to the back end is inconsistent."""


@dataclass
class FmuVariable:
    var: Variable
    index: int               # 1-based position in ModelVariables
    vr: int                  # value reference within its type
    initial: str | None      # FMI 2.0 initial attribute (None: not written)
    kind: int                # KIND_*
    discrete: bool           # held between events (when-assigned, Integer/Boolean, discrete)

    @property
    def name(self) -> str:
        return self.var.name

    @property
    def start(self):
        """The start value written to modelDescription.xml (None when initial=calculated)."""
        if self.initial == "calculated":
            return None
        if self.var.start is not None:
            return self.var.start
        return {"Real": 0.0, "Integer": 0, "Boolean": False}[self.var.type]


def model_identifier(model: FlatModel) -> str:
    ident = re.sub(r"[^A-Za-z0-9_]", "_", model.name)
    if not ident or ident[0].isdigit():
        ident = "m_" + ident
    return ident


def _assigned_in(stmts: tuple[Stmt, ...], out: set[str], reinits: set[str]) -> None:
    for s in stmts:
        if isinstance(s, Assign):
            out.add(s.target)
        elif isinstance(s, MultiAssign):
            out.update(t for t in s.targets if t is not None)
        elif isinstance(s, Reinit):
            reinits.add(s.state)
        elif isinstance(s, If):
            for _, body in s.branches:
                _assigned_in(body, out, reinits)
            _assigned_in(s.else_, out, reinits)
        elif isinstance(s, (While, For)):
            _assigned_in(s.body, out, reinits)


def _block_targets(blocks: list[Block]) -> set[str]:
    out: set[str] = set()
    for b in blocks:
        if isinstance(b, AlgorithmBlock):
            out.update(b.outputs)
        else:
            out.add(b.target)
    return out


@dataclass
class VariableTable:
    variables: list[FmuVariable]          # ModelVariables order
    reals: list[FmuVariable]
    ints: list[FmuVariable]
    bools: list[FmuVariable]
    by_name: dict[str, FmuVariable]
    when_assigned: set[str]
    equation_assigned: set[str]

    def of_type(self, type_: str) -> list[FmuVariable]:
        return {"Real": self.reals, "Integer": self.ints, "Boolean": self.bools}[type_]


def _initial_and_kind(v: Variable, eq_assigned: set[str], init_assigned: set[str]) -> tuple[str | None, int]:
    where = f"variable {v.name!r} of the model"
    if v.causality == "parameter":
        if v.variability not in ("fixed", "tunable"):
            raise ModelError(f"{where}: a parameter must be fixed or tunable, not {v.variability!r}")
        return "exact", KIND_PARAM_TUNABLE if v.variability == "tunable" else KIND_PARAM_FIXED
    if v.causality == "calculatedParameter":
        if v.binding is None:
            raise ModelError(f"{where}: a calculatedParameter needs a binding")
        return "calculated", KIND_CALCULATED
    if v.causality == "input":
        if v.variability not in ("continuous", "discrete"):
            raise ModelError(f"{where}: an input must be continuous or discrete, not {v.variability!r}")
        return None, KIND_INPUT
    if v.causality not in ("output", "local"):
        raise ModelError(f"{where}: unknown causality {v.causality!r}")
    if v.variability == "constant":
        return "exact", KIND_CALCULATED
    if v.variability in ("fixed", "tunable"):
        return "calculated", KIND_CALCULATED
    if v.name in init_assigned or (v.name in eq_assigned and not v.is_state):
        return "calculated", KIND_CALCULATED
    # a state without initial equation, or a discrete variable held from its start value
    return "exact", KIND_START


def build_table(model: FlatModel) -> VariableTable:
    names = [v.name for v in model.variables]
    counts = Counter(names)
    dup = sorted(n for n, c in counts.items() if c > 1)
    if dup:
        raise ModelError(f"model {model.name}: duplicate variable names {dup}")
    if MAX_STEP_NAME in names:
        raise ModelError(f"model {model.name}: the name {MAX_STEP_NAME!r} is reserved for the FMU's maximum "
                         "internal step parameter")
    if not (model.max_step > 0):
        raise ModelError(f"model {model.name}: max_step must be positive, got {model.max_step!r}")
    eq_assigned = _block_targets(model.equations)
    init_assigned = _block_targets(model.initial_equations)
    when_assigned: set[str] = set()
    reinits: set[str] = set()
    for w in model.when_clauses:
        for _, body in w.branches:
            _assigned_in(body, when_assigned, reinits)
    known = set(names)
    for target in sorted((eq_assigned | init_assigned | when_assigned | reinits) - known):
        raise ModelError(f"model {model.name}: {target!r} is assigned but is not a variable of the model")
    for name in sorted(reinits):
        if not model.variable(name).is_state:
            raise ModelError(f"model {model.name}: reinit({name}, ...) needs a continuous state")
    for v in model.variables:
        if v.is_state and f"der({v.name})" not in known:
            raise ModelError(f"model {model.name}: state {v.name!r} has no variable 'der({v.name})'")
        if v.derivative_of is not None and v.derivative_of not in known:
            raise ModelError(f"model {model.name}: {v.name!r} is the derivative of unknown {v.derivative_of!r}")

    calculated = [v.name for v in model.variables if v.causality == "calculatedParameter"]
    order = list(model.parameter_order)
    missing = [n for n in calculated if n not in order]
    if missing:
        raise ModelError(f"model {model.name}: calculated parameters {missing} are not in parameter_order")
    extra = [n for n in order if n not in calculated]
    if extra or len(set(order)) != len(order):
        raise ModelError(f"model {model.name}: parameter_order must list each calculatedParameter once "
                         f"(unexpected: {extra or 'duplicates'})")

    max_step = Variable(name=MAX_STEP_NAME, type="Real", causality="parameter", variability="fixed",
                        start=float(model.max_step), unit="s",
                        description="maximum internal RK4 step of fmi2DoStep", min=None)
    counters = {"Real": 0, "Integer": 0, "Boolean": 0}
    table = VariableTable([], [], [], [], {}, when_assigned, eq_assigned)
    for v in list(model.variables) + [max_step]:
        if v.type not in counters:
            raise ModelError(f"model {model.name}: variable {v.name!r} has unsupported type {v.type!r}")
        initial, kind = _initial_and_kind(v, eq_assigned, init_assigned)
        discrete = (v.type != "Real" or v.variability == "discrete" or v.name in when_assigned)
        fv = FmuVariable(var=v, index=len(table.variables) + 1, vr=counters[v.type], initial=initial,
                         kind=kind, discrete=discrete and v.causality not in ("parameter", "calculatedParameter"))
        counters[v.type] += 1
        table.variables.append(fv)
        table.of_type(v.type).append(fv)
        table.by_name[v.name] = fv
    return table
