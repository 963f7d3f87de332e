"""FlatModel -> the model-specific C file (`model.c`) the GridSync runtime is compiled with."""
from __future__ import annotations

import re
from collections import Counter

from harness.export.ir import (AlgorithmBlock, Assert, Assign, Binary, Block, Call, Const,
                               Equation, Expr, FlatModel, Function, IfExpr, IndexedRef, Initial,
                               MultiAssign, Pre, Ref, Reinit, Sample, Stmt, Time, Unary)

from .c_syntax import ARRAYS, BINARY_C, BUILTIN_C, C_TYPES, c_number, c_string
from .c_syntax import comment as _comment
from .control_flow import c_ident, control_flow
from .derivatives import Differentiator
from .variables import ModelError, VariableTable

GUID_PLACEHOLDER = "@GUID@"


def multi_temp(k: int) -> str:
    """The C temporary of output k of a multiple-output call."""
    return f"mo_{k}"


class _Scope:
    """How names resolve: model variables, or a function's arguments and locals."""

    def __init__(self, table: VariableTable, model: FlatModel, function: Function | None = None):
        self.table = table
        self.model = model
        self.function = function
        self.locals: dict[str, tuple[str, int]] = {}   # name -> (type, array size)
        self.loop_vars: list[str] = []
        if function is not None:
            for name, type_ in function.inputs + function.outputs:
                self.locals[name] = (type_, 0)
            for name, type_, size in function.locals:
                self.locals[name] = (type_, size)
        self.fail_return = "return 0;" if function is not None else "return;"
        self.where = f"function {function.name}" if function is not None else f"model {model.name}"

    def var(self, name: str):
        fv = self.table.by_name.get(name)
        if fv is None:
            raise ModelError(f"{self.where}: reference to unknown variable {name!r}")
        return fv

    def ref(self, name: str) -> str:
        if self.function is not None:
            if name in self.loop_vars or name in self.locals:
                if name in self.locals and self.locals[name][1]:
                    raise ModelError(f"{self.where}: array {name!r} used without an index")
                return "v_" + c_ident(name)
            raise ModelError(f"{self.where}: unknown name {name!r}")
        fv = self.var(name)
        return f"m->{ARRAYS[fv.var.type]}[{fv.vr}]"

    def target(self, name: str) -> tuple[str, str]:
        """(C lvalue, Modelica type) of an assignment target."""
        if self.function is not None:
            if name not in self.locals and name not in self.loop_vars:
                raise ModelError(f"{self.where}: assignment to unknown name {name!r}")
            type_ = self.locals.get(name, ("Real", 0))[0]
            return "v_" + c_ident(name), type_
        fv = self.var(name)
        return f"m->{ARRAYS[fv.var.type]}[{fv.vr}]", fv.var.type


