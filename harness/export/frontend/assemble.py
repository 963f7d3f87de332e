"""Variables, causalized equations, when-clauses, initial equations, dependencies."""
from __future__ import annotations

from pymoca import ast

from harness.export import ir

from .annotations import DEPENDENCIES_RE, TUNABLE_RE, model_annotations
from .causalize import Candidate, match, sort_blocks, stmt_reads
from .dependencies import output_dependencies as output_deps
from .equations import ScalarEq
from .errors import ModelicaError, fail
from .evaluate import NotConstant, evaluate, refs
from .expressions import Converter
from .toposort import find_cycle, stable_toposort


def _src(pos) -> str:
    return f"{pos[0]}:{pos[1]}" if pos else ""


def _sorted_assigns(items, pos, known_targets):
    """Sort the equations of a when-body by their reads of each other; reinit last."""
    assigns = [it for it in items if isinstance(it, ScalarEq)]
    reinits = [it for it in items if isinstance(it, ir.Reinit)]
    asserts = [it for it in items if isinstance(it, ir.Assert)]
    targets = {}
    for k, a in enumerate(assigns):
        if not isinstance(a.lhs, ir.Ref):
            fail(a.pos, "a when-equation body needs explicit equations 'v = expr;' with a "
                        "variable on the left")
        if a.lhs.name in targets:
            fail(a.pos, f"'{a.lhs.name}' is assigned twice in one when-branch")
        targets[a.lhs.name] = k
    deps = {k: sorted({targets[r] for r in refs(a.rhs) if r in targets} - {k})
            for k, a in enumerate(assigns)}
    for k, a in enumerate(assigns):
        if a.lhs.name in refs(a.rhs):
            fail(a.pos, f"'{a.lhs.name}' is read on the right of its own when-equation; "
                        f"use pre({a.lhs.name}) for the value before the event")
    order, left = stable_toposort(range(len(assigns)), deps)
    if left:
        names = ", ".join(assigns[k].lhs.name for k in find_cycle(left, deps))
        fail(pos, f"the equations of this when-branch read each other in a cycle: "
                  f"{names}; use pre() for values before the event")
    stmts = [ir.Assign(assigns[k].lhs.name, assigns[k].rhs) for k in order]
    return tuple(stmts + asserts + reinits)


