"""Which relations the runtime locates as state events, and which pre() reads are of
continuous variables.

A relation (``<``, ``<=``, ``>``, ``>=``) is a zero crossing when it reads a
continuous variable (state, algebraic, continuous input) and stands in a
when-condition, in the equation of a discrete variable (Integer, Boolean,
``discrete``) or in an algorithm section that assigns one, i.e. where its change
makes an event. Relations written inside
``noEvent(...)``, relations on ``time`` and parameters only, and relations in
Real-valued continuous equations are not: they are evaluated as before, wherever
the equations are. The runtime (``GS_STATE_EVENTS`` parts of gridsync_runtime.c)
finds the first instant inside an RK4 substep at which one of them changes and
splits the substep there.
"""
from __future__ import annotations

from harness.export import ir

from .causalize import stmt_reads
from .evaluate import refs

RELATIONS = ("<", "<=", ">", ">=")


def _relations(e, out: list, no_event: dict) -> None:
    if isinstance(e, ir.Binary):
        if e.op in RELATIONS and id(e) not in no_event:
            out.append(e)
        _relations(e.left, out, no_event)
        _relations(e.right, out, no_event)
    elif isinstance(e, ir.Unary):
        _relations(e.arg, out, no_event)
    elif isinstance(e, ir.Call):
        for a in e.args:
            _relations(a, out, no_event)
    elif isinstance(e, ir.IfExpr):
        for x in (e.cond, e.then, e.else_):
            _relations(x, out, no_event)


def _statement_relations(statements, out: list, no_event: dict) -> None:
    for st in statements:
        if isinstance(st, ir.Assign):
            _relations(st.value, out, no_event)
        elif isinstance(st, ir.MultiAssign):
            for a in st.args:
                _relations(a, out, no_event)
        elif isinstance(st, ir.If):
            for cond, body in st.branches:
                _relations(cond, out, no_event)
                _statement_relations(body, out, no_event)
            _statement_relations(st.else_, out, no_event)
        elif isinstance(st, ir.While):
            _relations(st.cond, out, no_event)
            _statement_relations(st.body, out, no_event)


def add_state_events(model: ir.FlatModel, no_event: dict) -> ir.FlatModel:
    """Fill `model.zero_crossings` and `model.pre_continuous` (in place)."""
    continuous = {v.name for v in model.variables
                  if v.variability == "continuous" and v.derivative_of is None}
    discrete = {v.name for v in model.variables if v.variability == "discrete"}
    candidates: list[ir.Binary] = []
    for clause in model.when_clauses:
        for cond, _ in clause.branches:
            _relations(cond, candidates, no_event)
    for b in model.equations:
        if isinstance(b, ir.Equation) and b.target in discrete:
            _relations(b.value, candidates, no_event)
        elif isinstance(b, ir.AlgorithmBlock) and set(b.outputs) & discrete:
            _statement_relations(b.statements, candidates, no_event)
    found: list[ir.Binary] = []
    for r in candidates:
        if refs(r) & continuous and r not in found:
            found.append(r)
    model.zero_crossings = found
    pre = set()
    for clause in model.when_clauses:
        for _, body in clause.branches:
            pre |= stmt_reads(body, pre=True)
    model.pre_continuous = sorted(pre & continuous)
    return model