class _Gen:
    def __init__(self, model: FlatModel, table: VariableTable):
        self.model = model
        self.table = table
        self.functions = {f.name: f for f in model.functions}
        self.cond_index: dict[tuple[int, int], int] = {}
        n = 0
        for w, clause in enumerate(model.when_clauses):
            for b in range(len(clause.branches)):
                self.cond_index[(w, b)] = n
                n += 1
        self.n_conds = n

    # ---- expressions ----

    def expr(self, e: Expr, s: _Scope) -> str:
        if isinstance(e, Const):
            return c_number(e.value)
        if isinstance(e, Ref):
            return s.ref(e.name)
        if isinstance(e, Time):
            if s.function is not None:
                raise ModelError(f"{s.where}: 'time' is not available inside a function")
            return "m->h->time"
        if isinstance(e, Pre):
            if s.function is not None:
                raise ModelError(f"{s.where}: pre() is not available inside a function")
            fv = s.var(e.name)
            return f"m->pre_{ARRAYS[fv.var.type]}[{fv.vr}]"
        if isinstance(e, Unary):
            if e.op == "-":
                return f"(-{self.expr(e.arg, s)})"
            if e.op == "not":
                return f"(!{self.expr(e.arg, s)})"
            raise ModelError(f"{s.where}: unknown unary operator {e.op!r}")
        if isinstance(e, Binary):
            a, b = self.expr(e.left, s), self.expr(e.right, s)
            if e.op == "/":
                return f"((double){a} / (double){b})"
            if e.op == "^":
                return f"pow((double){a}, (double){b})"
            if e.op not in BINARY_C:
                raise ModelError(f"{s.where}: unknown binary operator {e.op!r}")
            return f"({a} {BINARY_C[e.op]} {b})"
        if isinstance(e, Call):
            args = [self.expr(a, s) for a in e.args]
            if e.func in BUILTIN_C:
                cname, arity = BUILTIN_C[e.func]
                if len(args) != arity:
                    raise ModelError(f"{s.where}: {e.func}() takes {arity} argument(s), got {len(args)}")
                return f"{cname}({', '.join(f'(double){a}' for a in args)})"
            f = self.functions.get(e.func)
            if f is None:
                raise ModelError(f"{s.where}: call of unknown function {e.func!r}")
            if len(args) != len(f.inputs):
                raise ModelError(f"{s.where}: {f.name}() takes {len(f.inputs)} argument(s), got {len(args)}")
            # the value of a call is its first output; the others are not wanted here
            return f"fn_{c_ident(f.name)}({', '.join(['m'] + args + ['NULL'] * (len(f.outputs) - 1))})"
        if isinstance(e, IfExpr):
            return f"({self.expr(e.cond, s)} ? {self.expr(e.then, s)} : {self.expr(e.else_, s)})"
        if isinstance(e, Sample):
            if s.function is not None:
                raise ModelError(f"{s.where}: sample() is not available inside a function")
            if not 0 <= e.index < len(self.model.samples):
                raise ModelError(f"{s.where}: sample index {e.index} outside FlatModel.samples")
            return f"m->sample_active[{e.index}]"
        if isinstance(e, Initial):
            if s.function is not None:
                raise ModelError(f"{s.where}: initial() is not available inside a function")
            return "m->h->initial"
        if isinstance(e, IndexedRef):
            return self.indexed(e.name, e.index, s)
        raise ModelError(f"{s.where}: unknown expression {e!r}")

    def indexed(self, name: str, index: Expr, s: _Scope) -> str:
        if s.function is None or name not in s.locals or not s.locals[name][1]:
            raise ModelError(f"{s.where}: {name!r} is not a local array")
        size = s.locals[name][1]
        return (f"v_{c_ident(name)}[gs_index(m, {self.expr(index, s)}, {size}, "
                f"{c_string(s.function.name + '.' + name)})]")

    # ---- statements ----

    def assign(self, lvalue: str, type_: str, value: str) -> str:
        if type_ == "Integer":
            return f"{lvalue} = gs_round_int({value});"
        if type_ == "Boolean":
            return f"{lvalue} = ({value}) != 0;"
        return f"{lvalue} = {value};"

    def stmts(self, body: tuple[Stmt, ...], s: _Scope, ind: str) -> list[str]:
        out: list[str] = []
        for st in body:
            out += self.stmt(st, s, ind)
        return out

    def stmt(self, st: Stmt, s: _Scope, ind: str) -> list[str]:
        if isinstance(st, Assign):
            value = self.expr(st.value, s)
            if st.index is not None:
                lvalue = self.indexed(st.target, st.index, s)
                type_ = s.locals[st.target][0]
            else:
                lvalue, type_ = s.target(st.target)
                if s.function is None:
                    if s.var(st.target).var.causality in ("parameter", "input"):
                        raise ModelError(f"{s.where}: assignment to {s.var(st.target).var.causality} "
                                         f"{st.target!r}")
                    return [ind + self.assign(lvalue, type_, value) + f"  /* {_comment(st.target)} */"]
            return [ind + self.assign(lvalue, type_, value)]
        if isinstance(st, MultiAssign):
            return self.multi_assign(st, s, ind)
        if isinstance(st, Reinit):
            if s.function is not None:
                raise ModelError(f"{s.where}: reinit() is not available inside a function")
            fv = s.var(st.state)
            return [f"{ind}gs_reinit(m, {fv.vr}, {self.expr(st.value, s)});  /* {_comment(st.state)} */"]
        if isinstance(st, Assert):
            return [f"{ind}if (!{self.expr(st.cond, s)}) {{",
                    f"{ind}    gs_fail(m, \"assert failed at t = %.16g: %s\", m->h->time, {c_string(st.message)});"
                    if s.function is None else
                    f"{ind}    gs_fail(m, \"assert failed: %s\", {c_string(st.message)});",
                    f"{ind}    {s.fail_return}",
                    f"{ind}}}"]
        flow = control_flow(st, s, ind, self.expr, self.stmts)
        if flow is not None:
            return flow
        raise ModelError(f"{s.where}: unknown statement {st!r}")

    def multi_assign(self, st: MultiAssign, s: _Scope, ind: str) -> list[str]:
        """The call into temporaries (the arguments may read the targets), then the targets."""
        f = self.functions.get(st.func)
        if f is None:
            raise ModelError(f"{s.where}: call of unknown function {st.func!r}")
        if len(st.args) != len(f.inputs) or len(st.targets) > len(f.outputs):
            raise ModelError(f"{s.where}: ({', '.join(map(str, st.targets))}) := {f.name}(...) "
                             f"does not match its {len(f.inputs)} inputs and {len(f.outputs)} outputs")
        args = [self.expr(a, s) for a in st.args]
        outs = ["&" + multi_temp(k) if k < len(st.targets) and st.targets[k] is not None else "NULL"
                for k in range(1, len(f.outputs))]
        lines = [f"{ind}{{"]
        for k, (t, (_, type_)) in enumerate(zip(st.targets, f.outputs)):
            if t is not None:
                lines.append(f"{ind}    {C_TYPES[type_]} {multi_temp(k)};")
        call = f"fn_{c_ident(f.name)}({', '.join(['m'] + args + outs)})"
        lines.append(f"{ind}    {multi_temp(0)} = {call};" if st.targets[0] is not None
                     else f"{ind}    (void){call};")
        for k, t in enumerate(st.targets):
            if t is None:
                continue
            lvalue, type_ = s.target(t)
            if s.function is None and s.var(t).var.causality in ("parameter", "input"):
                raise ModelError(f"{s.where}: assignment to {s.var(t).var.causality} {t!r}")
            note = f"  /* {_comment(t)} */" if s.function is None else ""
            lines.append(f"{ind}    {self.assign(lvalue, type_, multi_temp(k))}{note}")
        lines.append(f"{ind}}}")
        return lines

    def block(self, b: Block, s: _Scope, ind: str) -> list[str]:
        return [line for part in self.block_parts(b, s, ind) for line in part]

    def block_parts(self, b: Block, s: _Scope, ind: str) -> list[list[str]]:
        """The C lines of a block in self-contained parts (a long function may be split
        between parts); the braces around an algorithm are parts of their own."""
        if isinstance(b, Equation):
            lvalue, type_ = s.target(b.target)
            note = b.target + (f"; {b.source}" if b.source else "")
            return [[ind + self.assign(lvalue, type_, self.expr(b.value, s)) + f"  /* {_comment(note)} */"]]
        if isinstance(b, AlgorithmBlock):
            head = [f"{ind}/* algorithm: {_comment(', '.join(b.outputs))} */"]
            out = self.algorithm_prologue(b, s, ind + "    ")
            return ([head, [f"{ind}{{"]] + [[line] for line in out]
                    + [self.stmt(st, s, ind + "    ") for st in b.statements]
                    + [[f"{ind}}}"]])
        raise ModelError(f"{s.where}: unknown equation block {b!r}")

    def algorithm_prologue(self, b: AlgorithmBlock, s: _Scope, ind: str) -> list[str]:
        """Modelica: a discrete output starts from pre(), a continuous one from its start value."""
        out = []
        for name in b.outputs:
            fv = s.var(name)
            arr = ARRAYS[fv.var.type]
            if fv.discrete:
                out.append(f"{ind}m->{arr}[{fv.vr}] = m->pre_{arr}[{fv.vr}];")
            else:
                start = fv.var.start if fv.var.start is not None else 0.0
                out.append(f"{ind}m->{arr}[{fv.vr}] = {c_number(start)};")
        return out

    # ---- functions ----

    def function(self, f: Function) -> tuple[str, list[str]]:
        s = _Scope(self.table, self.model, f)
        if not f.outputs:
            raise ModelError(f"function {f.name}: needs at least one output")
        ret_type = C_TYPES[f.outputs[0][1]]
        # the outputs after the first through pointers (NULL: not wanted)
        params = ", ".join(["gs_model *m"] + [f"{C_TYPES[t]} v_{c_ident(n)}" for n, t in f.inputs]
                           + [f"{C_TYPES[t]} *o_{c_ident(n)}" for n, t in f.outputs[1:]])
        proto = f"static {ret_type} fn_{c_ident(f.name)}({params})"
        body = [proto, "{"]
        for name, type_ in f.outputs:
            body.append(f"    {C_TYPES[type_]} v_{c_ident(name)} = 0;")
        for name, type_, size in f.locals:
            if size:
                body.append(f"    {C_TYPES[type_]} v_{c_ident(name)}[{size}] = {{0}};")
            else:
                body.append(f"    {C_TYPES[type_]} v_{c_ident(name)} = 0;")
        body.append("    (void)m;")
        body += self.stmts(f.body, s, "    ")
        for name, _ in f.outputs[1:]:
            body.append(f"    if (o_{c_ident(name)}) *o_{c_ident(name)} = v_{c_ident(name)};")
        body += [f"    return v_{c_ident(f.outputs[0][0])};", "}", ""]
        return proto + ";", body


