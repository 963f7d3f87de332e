"""The flat, causal model that the Modelica front end hands to the C back end.

The front end (`harness.export.frontend`) turns a Modelica class into a `FlatModel`:
arrays and `for` loops expanded to scalars, package constants inlined, structural
parameters evaluated, `edge`/`change` lowered to `pre`, equations sorted into
explicit assignments. The back end (`harness.export.backend`) turns a `FlatModel`
into C sources, `modelDescription.xml` and a zipped FMU. Neither side looks at the
other's internals; this module is the whole contract.

Names are flat scalar Modelica names: ``pll.x``, ``i_re[2]``; the derivative of
state ``x`` is the variable ``der(x)``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Union

# ----------------------------------------------------------------------------
# Expressions
# ----------------------------------------------------------------------------

BINARY_OPS = ("+", "-", "*", "/", "^", "<", "<=", ">", ">=", "==", "<>", "and", "or")
UNARY_OPS = ("-", "not")
#: built-ins the back end maps to C; ``div``, ``mod``, ``rem``, ``sign``, ``min`` and
#: ``max`` follow the Modelica specification (``mod(x, y) = x - floor(x/y)*y``,
#: ``rem(x, y) = x - div(x, y)*y``, ``div`` truncates towards zero).
BUILTINS = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
            "sqrt", "exp", "log", "log10", "abs", "sign", "min", "max", "floor", "ceil",
            "integer", "mod", "rem", "div")


@dataclass(frozen=True)
class Const:
    value: float | int | bool


@dataclass(frozen=True)
class Ref:
    """A model variable, or inside a function a local/argument name."""
    name: str


@dataclass(frozen=True)
class Time:
    """The independent variable ``time``."""


@dataclass(frozen=True)
class Pre:
    """``pre(v)``: the left limit of discrete (or Boolean condition) variable ``v``."""
    name: str


@dataclass(frozen=True)
class Unary:
    op: str
    arg: "Expr"


@dataclass(frozen=True)
class Binary:
    op: str
    left: "Expr"
    right: "Expr"


@dataclass(frozen=True)
class Call:
    """A built-in from `BUILTINS` or a `Function` of the model, positional arguments."""
    func: str
    args: tuple["Expr", ...]


@dataclass(frozen=True)
class IfExpr:
    cond: "Expr"
    then: "Expr"
    else_: "Expr"


@dataclass(frozen=True)
class Sample:
    """``sample(start, interval)``: true only during the event at ``start + n*interval``.

    ``start`` and ``interval`` are parameter expressions (evaluated after
    initialization of parameters); the runtime splits internal steps at the instants.
    """
    index: int          # position in FlatModel.samples
    start: "Expr"
    interval: "Expr"


@dataclass(frozen=True)
class Initial:
    """``initial()``: true during initialization only."""


@dataclass(frozen=True)
class IndexedRef:
    """Inside functions only: ``a[i]`` of a local array with a runtime index."""
    name: str
    index: "Expr"        # 1-based, as in Modelica


Expr = Union[Const, Ref, Time, Pre, Unary, Binary, Call, IfExpr, Sample, Initial, IndexedRef]

# ----------------------------------------------------------------------------
# Statements (algorithm sections, when bodies, functions)
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Assign:
    target: str                  # a variable name (or IndexedRef target inside functions)
    value: Expr
    index: Expr | None = None    # functions only: target[index] := value


@dataclass(frozen=True)
class Reinit:
    state: str
    value: Expr


@dataclass(frozen=True)
class Assert:
    cond: Expr
    message: str                 # already contains "file:line: " where the source has one


@dataclass(frozen=True)
class If:
    branches: tuple[tuple[Expr, tuple["Stmt", ...]], ...]   # if / elseif
    else_: tuple["Stmt", ...] = ()


@dataclass(frozen=True)
class For:
    """Functions only (model algorithms have their loops expanded)."""
    var: str
    start: Expr
    stop: Expr
    step: Expr
    body: tuple["Stmt", ...]


@dataclass(frozen=True)
class While:
    cond: Expr
    body: tuple["Stmt", ...]


@dataclass(frozen=True)
class MultiAssign:
    """``(a, , c) := f(x, y)``: the outputs of a user function, in order, to the targets
    (None: that output is not used). The arguments are read before any target is set."""
    targets: tuple[str | None, ...]
    func: str
    args: tuple[Expr, ...]


Stmt = Union[Assign, MultiAssign, Reinit, Assert, If, For, While]

# ----------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------

Causality = Literal["parameter", "calculatedParameter", "input", "output", "local"]
Variability = Literal["constant", "fixed", "tunable", "discrete", "continuous"]
VarType = Literal["Real", "Integer", "Boolean"]


@dataclass
class Variable:
    name: str
    type: VarType
    causality: Causality
    variability: Variability
    #: start value (numbers only; parameters' start is their evaluated default)
    start: float | int | bool | None = None
    unit: str = ""
    description: str = ""
    is_state: bool = False          # a continuous state x (then "der(x)" is also a Variable)
    derivative_of: str | None = None  # set on "der(x)" variables
    #: for calculatedParameter: the binding, evaluated after the parameters it reads
    binding: Expr | None = None
    #: parameters: minimum/maximum for the runtime's range check (None = unchecked)
    min: float | None = None
    max: float | None = None


@dataclass
class AlgorithmBlock:
    """One algorithm section placed in the sorted equations: assigns ``outputs``."""
    statements: tuple[Stmt, ...]
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]


@dataclass
class Equation:
    """``target := value`` after causalization; ``target`` may be ``der(x)``."""
    target: str
    value: Expr
    source: str = ""                # "file:line" of the Modelica equation


Block = Union[Equation, AlgorithmBlock]


@dataclass
class WhenClause:
    """``when cond then body elsewhen cond2 then body2 ... end when``.

    A branch fires at the instant its condition becomes true (``cond and not pre(cond)``;
    a `Sample` condition fires at its instants). Only the first firing branch runs.
    Bodies assign discrete variables and may ``reinit`` states.
    """
    branches: tuple[tuple[Expr, tuple[Stmt, ...]], ...]
    source: str = ""


@dataclass
class Function:
    """A user function: scalar (or fixed-size array) inputs/outputs, one algorithm."""
    name: str                         # C-safe flat name, e.g. "GridSync_wrapAngle"
    inputs: tuple[tuple[str, VarType], ...]
    outputs: tuple[tuple[str, VarType], ...]   # first output is the call's value
    locals: tuple[tuple[str, VarType, int], ...]  # (name, type, array size; 0 = scalar)
    body: tuple[Stmt, ...]


@dataclass
class FlatModel:
    name: str                         # Modelica class name, e.g. "GridSync.VSC"
    description: str
    #: every scalar variable, in the order value references are given (per type)
    variables: list[Variable]
    #: calculatedParameter names in evaluation order (bindings on Variable.binding)
    parameter_order: list[str]
    #: sorted continuous-time part: evaluate in order to get algebraics, outputs, der(x)
    equations: list[Block]
    when_clauses: list[WhenClause]
    samples: list[Sample]
    #: initial equations sorted as assignments to states / discrete variables;
    #: states without one start at their start value
    initial_equations: list[Block]
    #: asserts checked after every evaluation of the equations
    asserts: list[Assert]
    functions: list[Function]
    #: output name -> input names it depends on directly (exact, from the expression graph);
    #: None: it may depend on every input (FMI 2.0 default: no `dependencies` attribute)
    output_dependencies: dict[str, list[str] | None]
    #: default of the FMU's maximum internal RK4 step (model annotation)
    max_step: float = 1e-4
    default_experiment: dict[str, float] = field(default_factory=dict)  # startTime, stopTime, stepSize
    #: relations (``Binary`` with <, <=, >, >=) whose changes the runtime locates inside
    #: the internal step as state events (see `harness.export.frontend.state_events`)
    zero_crossings: list[Expr] = field(default_factory=list)
    #: continuous variables read with pre() in when-clauses (their left limit at the event)
    pre_continuous: list[str] = field(default_factory=list)

    def variable(self, name: str) -> Variable:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)
