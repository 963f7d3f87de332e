"""The scenario TOML schema: pydantic models, unknown keys forbidden.

Units are in the key names where a value could be given in more than one unit (`r_pu`, `r_ohm`,
`length_km`, `rating_mva`); times are in s, voltages and currents without a suffix in p.u.
`scenarios/README.md` documents every key.
"""
from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model, model_validator

Scalar = Union[bool, int, float]          # bool first: TOML booleans stay booleans
ParameterValue = Union[bool, int, float]

#: `sync_method` names accepted besides the integers of the reference VSC (DESIGN section 3)
SYNC_METHODS = {"srf": 0, "freeze": 1, "vspll": 2, "aci": 3, "pll-frequency": 4, "ffc": 5}

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, populate_by_name=True)


class Meta(_Table):
    name: str | None = None
    description: str = ""


class SystemBase(_Table):
    s_base_mva: Positive
    f_nom: Positive = 50.0


class Fault(_Table):
    start: NonNegative
    clear: NonNegative
    residual: NonNegative                        # p.u. magnitude of E during the fault
    phase_jump_deg: float = 0.0
    r_pu: float | None = None                    # grid impedance during the fault (grid's base)
    x_pu: float | None = None

    @model_validator(mode="after")
    def _order(self) -> "Fault":
        if self.clear <= self.start:
            raise ValueError(f"clear ({self.clear} s) must be after start ({self.start} s)")
        if (self.r_pu is None) != (self.x_pu is None):
            raise ValueError("give both r_pu and x_pu for the fault impedance, or neither")
        return self


class Grid(_Table):
    fmu: str | None = None                       # default: the reference fmus/Grid.fmu
    node: str = "GCP"                            # name of the grid-connection point
    voltage: Positive = 1.0                      # p.u., pre-fault magnitude of E
    r_pu: float
    x_pu: float
    s_mva: Positive | None = None                # base of r_pu/x_pu (default: system base)
    freq_offset_hz: float = 0.0
    fault: Fault | None = None
    parameters: dict[str, ParameterValue] = {}


class Node(_Table):
    name: str
    kv: Positive | None = None                   # base voltage of ohmic branches at this node


class Impedance(_Table):
    """One of: p.u. (`r_pu`, `x_pu`, optional own base `s_mva`); ohm (`r_ohm`, `x_ohm`);
    line (`length_km`, `r_ohm_per_km`, `x_ohm_per_km`). Ohmic forms need a `kv` base."""
    r_pu: float | None = None
    x_pu: float | None = None
    s_mva: Positive | None = None
    r_ohm: float | None = None
    x_ohm: float | None = None
    length_km: NonNegative | None = None
    r_ohm_per_km: float | None = None
    x_ohm_per_km: float | None = None
    kv: Positive | None = None

    @model_validator(mode="after")
    def _one_form(self) -> "Impedance":
        forms = {
            "p.u. (r_pu, x_pu)": (self.r_pu, self.x_pu),
            "ohm (r_ohm, x_ohm)": (self.r_ohm, self.x_ohm),
            "line (length_km, r_ohm_per_km, x_ohm_per_km)":
                (self.length_km, self.r_ohm_per_km, self.x_ohm_per_km),
        }
        given = [name for name, keys in forms.items() if any(k is not None for k in keys)]
        if len(given) != 1:
            raise ValueError("give the impedance in exactly one form: p.u. (r_pu, x_pu), "
                             "ohm (r_ohm, x_ohm) or line (length_km, r_ohm_per_km, x_ohm_per_km)"
                             + (f"; found {' and '.join(given)}" if given else ""))
        missing = [name for name, keys in forms.items()
                   if name in given and any(k is None for k in keys)]
        if missing:
            raise ValueError(f"incomplete impedance: {missing[0]} needs all of its keys")
        if given[0].startswith("p.u.") and self.kv is not None:
            raise ValueError("kv is for ohmic impedances; a p.u. impedance takes s_mva")
        if not given[0].startswith("p.u.") and self.s_mva is not None:
            raise ValueError("s_mva is for p.u. impedances; an ohmic impedance takes kv")
        return self