#: a generated function longer than this is split into static parts of at most about this
#: many lines, called in order: compilers take time super-linear in the size of a function
#: (register allocation, alias walks), which made an unrolled network of 1000 converters take
#: minutes to compile. Below it the code is one function, as it always was.
CHUNK_LINES = 1000
_BRACES = ("    {", "    }")
_NOINLINE = ["#if defined(__GNUC__)", "#define GS_NOINLINE __attribute__((noinline))", "#else",
             "#define GS_NOINLINE", "#endif", ""]


HEADER_LINES = 5          # the comment and #include lines every model.c starts with
UNIT_MACRO = "GS_PART"


def compile_flags(model_c: str) -> list[str]:
    """Extra compiler flags for a generated `model.c`: -O1 once it had to be split into parts.
    Such code is long straight-line loads and stores, which -O1 compiles in linear time; -O2's
    extra passes (SLP vectorization, dead-store and alias walks) cost ten times as much there
    and gain little. Smaller models keep the default -O2."""
    return ["-O1"] if "GS_NOINLINE" in model_c else []


def compile_units(model_c: str) -> list[list[str]]:
    """The -D flags of the translation units `model.c` may be compiled as, in parallel: two
    halves for a split model (`GS_PART=0`, `GS_PART=1`), else the file as one unit. Without
    the macro the file is one complete unit too, as the FMU's sources are built elsewhere."""
    if f"defined({UNIT_MACRO})" not in model_c:
        return [[]]
    return [[f"-D{UNIT_MACRO}=0"], [f"-D{UNIT_MACRO}=1"]]


