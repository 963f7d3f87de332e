"""Exact output dependencies: which inputs each output reaches through the sorted
equations (states, parameters and when-assigned variables cut the path)."""
from __future__ import annotations

from harness.export import ir

from .evaluate import refs


def algorithm_reads(statements) -> dict[str, set[str]]:
    """Per assigned variable, the outside variables its final value depends on.

    Data flow through the statements in order; an if-branch or while-body may not run,
    so its assignments merge with the previous value; conditions count as reads.
    A variable read before the block assigns it contributes nothing (its value is the
    start/previous value, not an input).
    """
    deps: dict[str, set[str]] = {}

    def expr_deps(e, state, control):
        out = set(control)
        for r in refs(e):
            out |= state[r] if r in state else {r}
        return out

    def run(stmts, state, control):
        for st in stmts:
            if isinstance(st, ir.Assign):
                state[st.target] = expr_deps(st.value, state, control) | \
                    (state.get(st.target, set()) if st.index is not None else set())
            elif isinstance(st, ir.MultiAssign):
                # every output of the call may depend on every argument
                d = set(control)
                for a in st.args:
                    d |= expr_deps(a, state, ())
                for t in st.targets:
                    if t is not None:
                        state[t] = set(d)
            elif isinstance(st, ir.If):
                cond_control = set(control)
                results = []
                for cond, body in st.branches:
                    cond_control |= expr_deps(cond, state, ())
                    s = {k: set(v) for k, v in state.items()}
                    run(body, s, cond_control)
                    results.append(s)
                s = {k: set(v) for k, v in state.items()}
                run(st.else_, s, cond_control)
                results.append(s)
                keys = set().union(*results)
                for k in keys:
                    merged = set().union(*(r.get(k, set()) for r in results))
                    if any(k not in r for r in results) and k in state:
                        merged |= state[k]
                    if any(r.get(k) != state.get(k) for r in results):
                        merged |= cond_control
                    state[k] = merged
            elif isinstance(st, ir.While):
                while True:
                    before = {k: set(v) for k, v in state.items()}
                    c = control | expr_deps(st.cond, state, ())
                    s = {k: set(v) for k, v in state.items()}
                    run(st.body, s, c)
                    for k, v in s.items():
                        state[k] = state.get(k, set()) | v
                    if state == before:
                        break

    run(statements, deps, set())
    return deps


def output_dependencies(blocks, kind, outputs, input_order) -> dict[str, list[str]]:
    """Output -> the inputs it reaches through the sorted blocks, in `input_order`.

    Demand-driven from `outputs`: only the blocks they reach are analysed (an output whose
    dependencies are declared rather than computed costs nothing), each at most once.
    """
    definer: dict[str, int] = {}
    for k, blk in enumerate(blocks):
        for t in ((blk.target,) if isinstance(blk, ir.Equation) else blk.outputs):
            definer[t] = k
    reads_of: dict[int, dict[str, set[str]]] = {}     # algorithm block -> per-output reads

    def reads(name: str) -> set[str]:
        k = definer[name]
        blk = blocks[k]
        if isinstance(blk, ir.Equation):
            return refs(blk.value)
        if k not in reads_of:
            reads_of[k] = algorithm_reads(blk.statements)
        return reads_of[k].get(name, set())

    dep: dict[str, frozenset[str]] = {}

    def earlier(name: str) -> list[str]:
        """What `name` reads that an earlier block computes (a read of its own block's
        outputs is their value before the block: no path to an input)."""
        k = definer[name]
        return [r for r in reads(name) if definer.get(r, k) < k]

    for o in outputs:            # iterative post-order: chains of any length
        if o in dep or o not in definer:
            continue
        stack = [(o, False)]
        while stack:
            name, ready = stack.pop()
            if name in dep:
                continue
            if ready:
                s: set[str] = {r for r in reads(name) if kind.get(r) == "input"}
                for r in earlier(name):
                    s |= dep[r]
                dep[name] = frozenset(s)
                continue
            stack.append((name, True))
            stack.extend((r, False) for r in earlier(name) if r not in dep)
    return {o: [i for i in input_order if i in dep.get(o, ())] for o in outputs}