def assemble(b, col, initial, algorithms, functions) -> ir.FlatModel:
    decls = b.decls
    scope = b._scope
    states = scope.states
    for s in sorted(states):
        d = decls[s.split("[", 1)[0]]
        if {"parameter", "constant"} & set(d.prefixes) or "input" in d.prefixes:
            fail(d.pos, f"der({s}): '{s}' is a parameter or input, not a state")

    kind: dict[str, str] = {}          # scalar -> parameter/constant/input/var
    decl_of: dict[str, object] = {}
    for d in decls.values():
        for n in d.scalars():
            decl_of[n] = d
            if d.name in b.values:
                kind[n] = "constant"
            elif "parameter" in d.prefixes:
                kind[n] = "parameter"
            elif "input" in d.prefixes:
                kind[n] = "input"
            else:
                kind[n] = "var"

    def decl_pos(n):
        n = n[4:-1] if n.startswith("der(") else n
        d = decl_of.get(n)
        return d.pos if d else None

    # ---------------------------------------------------------------- when-clauses
    when_assigned: dict[str, object] = {}
    when_clauses = []
    for w in col.whens:
        mine = set()
        branches = []
        for cond, items in w.branches:
            for it in items:
                if isinstance(it, ScalarEq):
                    if not isinstance(it.lhs, ir.Ref):
                        fail(it.pos, "a when-equation body needs explicit equations "
                                     "'v = expr;' with a variable on the left")
                    t = it.lhs.name
                    if kind.get(t) != "var" or t in states:
                        what = "a state (use reinit)" if t in states else \
                            f"a {kind.get(t, 'unknown name')}"
                        fail(it.pos, f"'{t}' is {what} and cannot be assigned in a "
                                     "when-equation")
                    if t in when_assigned and when_assigned[t] is not w:
                        fail(it.pos, f"'{t}' is assigned in two when-equations (also at "
                                     f"{_src(when_assigned[t].pos)}); use elsewhen")
                    when_assigned[t] = w
                    mine.add(t)
                elif isinstance(it, ir.Reinit):
                    if it.state not in states:
                        fail(w.pos, f"reinit({it.state}, ...): '{it.state}' is not a "
                                    "state (it does not appear in der())")
            branches.append((cond, _sorted_assigns(items, w.pos, mine)))
        when_clauses.append(ir.WhenClause(tuple(branches), _src(w.pos)))

    for w in b.when_statements:
        for t in w.assigned:
            if kind.get(t) != "var" or t in states:
                fail(w.pos, f"'{t}' is {'a state' if t in states else 'a ' + str(kind.get(t))}"
                            " and cannot be assigned in a when-statement")
            if t in when_assigned and when_assigned[t] is not w:
                fail(w.pos, f"'{t}' is assigned in two when-clauses (also at "
                            f"{_src(when_assigned[t].pos)}); use elsewhen")
            when_assigned[t] = w
        when_clauses.append(ir.WhenClause(tuple(w.branches), _src(w.pos)))

    # ---------------------------------------------------------------- unknowns
    unknowns = []
    for d in decls.values():
        for n in d.scalars():
            if kind[n] == "var" and n not in states and n not in when_assigned:
                unknowns.append(n)
    for d in decls.values():
        for n in d.scalars():
            if n in states:
                unknowns.append(f"der({n})")
    unknown_set = set(unknowns)
    known = {n for n, k in kind.items() if k != "var"} | states | set(when_assigned)

    def check_reads(names, pos):
        for r in names:
            if r not in unknown_set and r not in known:
                if r.startswith("der("):
                    fail(pos, f"'{r}' is read but '{r[4:-1]}' is not a state")
                fail(pos, f"undefined name '{r}'")

    cands: list[Candidate] = []
    for e in col.equations:
        if isinstance(e, ir.Reinit):
            continue
        targets = []
        for side in (e.lhs, e.rhs):
            if isinstance(side, ir.Ref) and side.name in unknown_set and \
                    side.name not in targets:
                targets.append(side.name)
        check_reads(refs(e.lhs) | refs(e.rhs), e.pos)
        if not targets:
            plain = [s.name for s in (e.lhs, e.rhs) if isinstance(s, ir.Ref)]
            if plain:
                n = plain[0]
                why = "a state (defined by its der() equation)" if n in states else \
                    "assigned in a when-equation" if n in when_assigned else \
                    f"a{'n' if kind.get(n) == 'input' else ''} {kind.get(n)}"
                fail(e.pos, f"this equation would define '{n}', which is {why}; "
                            "equations must define an unknown variable")
            fail(e.pos, "equation not in explicit form: one side must be a single "
                        "variable ('v = expr', 'expr = v' or 'der(x) = expr')")
        cands.append(Candidate(targets, False, e.pos, e, refs(e.lhs) | refs(e.rhs)))
    for a in algorithms:
        for t in a.outputs:
            if t not in unknown_set:
                fail(a.pos, f"the algorithm assigns '{t}', which is "
                            f"{'a state' if t in states else 'not an unknown'} "
                            "(algorithms may assign algebraic, output and discrete "
                            "variables that no equation defines)")
        check_reads(a.inputs, a.pos)
        cands.append(Candidate(list(a.outputs), True, a.pos, a, set(a.inputs)))
    defines = match(cands, unknowns, decl_pos)
    for i, c in enumerate(cands):
        if not c.is_algorithm and i in defines:
            e, t = c.eq, defines[i][0]
            value = e.rhs if isinstance(e.lhs, ir.Ref) and e.lhs.name == t else e.lhs
            c.reads = refs(value)
    order = sort_blocks(cands, defines)
    blocks = []
    for i in order:
        c = cands[i]
        if c.is_algorithm:
            blocks.append(ir.AlgorithmBlock(c.eq.statements, tuple(c.eq.outputs),
                                            tuple(c.eq.inputs)))
            continue
        t = defines[i][0]
        e = c.eq
        value = e.rhs if isinstance(e.lhs, ir.Ref) and e.lhs.name == t else e.lhs
        blocks.append(ir.Equation(t, value, _src(e.pos)))

    # ---------------------------------------------------------------- discrete
    discrete = set(when_assigned)
    for d in decls.values():
        if d.type in ("Integer", "Boolean") or "discrete" in d.prefixes:
            discrete.update(n for n in d.scalars() if kind[n] in ("var", "input"))

    # ---------------------------------------------------------------- checks on reads
    all_whens = list(col.whens) + list(b.when_statements)
    for w, clause in zip(all_whens, when_clauses):
        for cond, body in clause.branches:
            check_reads(refs(cond) | stmt_reads(body), w.pos)
    for a in col.asserts:
        check_reads(refs(a.cond), None)

    def check_pre(names, pos, in_when=False):
        for p in sorted(names):
            if p in discrete or (in_when and kind.get(p) in ("var", "input")):
                continue
            if kind.get(p) in ("var", "input"):
                fail(pos, f"pre({p}): '{p}' is continuous; pre() of a continuous "
                          "variable is allowed only inside a when-clause (its left limit "
                          "at the event); elsewhere pre() is for discrete variables "
                          "(assigned in when-clauses, Integer, Boolean or declared "
                          "'discrete')")
            fail(pos, f"pre({p}): '{p}' is a {kind.get(p)}; "
                      "pre() is for discrete variables (assigned in when-clauses, "
                      "Integer, Boolean or declared 'discrete')")

    for e in col.equations:
        if isinstance(e, ScalarEq):
            check_pre(refs(e.lhs, pre=True) | refs(e.rhs, pre=True), e.pos)
    for w, clause in zip(all_whens, when_clauses):
        for cond, body in clause.branches:
            check_pre(stmt_reads(body, pre=True), w.pos, in_when=True)
            check_pre(refs(cond, pre=True), w.pos)
    for a in algorithms:
        check_pre(stmt_reads(a.statements, pre=True), a.pos)
    for e in initial.equations:
        if isinstance(e, ScalarEq):
            check_pre(refs(e.rhs, pre=True), e.pos)

    # ---------------------------------------------------------------- initial
    initial_targets: dict[str, object] = {}
    init_eqs = []
    for e in initial.equations:
        if isinstance(e, ir.Reinit) or not isinstance(e.lhs, ir.Ref):
            fail(getattr(e, "pos", None), "initial equations must be explicit "
                                          "assignments 'x = expr;'")
        t = e.lhs.name
        if t not in states and t not in discrete:
            fail(e.pos, f"initial equation for '{t}': the subset initializes states and "
                        "discrete variables only")
        if t in initial_targets:
            fail(e.pos, f"'{t}' has two initial equations")
        initial_targets[t] = e
        init_eqs.append(e)
    starts = {}
    for d in decls.values():
        if kind[d.scalars()[0]] not in ("var", "input"):
            continue
        start = d.symbol.start if d.symbol.start is not None else None
        if start is None or (isinstance(start, ast.Primary) and start.value is None):
            continue
        v = Converter(scope, d.pos).conv(start)
        vs = v if isinstance(v, list) else [v] * len(d.scalars())
        if len(vs) != len(d.scalars()):
            fail(d.pos, f"start value of '{d.name}' has {len(vs)} elements, expected "
                        f"{len(d.scalars())}")
        for n, x in zip(d.scalars(), vs):
            for r in refs(x):
                if kind.get(r) not in ("parameter", "constant"):
                    fail(d.pos, f"start value of '{n}' reads '{r}'; start values may "
                                "read only parameters and constants")
            try:
                starts[n] = evaluate(x, b.param_values)
            except NotConstant as exc:
                fail(d.pos, f"start value of '{n}' reads '{exc.name}'")
            if refs(x) and kind[n] == "var" and (n in states or n in discrete) and \
                    n not in initial_targets:
                # a parameter-dependent start: re-evaluated when the parameter changes
                init_eqs.append(ScalarEq(ir.Ref(n), x, d.pos))
                initial_targets[n] = init_eqs[-1]
    init_blocks = _sort_initial(init_eqs, initial_targets, kind, states, discrete,
                                unknown_set)

    # ---------------------------------------------------------------- dependencies
    input_order = [n for d in decls.values() for n in d.scalars() if kind[n] == "input"]
    outputs = [n for d in decls.values() if "output" in d.prefixes for n in d.scalars()]
    every_input = _declared_every_input(decls)
    output_dependencies = output_deps(blocks, kind, [o for o in outputs if o not in every_input],
                                      input_order)
    output_dependencies = {o: None if o in every_input else output_dependencies[o]
                           for o in outputs}

    # ---------------------------------------------------------------- variables
    variables = []
    for d in decls.values():
        ann = d.symbol.__dict__.get("_annotation", "")
        tunable = bool(TUNABLE_RE.search(ann))
        unit = d.symbol.unit.value if hasattr(d.symbol.unit, "value") else None
        desc = d.symbol.comment or ""
        mn, mx = _bound(d.symbol.min, b), _bound(d.symbol.max, b)
        for k, n in enumerate(d.scalars()):
            kd = kind[n]
            if kd == "constant":
                val = b.values[d.name]
                val = val[k] if isinstance(val, list) else val
                v = ir.Variable(n, d.type, "local", "constant", start=val)
            elif kd == "parameter":
                info = b.param_info[n]
                calc = bool(info["reads"])
                v = ir.Variable(n, d.type, "calculatedParameter" if calc else "parameter",
                                "tunable" if tunable else "fixed",
                                start=b.param_values[n],
                                binding=info["expr"] if calc else None,
                                min=mn, max=mx)
            else:
                if kd == "input":
                    caus = "input"
                elif "output" in d.prefixes:
                    caus = "output"
                else:
                    caus = "local"
                var = "discrete" if n in discrete else "continuous"
                start = starts.get(n)
                if start is None and (kd == "input" or n in states or n in discrete):
                    start = {"Real": 0.0, "Integer": 0, "Boolean": False}[d.type]
                if start is not None:
                    start = {"Real": float, "Integer": int, "Boolean": bool}[d.type](start)
                v = ir.Variable(n, d.type, caus, var, start=start, is_state=n in states)
            v.unit = unit or ""
            v.description = desc
            variables.append(v)
            if n in states:
                variables.append(ir.Variable(f"der({n})", "Real", "local", "continuous",
                                             unit=f"{unit}/s" if unit else "",
                                             derivative_of=n))
    max_step, experiment = model_annotations(b.cls)
    samples = sorted(scope.samples.values(), key=lambda s: s.index)
    return ir.FlatModel(
        name=b.model_name, description=b.cls.comment or "", variables=variables,
        parameter_order=list(b.parameter_order), equations=blocks,
        when_clauses=when_clauses, samples=samples, initial_equations=init_blocks,
        asserts=list(col.asserts), functions=functions,
        output_dependencies=output_dependencies, max_step=max_step,
        default_experiment=experiment)