def _two_units(out: list[str], deferred: list[list[str]], shared: bool) -> list[str]:
    """`out` with the parts of the long functions appended, in two halves of about equal
    length that compile separately (selected by GS_PART; both when it is not defined). With
    user functions (static, in the first half) every part stays in the first half."""
    first, second = [], []
    size0 = len(out)
    size1 = 0
    for part in deferred:
        if shared or size0 <= size1:
            first += part
            size0 += len(part)
        else:
            second += part
            size1 += len(part)
    unit = f"#if !defined({UNIT_MACRO}) || {UNIT_MACRO} == "
    return (out[:HEADER_LINES] + _NOINLINE + [unit + "0"] + out[HEADER_LINES:] + first
            + ["#endif", unit + "1"] + second + ["#endif", ""])


#: a math function of one Real variable, as the generator writes it
_CALL_OF_VARIABLE = re.compile(r"\b(sin|cos|tan|exp|log|sqrt|atan|sinh|cosh|tanh)"
                               r"\(\(double\)m->r\[(\d+)\]\)")
_ASSIGNED = re.compile(r"m->r\[(\d+)\] = ")


def _hoist_calls(lines: list[str]) -> list[str]:
    """`lines` with every math call on a variable that occurs more than once, and whose variable
    the lines never assign, computed once into a constant declared first. The derivative code
    stores through `m->dr`, which a C compiler must assume may alias `m->r`, so it cannot see
    that `sin(m->r[k])` is the same value each time (4 sin/cos pairs per call of the VSC's, 1
    after). Values are the same bits: the same function of the same value, computed earlier
    (a math function sets no flag anyone reads: FMUs are built with -fno-math-errno)."""
    assigned = {int(k) for line in lines for k in _ASSIGNED.findall(line)}
    counts = Counter(m.group(0) for line in lines for m in _CALL_OF_VARIABLE.finditer(line)
                     if int(m.group(2)) not in assigned)
    names = {call: f"gs_call{k}" for k, call in enumerate(c for c, n in counts.items() if n > 1)}
    if not names:
        return list(lines)
    head = [f"    const double {name} = {call};" for call, name in names.items()]
    swap = re.compile("|".join(re.escape(c) for c in names))
    return head + [swap.sub(lambda m: names[m.group(0)], line) for line in lines]