class Branch(Impedance):
    from_: str = Field(alias="from")
    to: str


class Transformer(_Table):
    r_pu: float
    x_pu: float
    s_mva: Positive | None = None                # own base (default: the converter's rating)


class CurrentDQ(_Table):
    d: float
    q: float


class Units(_Table):
    """SI signals of a vendor FMU: p.u. = SI / base."""
    v_base: Positive                             # V: the FMU's voltage signal at 1 p.u.
    i_base: Positive | None = None               # A: its current signal at 1 p.u.
    s_base: Positive | None = None               # VA: i_base from v_base (default: system base)
    phasor: Literal["peak", "rms"] = "peak"      # amplitude-invariant (S = 3/2 V I) or rms (S = 3 V I)

    @model_validator(mode="after")
    def _current_base(self) -> "Units":
        if self.i_base is not None and self.s_base is not None:
            raise ValueError("give i_base (A) or s_base (VA), not both")
        return self

    def current_base(self, system_s_base_va: float) -> float:
        """A at 1 p.u.: `i_base`, or S / (3/2 V) for peak and S / (3 V) for rms phasors."""
        if self.i_base is not None:
            return self.i_base
        s = self.s_base if self.s_base is not None else system_s_base_va
        return s / ((1.5 if self.phasor == "peak" else 3.0) * self.v_base)


class Converter(_Table):
    name: str
    node: str
    fmu: str | None = None                       # default: the reference fmus/VSC.fmu
    rating_mva: Positive | None = None
    rating_mw: Positive | None = None            # taken as MVA (unity power factor rating)
    transformer: Transformer
    i_normal: CurrentDQ                          # p.u. on the converter rating
    i_fault: CurrentDQ                           # p.u. on the converter rating
    i_max: Positive | None = None                # p.u. on the converter rating
    kp: float | None = None                      # PLL gains (rad/s per p.u.); default 150, 2500
    ki: float | None = None
    sync_method: int | Literal["srf", "freeze", "vspll", "aci", "pll-frequency", "ffc"] | None = None
    parameters: dict[str, ParameterValue] = {}
    ports: dict[str, str] = {}                   # contract name -> FMU name (ports, parameters)
    units: Units | None = None

    @model_validator(mode="after")
    def _rating(self) -> "Converter":
        if (self.rating_mva is None) == (self.rating_mw is None):
            raise ValueError("give exactly one of rating_mva or rating_mw")
        if isinstance(self.sync_method, int) and not 0 <= self.sync_method <= 5:
            raise ValueError(f"sync_method must be 0..5 or one of {', '.join(SYNC_METHODS)}; "
                             f"got {self.sync_method}")
        return self

    @property
    def rating(self) -> float:
        return self.rating_mva if self.rating_mva is not None else self.rating_mw


def _converter_keys_without_place():
    """The keys of `[[converters]]` except `name` and `node` (a feeder names and places them),
    checked by `Converter`'s own rules; new converter keys reach feeders without an edit here."""
    fields = {k: (f.annotation, f) for k, f in Converter.model_fields.items()
              if k not in ("name", "node")}

    def _as_converter(self):
        try:
            Converter.model_validate({"name": "-", "node": "-",
                                      **self.model_dump(by_alias=True, exclude_unset=True)})
        except ValidationError as exc:
            raise ValueError("; ".join(e["msg"].replace("Value error, ", "")
                                       for e in exc.errors())) from None
        return self

    return create_model("FeederConverter", __base__=_Table,
                        __validators__={"_as_converter": model_validator(mode="after")(_as_converter)},
                        **fields)


FeederConverter = _converter_keys_without_place()


class Feeder(_Table):
    """`count` buses in a chain from bus `from`, each with one converter, both named
    `<name>_<k>`; the first `first_km` from `from`, the others `spacing_km` apart."""
    name: str
    from_: str = Field(alias="from")
    count: Annotated[int, Field(gt=0)]
    first_km: NonNegative
    spacing_km: NonNegative
    r_ohm_per_km: float
    x_ohm_per_km: float
    kv: Positive | None = None                   # default: the voltage level of bus `from`
    converter: FeederConverter                   # type: ignore[valid-type]