def _declared_every_input(decls) -> set[str]:
    """Outputs declared `annotation(__GridSync(dependencies = "all"))`: they may depend on
    every input (the FMI 2.0 default), so their exact lists are neither computed nor written.
    The declaration only widens the exact set, so a master's ordering stays correct; it keeps
    `modelDescription.xml` O(N) where N outputs each depend on about every one of N inputs."""
    out: set[str] = set()
    for d in decls.values():
        m = DEPENDENCIES_RE.search(d.symbol.__dict__.get("_annotation", ""))
        if m is None:
            continue
        if m.group(1).strip() != '"all"':
            fail(d.pos, f"__GridSync(dependencies = {m.group(1).strip()}): the only value is "
                        '"all" (the output may depend on every input)')
        if "output" not in d.prefixes:
            fail(d.pos, f"'{d.name}' is not an output; __GridSync(dependencies = \"all\") "
                        "declares the input dependencies of an output")
        out.update(d.scalars())
    return out


def _bound(attr, b):
    if attr is None or (isinstance(attr, ast.Primary) and attr.value is None):
        return None
    try:
        v = evaluate(Converter(b._scope, None).scalar(attr), b.param_values)
    except (NotConstant, ModelicaError):
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    v = float(v)
    return None if v in (float("inf"), float("-inf")) or abs(v) >= 9e18 else v


def _sort_initial(eqs, targets, kind, states, discrete, unknown_set):
    index = {e.lhs.name: k for k, e in enumerate(eqs)}
    deps = {}
    for k, e in enumerate(eqs):
        for r in refs(e.rhs):
            if r in unknown_set:
                fail(e.pos, f"initial equation for '{e.lhs.name}' reads '{r}', which is "
                            "computed by the continuous equations; initial equations may "
                            "read parameters, inputs, time and other initialized "
                            "states/discrete variables")
        deps[k] = sorted({index[r] for r in refs(e.rhs) if r in index} - {k})
        if e.lhs.name in refs(e.rhs):
            fail(e.pos, f"initial equation for '{e.lhs.name}' reads '{e.lhs.name}' itself")
    order, left = stable_toposort(range(len(eqs)), deps)
    if left:
        cycle = find_cycle(left, deps)
        fail(eqs[cycle[0]].pos, "initial equations form a cycle: "
                                f"{', '.join(eqs[k].lhs.name for k in cycle)}")
    return [ir.Equation(eqs[k].lhs.name, eqs[k].rhs, _src(eqs[k].pos)) for k in order]