def _chunks(parts: list[list[str]]) -> list[list[str]]:
    """Consecutive parts packed into chunks of at most CHUNK_LINES lines (a longer part alone).
    The braces that only group an algorithm's statements are dropped: a chunk may end inside."""
    chunks: list[list[str]] = [[]]
    for p in parts:
        if len(p) == 1 and p[0] in _BRACES:
            continue
        if chunks[-1] and len(chunks[-1]) + len(p) > CHUNK_LINES:
            chunks.append([])
        chunks[-1].extend(p)
    return chunks


def _n_chunks(parts: list[list[str]]) -> int:
    return len(_chunks(parts))


def _table(ctype: str, name: str, values: list[str]) -> list[str]:
    if not values:
        values = ["0"]   # C forbids empty arrays; the counts say how many are real
    lines = [f"static const {ctype} {name}[] = {{"]
    for k in range(0, len(values), 8):
        lines.append("    " + ", ".join(values[k:k + 8]) + ",")
    lines.append("};")
    return lines


#: what the generated code reads of the runtime's event state (pre() values, sample() flags and
#: instants, initial())
EVENT_STATE = ("m->pre_", "m->sample_", "m->h->initial")
#: how the generated code reads time (functions cannot: _Gen.expr refuses it there)
TIME = "m->h->time"


_READ = re.compile(r"m->([rib])\[(\d+)\]")


def _inputs_fire_nothing(conds: list[str], table: VariableTable) -> bool:
    """No discrete variable is computed by the equations, and the conditions read only
    parameters, constants and when-assigned discrete values (besides time, sample(), pre()
    and initial(), which a set does not change): a set of continuous inputs then cannot make
    an event at the communication point."""
    if any(v.discrete and v.name in table.equation_assigned for v in table.variables):
        return False
    by_ref = {(ARRAYS[v.var.type], v.vr): v for v in table.variables}
    for line in conds:
        for arr, vr in _READ.findall(line.split(" = ", 1)[1]):
            v = by_ref[(arr, int(vr))]
            if not (v.var.causality in ("parameter", "calculatedParameter")
                    or v.var.variability in ("constant", "fixed", "tunable")
                    or (v.discrete and v.name in table.when_assigned)):
                return False
    return True


def _varies(v, table) -> int:
    """When a discrete variable (Integer, Boolean, discrete Real) may change after
    initialization: 0 never (a constant, a fixed parameter; a continuous Real), 1 only in an
    event iteration (assigned in a when-branch, or nowhere after initialization), 2 at any step
    boundary (an equation's, an input, a tunable or calculated parameter). The runtime compares
    with pre() those of 1 and 2 in an event iteration, only those of 2 to find an event."""
    if v.var.type == "Real" and not v.discrete:
        return 0          # continuous, or a parameter: no discrete variable
    if v.var.variability == "constant" or (v.var.causality == "parameter"
                                           and v.var.variability == "fixed"):
        return 0
    if v.name in table.when_assigned:
        return 1
    if (v.name in table.equation_assigned or v.var.causality in ("input", "parameter",
                                                                  "calculatedParameter")
            or v.var.variability in ("fixed", "tunable")):
        return 2
    return 1


