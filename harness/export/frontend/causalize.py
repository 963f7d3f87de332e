"""Causalization: match every unknown to one explicit equation, then sort.

Each scalar equation may define the variable on its left (``v = expr``) or, if it is a
plain variable, the one on its right (``expr = v``); an algorithm section defines all
the variables it assigns. A bipartite matching picks the target of every equation;
a topological sort (ties broken by source order, for deterministic output) orders
the blocks. A dependency cycle is an algebraic loop and an error.
"""
from __future__ import annotations

from dataclasses import dataclass

from harness.export import ir

from .errors import ModelicaError, Pos, where
from .evaluate import refs
from .toposort import find_cycle, stable_toposort


@dataclass
class Candidate:
    """One equation or algorithm before matching."""
    targets: list[str]          # possible targets (equations) or all outputs (algorithms)
    is_algorithm: bool
    pos: Pos
    eq: object                  # the ScalarEq or Algorithm
    reads: set[str]


def _src(pos: Pos) -> str:
    return f"{pos[0]}:{pos[1]}" if pos else "?"


def match(cands: list[Candidate], unknowns: list[str], decl_pos) -> dict[int, list[str]]:
    """Equation index -> the unknown(s) it defines."""
    owner: dict[str, int] = {}
    for i, c in enumerate(cands):
        if c.is_algorithm:
            for t in c.targets:
                if t in owner:
                    raise ModelicaError(
                        f"{where(c.pos)}'{t}' is assigned in this algorithm and also "
                        f"defined at {_src(cands[owner[t]].pos)}")
                owner[t] = i

    def augment(i, seen):
        for t in cands[i].targets:
            if t in seen:
                continue
            seen.add(t)
            j = owner.get(t)
            if j is None or (not cands[j].is_algorithm and augment(j, seen)):
                owner[t] = i
                return True
        return False

    order = sorted((i for i, c in enumerate(cands) if not c.is_algorithm),
                   key=lambda i: (len(cands[i].targets), i))
    for i in order:
        if not augment(i, set()):
            c = cands[i]
            others = ", ".join(f"'{t}' (defined at {_src(cands[owner[t]].pos)})"
                               for t in c.targets if t in owner)
            raise ModelicaError(
                f"{where(c.pos)}over-determined: this equation has no variable left to "
                f"solve for; {others} already defined by other equations")
    missing = [u for u in unknowns if u not in owner]
    if missing:
        u = missing[0]
        raise ModelicaError(
            f"{where(decl_pos(u))}variable '{u}' has no equation defining it "
            f"({len(missing)} without: {', '.join(missing[:10])}); add an explicit "
            "equation 'v = expr;' (or 'der(x) = expr;' for a state)")
    out: dict[int, list[str]] = {}
    for t, i in owner.items():
        out.setdefault(i, []).append(t)
    for i in out:
        if cands[i].is_algorithm:
            out[i] = list(cands[i].targets)
    return out


def sort_blocks(cands: list[Candidate], defines: dict[int, list[str]]) -> list[int]:
    """Indices of the candidates in evaluation order."""
    definer = {t: i for i, ts in defines.items() for t in ts}
    deps = {i: sorted({definer[r] for r in cands[i].reads if r in definer} - {i})
            for i in defines}
    self_loops = [i for i in defines if any(definer.get(r) == i for r in cands[i].reads)
                  and not cands[i].is_algorithm]
    if self_loops:
        i = self_loops[0]
        t = defines[i][0]
        raise ModelicaError(f"{where(cands[i].pos)}algebraic loop: the equation for '{t}' "
                            f"reads '{t}' itself; the subset needs explicit equations "
                            "'v = expr' without v in expr")
    order, left = stable_toposort(sorted(defines), deps)
    if left:
        cycle = find_cycle(left, deps)
        names = [t for i in cycle for t in defines[i]]
        lines = ", ".join(_src(cands[i].pos) for i in cycle)
        raise ModelicaError(
            f"{where(cands[cycle[0]].pos)}algebraic loop between {', '.join(names)} "
            f"(equations at {lines}); the subset needs equations that can be evaluated "
            "in sequence: break the loop with a state (der), pre(), or solve it by hand")
    return order


def stmt_reads(statements, pre: bool = False) -> set[str]:
    """Names the statements read (``pre=True``: the names under pre())."""
    out: set[str] = set()
    for st in statements:
        if isinstance(st, (ir.Assign, ir.Reinit)):
            refs(st.value, out, pre)
            if getattr(st, "index", None) is not None:
                refs(st.index, out, pre)
        elif isinstance(st, ir.MultiAssign):
            for a in st.args:
                refs(a, out, pre)
        elif isinstance(st, ir.Assert):
            refs(st.cond, out, pre)
        elif isinstance(st, ir.If):
            for c, body in st.branches:
                refs(c, out, pre)
                out |= stmt_reads(body, pre)
            out |= stmt_reads(st.else_, pre)
        elif isinstance(st, ir.While):
            refs(st.cond, out, pre)
            out |= stmt_reads(st.body, pre)
        elif isinstance(st, ir.For):
            for e in (st.start, st.stop, st.step):
                refs(e, out, pre)
            out |= stmt_reads(st.body, pre)
    return out