class Network(_Table):
    fmu: str | None = None                       # default: fmus/CollectorNetwork_N{N}.fmu or export
    parameters: dict[str, ParameterValue] = {}


class ComponentSpec(_Table):
    name: str
    fmu: str
    parameters: dict[str, ParameterValue] = {}
    ports: dict[str, str] = {}
    #: [parameter, residual output]: vary the parameter until the output vanishes
    steady_state: Annotated[list[str], Field(min_length=2, max_length=2)] | None = None


class ConnectionSpec(_Table):
    from_: str = Field(alias="from")
    to: str
    gain: float = 1.0
    offset: float = 0.0


class EventSpec(_Table):
    time: NonNegative
    target: str
    value: Scalar


class Output(_Table):
    interval: Positive | None = None
    #: recorded `instance.variable`s; `*` and `?` match as in file names (`"*.f_pll"`)
    variables: list[str] = []
    figures: Literal["worst", "all", "none"] = "worst"


class Simulation(_Table):
    start: float = 0.0
    stop: float
    step: Positive = 50e-6
    coupling: Literal["gauss-seidel", "jacobi"] = "gauss-seidel"
    algebraic_loops: Literal["iterate", "delay"] = "iterate"
    input_extrapolation: Literal["linear", "hold"] = "linear"
    loop_tolerance: Positive = 1e-10
    loop_max_iterations: Annotated[int, Field(gt=0)] = 50
    initialization: Literal["steady-state", "settle", "none"] = "steady-state"
    settle_time: NonNegative = 0.0
    output: Output = Output()

    @model_validator(mode="after")
    def _span(self) -> "Simulation":
        if self.stop <= self.start:
            raise ValueError(f"stop ({self.stop} s) must be after start ({self.start} s)")
        if self.initialization == "settle" and self.settle_time <= 0:
            raise ValueError("initialization = 'settle' needs settle_time > 0 (s run before start)")
        if self.step > self.stop - self.start:
            raise ValueError(f"step ({self.step} s) is longer than the run ({self.stop - self.start} s)")
        return self


class Sweep(_Table):
    parameter: str                               # dotted key path, e.g. "converters.vsc1.sync_method"
    values: list[Union[bool, int, float, str]] = Field(min_length=1)
    labels: list[str] | None = None

    @model_validator(mode="after")
    def _labels(self) -> "Sweep":
        if self.labels is not None and len(self.labels) != len(self.values):
            raise ValueError(f"{len(self.labels)} labels for {len(self.values)} values")
        return self


class Scenario(_Table):
    scenario: Meta = Meta()
    system: SystemBase | None = None
    grid: Grid | None = None
    nodes: list[Node] = []
    branches: list[Branch] = []
    feeders: list[Feeder] = []
    network: Network = Network()
    converters: list[Converter] = []
    components: list[ComponentSpec] = []
    connections: list[ConnectionSpec] = []
    events: list[EventSpec] = []
    simulation: Simulation
    sweep: Sweep | None = None

    @model_validator(mode="after")
    def _sections(self) -> "Scenario":
        power = (self.grid is not None or bool(self.converters) or bool(self.branches)
                 or bool(self.feeders))
        if power:
            missing = [k for k, v in (("system", self.system), ("grid", self.grid)) if v is None]
            if not self.converters and not self.feeders:
                missing.append("converters")
            if missing:
                raise ValueError("a power-system scenario needs [system], [grid] and "
                                 f"[[converters]]; missing: {', '.join(missing)}")
        elif not self.components:
            raise ValueError("nothing to simulate: give [grid] and [[converters]], "
                             "or generic [[components]]")
        names = ([c.name for c in self.converters] + [c.name for c in self.components]
                 + [f"{f.name}_{k}" for f in self.feeders for k in range(1, f.count + 1)])
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"instance names must be unique; repeated: {', '.join(dup)}")
        return self