def generate_model_c(model: FlatModel, table: VariableTable, guid: str = GUID_PLACEHOLDER) -> str:
    g = _Gen(model, table)
    scope = _Scope(table, model)
    out: list[str] = [
        f"/* Generated by the GridSync exporter from the Modelica class {_comment(model.name)}. */",
        "/* Do not edit: re-export the model instead. */",
        "#include <math.h>",
        '#include "gridsync_runtime.h"',
        "",
    ]
    # functions: prototypes first (they may call each other)
    bodies: list[str] = []
    dg = Differentiator(g)
    derivative_functions: dict[str, tuple[str, str]] = {}
    for f in model.functions:
        proto, body = g.function(f)
        out.append(proto)
        bodies += body
        if any(t == "Real" for _, t in f.outputs):
            dproto, dbody = dg.function(f, lambda fn: _Scope(table, model, fn))
            # one element each, left out below if no derivative code calls it
            name = f"fnd_{c_ident(f.name)}"
            derivative_functions[name] = (dproto, "\n".join(dbody))
            out.append(dproto)
            bodies.append(derivative_functions[name][1])
    if model.functions:
        out.append("")
    out += bodies

    # value tables
    for type_, prefix in (("Real", "real"), ("Integer", "int"), ("Boolean", "bool")):
        vs = table.of_type(type_)
        out += _table("char *const", f"{prefix}_names", [c_string(v.name) for v in vs])
        out += _table("unsigned char", f"{prefix}_kind", [str(v.kind) for v in vs])
        if type_ != "Boolean":
            def lim(v, attr):
                val = getattr(v.var, attr)
                if v.var.causality not in ("parameter", "calculatedParameter"):
                    val = None
                return val
            out += _table("unsigned char", f"{prefix}_has_min", ["0" if lim(v, "min") is None else "1" for v in vs])
            out += _table("unsigned char", f"{prefix}_has_max", ["0" if lim(v, "max") is None else "1" for v in vs])
            out += _table("double", f"{prefix}_min", [c_number(float(lim(v, "min") or 0.0)) for v in vs])
            out += _table("double", f"{prefix}_max", [c_number(float(lim(v, "max") or 0.0)) for v in vs])
    out += _table("unsigned char", "real_discrete", ["1" if v.discrete else "0" for v in table.reals])
    states = [v for v in table.reals if v.var.is_state]
    for v in table.variables:
        if v.var.is_state and v.var.type != "Real":
            raise ModelError(f"model {model.name}: state {v.name!r} must be Real")
    out += _table("int", "state_vr", [str(v.vr) for v in states])
    out += _table("int", "der_vr", [str(table.by_name[f"der({v.name})"].vr) for v in states])
    # continuous Real inputs: the ones fmi2SetRealInputDerivatives extrapolates
    inputs = [v for v in table.reals if v.var.causality == "input" and not v.discrete]
    out += _table("int", "input_vr", [str(v.vr) for v in inputs])
    out += _table("unsigned char", "real_output", ["1" if v.var.causality == "output" else "0"
                                                   for v in table.reals])
    for type_, prefix in (("Real", "real"), ("Integer", "int"), ("Boolean", "bool")):
        out += _table("unsigned char", f"{prefix}_varies", [str(_varies(v, table))
                                                            for v in table.of_type(type_)])
    out += ["",
            "const gs_model_info gs_info = {",
            f"    {c_string(model.name)},",
            f"    {c_string(guid)},",
            f"    {len(table.reals)}, {len(table.ints)}, {len(table.bools)},",
            f"    {len(states)}, state_vr, der_vr,",
            f"    {g.n_conds},",
            f"    {len(model.samples)},",
            f"    {table.by_name['maxInternalStep'].vr},",
            "    real_names, int_names, bool_names,",
            "    real_kind, int_kind, bool_kind,",
            "    real_discrete,",
            "    real_has_min, real_has_max, real_min, real_max,",
            "    int_has_min, int_has_max, int_min, int_max,",
            f"    {len(inputs)}, input_vr, real_output,",
            "    real_varies, int_varies, bool_varies,",
            "};",
            ""]

    deferred: list[list[str]] = []          # the parts of long functions, each its own function

    def fn(name: str, comment: str, lines: list[str] | list[list[str]], hoist: bool = False) -> None:
        """`hoist`: repeated math calls on variables the body never assigns are computed once
        at its top (see _hoist_calls)."""
        body = _hoist_calls if hoist else list
        parts = [p if isinstance(p, list) else [p] for p in lines]
        n_lines = sum(len(p) for p in parts)
        if n_lines > CHUNK_LINES:
            for k, chunk in enumerate(_chunks(parts)):
                out.append(f"void {name}_part{k}(gs_model *m);")
                deferred.append([f"GS_NOINLINE void {name}_part{k}(gs_model *m)", "{", *body(chunk),
                                 "}", ""])
        out.extend([f"/* {comment} */", f"void {name}(gs_model *m)", "{"])
        if n_lines > CHUNK_LINES:
            out.extend(f"    {name}_part{k}(m);" for k in range(_n_chunks(parts)))
        else:
            out.extend(body([line for p in parts for line in p]) or ["    (void)m;"])
        out.extend(["}", ""])

    starts = []
    for v in table.variables:
        start = v.var.start
        if start is None:
            start = {"Real": 0.0, "Integer": 0, "Boolean": False}[v.var.type]
        starts.append(f"    m->{ARRAYS[v.var.type]}[{v.vr}] = {c_number(start)};  /* {_comment(v.name)} */")
    fn("gs_model_start_values", "start values", starts)

    params = []
    for name in model.parameter_order:
        fv = scope.var(name)
        if fv.var.binding is None:
            raise ModelError(f"model {model.name}: {name!r} is in parameter_order but has no binding")
        params.append("    " + g.assign(f"m->{ARRAYS[fv.var.type]}[{fv.vr}]", fv.var.type,
                                        g.expr(fv.var.binding, scope)) + f"  /* {_comment(name)} */")
    for k, smp in enumerate(model.samples):
        if smp.index != k:
            raise ModelError(f"model {model.name}: FlatModel.samples[{k}] has index {smp.index}")
        params.append(f"    m->sample_t0[{k}] = {g.expr(smp.start, scope)};")
        params.append(f"    m->sample_dt[{k}] = {g.expr(smp.interval, scope)};")
    fn("gs_model_parameters", "calculated parameters in dependency order; sample() arguments", params)

    eqs = []
    for b in model.equations:
        eqs += g.block_parts(b, scope, "    ")
    fn("gs_model_equations", "the sorted continuous-time equations", eqs)
    eq_lines = [line for part in eqs for line in (part if isinstance(part, list) else [part])]
    reads_events = any(token in line for line in eq_lines for token in EVENT_STATE)
    out += ["/* 1 if the equations read pre(), sample() or initial(): the runtime then evaluates",
            " * them again after every event, else only when an input of theirs changed */",
            f"const int gs_equations_read_events = {int(reads_events)};",
            "/* 1 if they read time: else the runtime does not evaluate them again at a new time",
            " * with the same states and inputs */",
            f"const int gs_equations_read_time = {int(any(TIME in line for line in eq_lines))};", ""]

    deqs = []
    for b in model.equations:
        deqs += dg.block_parts(b, scope, "    ")
    fn("gs_model_output_derivatives", "d/dt of the sorted equations into m->dr (states and inputs "
       "seeded by the runtime)", deqs, hoist=True)

    inits = []
    for b in model.initial_equations:
        inits += g.block(b, scope, "    ")
    fn("gs_model_initial", "initial equations", inits)

    asserts = []
    for a in model.asserts:
        asserts += g.stmt(a, scope, "    ")
    fn("gs_model_asserts", "asserts", asserts)

    conds = []
    whens = []
    for w, clause in enumerate(model.when_clauses):
        if not clause.branches:
            raise ModelError(f"model {model.name}: when-clause {w + 1} has no branch")
        whens.append(f"    /* when-clause {w + 1}{': ' + _comment(clause.source) if clause.source else ''} */")
        for b, (cond, body) in enumerate(clause.branches):
            c = g.cond_index[(w, b)]
            conds.append(f"    m->cond[{c}] = ({g.expr(cond, scope)}) != 0;")
            head = "if" if b == 0 else "} else if"
            whens.append(f"    {head} (m->cond[{c}] && !m->pre_cond[{c}]) {{")
            whens += g.stmts(body, scope, "        ")
        whens.append("    }")
    if len(whens) > CHUNK_LINES:
        whens = _guarded_when_parts(g, scope, model)
    fn("gs_model_conditions", "conditions of the when-branches", conds)
    out += ["/* 1 if no when-condition and no discrete variable depends on a continuous input: the",
            " * runtime then skips the event check after fmi2SetReal of those alone */",
            f"const int gs_inputs_fire_nothing = {int(_inputs_fire_nothing(conds, table))};", ""]
    fn("gs_model_when", "when-branches whose condition became true (first one per clause)", whens)
    if model.zero_crossings or model.pre_continuous:
        out += _relations(g, scope, model)
    out = _without_unused(out, deferred, derivative_functions)
    if not deferred:
        return "\n".join(out)
    return "\n".join(_two_units(out, deferred, shared=bool(model.functions)))


def _without_unused(out: list[str], deferred: list[list[str]],
                    derivative_functions: dict[str, tuple[str, str]]) -> list[str]:
    """`out` without the derivative functions nothing calls (a function used only in
    when-branches or by its first output where that is not Real): an unused static function
    is a compiler warning."""
    if not derivative_functions:
        return out
    own = {body for _, body in derivative_functions.values()}
    text = "\n".join(line for line in out if line not in own) + \
        "\n".join(line for part in deferred for line in part)
    used: set[str] = set()
    todo = [n for n in derivative_functions if n + "(" in text.replace(derivative_functions[n][0], "")]
    while todo:
        n = todo.pop()
        if n in used:
            continue
        used.add(n)
        body = derivative_functions[n][1]
        todo += [k for k in derivative_functions if k not in used and k + "(" in body.replace(
            derivative_functions[k][0], "") and k != n]
    dropped = {x for n, pair in derivative_functions.items() if n not in used for x in pair}
    return [line for line in out if line not in dropped]


def _guarded_when_parts(g: "_Gen", scope: _Scope, model: FlatModel) -> list[list[str]]:
    """The when-branches as self-contained parts, for a body too long for one function (the
    sampled tree sweep of a large EMT network): each part tests its branch's guard again, the
    conditions do not change while the bodies run (they are set before, in
    gs_model_conditions); an elsewhen branch also needs every earlier branch not to fire."""
    parts: list[list[str]] = []
    for w, clause in enumerate(model.when_clauses):
        fired: list[str] = []
        for b, (_cond, body) in enumerate(clause.branches):
            c = g.cond_index[(w, b)]
            guard = " && ".join([f"!{f}" for f in fired] + [f"(m->cond[{c}] && !m->pre_cond[{c}])"])
            fired.append(f"(m->cond[{c}] && !m->pre_cond[{c}])")
            chunk: list[str] = []
            for st in body:
                lines = g.stmt(st, scope, "        ")
                if chunk and len(chunk) + len(lines) > CHUNK_LINES - 2:
                    parts.append([f"    if ({guard}) {{", *chunk, "    }"])
                    chunk = []
                chunk += lines
            if chunk:
                parts.append([f"    if ({guard}) {{", *chunk, "    }"])
    return parts


def _relations(g: "_Gen", scope: _Scope, model: FlatModel) -> list[str]:
    """The zero-crossing relations for the runtime's state-event search."""
    lines = [f"const int gs_n_relations = {len(model.zero_crossings)};", "",
             "/* relations located as state events */",
             "void gs_model_relations(gs_model *m, int *rel)", "{"]
    lines += [f"    rel[{k}] = ({g.expr(r, scope)}) != 0;" for k, r in enumerate(model.zero_crossings)]
    lines += ["    (void)m;", "    (void)rel;", "}", ""]
    return lines
