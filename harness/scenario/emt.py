"""The power system compiled to the EMT domain's FMUs (`[simulation] domain = "emt"`).

The same instances as the phasor system (`grid`, `network`, one per converter, same names), the
EMT FMUs of the contract (`fmus/README.md`, EMT contract) and their three-phase connections:

    converter k: i_a, i_b, i_c -> network.i_a[k], ...;  network.u_a[k], ... -> converter k
    network.i0_a, ... -> grid.i_a, ...;                grid.u_a, ... -> network.u0_a, ...

The phasor parameters keep their names; the EMT ones are the fault (type, resistance), the shunt
susceptances (the lines' charging, half at each end; the FMU's own small default wherever the
scenario gives none, so that every node keeps its capacitor) and the initial state: the phasor
steady state of the charged network before the fault (`harness.powersystem.charged`), every
capacitor voltage and inductor current as a phasor, so that the run is in steady state from
t = 0. The converters' `delta0` is that state's PLL angle; the master's steady-state solve of
`(delta0, u_q)` then starts at its root and confirms it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.errors import UserError
from harness.master.system import Connection
from harness.powersystem import PowerSystem
from harness.powersystem.charged import ChargedState, charged_state
from harness.powersystem.operating import NoEquilibrium
from harness.scenario import reference as ref
from harness.scenario.schema import FAULT_TYPES

#: s between recorded rows unless `[simulation.output] interval` says: 200 rows per 50 Hz cycle,
#: enough for the one-cycle phasors and the zoomed waveforms, where every 5 us step would make a
#: 1.2 s run of one converter 240,000 rows (about 70 MB of CSV)
EMT_INTERVAL = 1e-4
#: a plant's default recording in EMT (as `PLANT_SIGNALS` of the phasor plant, plus the GCP's
#: three phases)
EMT_GCP_SIGNALS = ("grid.u_a", "grid.u_b", "grid.u_c")


@dataclass(frozen=True)
class EmtShunts:
    """p.u. shunt susceptances the EMT FMUs run with; the shunt admittances and the source
    impedance at f_nom as the models have them: a bus's or terminal's capacitor in series with
    its damping resistance Rd (`j b / (1 + j b Rd)`), the source R + j X with its damping
    branch R_p - j X_p across the inductance (`Zg = R + j X || (R_p - j X_p)`; the front end
    chooses R and X so that this is the scenario's impedance, `source_elements`)."""
    b_gcp: float
    bb: tuple[float, ...]
    bt: tuple[float, ...]
    zg: complex
    yb: tuple[complex, ...]
    yt: tuple[complex, ...]
    damper: complex | None = None


def damped_source(r: float, x: float, damper: complex | None) -> complex:
    """The EMT Grid's source branch at f_nom: R + j X || (R_p - j X_p)."""
    if damper is None or x == 0:
        return complex(r, x)
    return r + 1j * x * damper / (damper + 1j * x)


def source_elements(zg: complex, damper: complex | None, key: str = "grid") -> complex:
    """R + j X of the EMT Grid's source branch R + (j X || Z_d), Z_d = R_p - j X_p the damping
    branch, whose impedance at f_nom is the scenario's `zg`: the damper would otherwise add its
    share at 50 Hz (X^2 R_p/(R_p^2 + X_p^2) of resistance: 3e-5 p.u. at Case A's X = 0.3 with
    the defaults R_p = 30, X_p = 300; 0.003 p.u., 3 % of its FFC offset term, with R_p alone).

    With g = Re(1/Z_d): R_g - R = A must make 1/(A + j X_g) - 1/Z_d purely imaginary,
    A/(A^2 + X_g^2) = g, the smaller root A = (1 - sqrt(1 - 4 g^2 X_g^2))/(2 g) (real for
    g <= 1/(2 X_g)); then 1/(j X) = 1/(A + j X_g) - 1/Z_d.
    """
    if damper is None or zg.imag == 0:
        return zg
    r_g, x_g = zg.real, zg.imag
    g = (1 / damper).real
    disc = 1 - 4 * g * g * x_g * x_g
    what = f"R_p = {damper.real:g}, X_p = {-damper.imag:g} p.u."
    if disc < 0:
        raise UserError(f"{key}: the EMT Grid's damping branch ({what}) cannot give the source "
                        f"reactance {x_g:g} p.u. at f_nom (it needs R_p/(R_p^2 + X_p^2) <= "
                        f"1/(2 X) = {1 / (2 * abs(x_g)):g}); raise [grid] parameters.X_p or R_p")
    a = 2 * g * x_g * x_g / (1 + disc ** 0.5)
    if r_g - a < 0:
        raise UserError(f"{key}: the source resistance {r_g:g} p.u. is below the {a:g} p.u. that "
                        f"the EMT Grid's damping branch ({what}) adds at f_nom; raise [grid] "
                        f"parameters.X_p or R_p, or the resistance")
    x = -1 / (1 / complex(a, x_g) - 1 / damper).imag
    return complex(r_g - a, x)


def fmu_start_values(path: Path) -> dict[str, object]:
    """Start values of an FMU's variables, by name (the models' defaults)."""
    from harness.fmu.archive import check_fmu

    md = check_fmu(path)
    return {v.name: float(v.start) if v.type == "Real" and v.start is not None else v.start
            for v in md.modelVariables}


def shunts(power: PowerSystem, grid_defaults: dict, network_defaults: dict,
           grid_extra: dict | None = None, network_extra: dict | None = None) -> EmtShunts:
    """The scenario's charging where it gives some, else the FMUs' default capacitors; the
    damping resistances of the models (`*_extra`: `[grid]`, `[network] parameters`)."""
    E, N = ref.EMT_GRID, ref.EMT_NETWORK
    grid_extra, network_extra = grid_extra or {}, network_extra or {}

    def default(values: dict, name: str) -> float:
        v = values.get(name)
        if v is None:
            raise UserError(f"the EMT FMU has no default for {name!r}: the front end needs every "
                            "shunt susceptance (fmus/README.md, EMT contract)")
        return float(v)

    given = power.shunt_bus or (0.0,) * power.m
    b_gcp = power.shunt_gcp if power.shunt_gcp > 0 else default(grid_defaults, E["b_gcp"])
    bb = tuple(b if b > 0 else default(network_defaults, f"{N['bb']}[{m}]")
               for m, b in enumerate(given, start=1))
    bt = tuple(default(network_defaults, f"{N['bt']}[{k}]") for k in range(1, power.n + 1))

    def damped(b: float, name: str) -> complex:
        rd = network_extra.get(name, network_defaults.get(name)) or 0.0
        return 1j * b / (1 + 1j * b * float(rd))

    yb = tuple(damped(b, f"{N['rdb']}[{m}]") for m, b in enumerate(bb, start=1))
    yt = tuple(damped(b, f"{N['rdt']}[{k}]") for k, b in enumerate(bt, start=1))
    r_p = grid_extra.get(E["r_p"], grid_defaults.get(E["r_p"]))
    x_p = grid_extra.get(E["x_p"], grid_defaults.get(E["x_p"])) or 0.0
    damper = None if r_p is None else complex(float(r_p), -float(x_p))
    # the source elements are chosen for the scenario's impedance (source_elements), unless
    # the scenario sets them itself
    zg = power.grid.zg
    given = complex(grid_extra.get(ref.GRID["r_pu"], zg.real), grid_extra.get(ref.GRID["x_pu"], zg.imag))
    if given != zg:
        zg = damped_source(given.real, given.imag, damper)
    return EmtShunts(b_gcp, bb, bt, complex(zg), yb, yt, damper)


def step_problem(step: float, defaults: dict[str, dict]) -> str | None:
    """Why the communication step does not fit the models' own steps (`h` of the trapezoidal
    rule, `Ts` of the converter's sampled controller), or None: each is stepped exactly, so the
    communication step must be a whole multiple of it."""
    for name, values in defaults.items():
        for key in ("h", "Ts"):
            h = values.get(key)
            if isinstance(h, float) and h > 0:
                ratio = step / h
                if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                    return (f"{step:g} s is not a whole multiple of the {name} model's {key} = "
                            f"{h:g} s (each communication step is a whole number of its steps); "
                            f"use {h:g} s or a multiple of it, or set the model's {key}")
    return None


def initial_state(power: PowerSystem, sh: EmtShunts) -> ChargedState:
    """The pre-fault steady state of the charged network (a `UserError` when there is none)."""
    try:
        return charged_state(power, sh.yt, sh.yb, 1j * sh.b_gcp, "normal", zg=sh.zg)
    except NoEquilibrium as exc:
        raise UserError(f"EMT initial state: {exc}") from None


def _phasor(params: dict, name: str, value: complex, index: int | None = None) -> None:
    at = "" if index is None else f"[{index}]"
    params[f"{name}_re{at}"] = float(np.real(value))
    params[f"{name}_im{at}"] = float(np.imag(value))


def grid_parameters(power: PowerSystem, sh: EmtShunts, state: ChargedState) -> dict:
    """The EMT Grid's parameters beyond the phasor Grid's."""
    E = ref.EMT_GRID
    fault = power.grid.fault
    params: dict = {E["f_nom"]: power.f_nom, E["b_gcp"]: sh.b_gcp,
                    E["fault_type"]: FAULT_TYPES[fault.kind] if fault is not None else 0}
    if fault is not None and fault.kind != "abc":
        params[E["r_fault"]] = fault.r_fault
    G = ref.GRID
    z = source_elements(power.grid.zg, sh.damper, "grid")
    params.update({G["r_pu"]: z.real, G["x_pu"]: z.imag})
    if fault is not None and fault.zg_fault is not None:
        z = source_elements(fault.zg_fault, sh.damper, "grid.fault")
        params.update({G["r_fault"]: z.real, G["x_fault"]: z.imag})
    _phasor(params, "u_init", state.u_gcp)
    _phasor(params, "ig_init", state.i_grid)
    return params


def network_parameters(power: PowerSystem, sh: EmtShunts, state: ChargedState) -> dict:
    """The EMT CollectorNetwork's parameters beyond the phasor network's."""
    N = ref.EMT_NETWORK
    params: dict = {N["f_nom"]: power.f_nom}
    _phasor(params, N["u0_init"], state.u_gcp)
    for m in range(1, power.m + 1):
        params[f"{N['bb']}[{m}]"] = sh.bb[m - 1]
        _phasor(params, N["ub_init"], state.u_bus[m - 1], m)
        _phasor(params, N["ib_init"], state.i_branch[m - 1], m)
    for k in range(1, power.n + 1):
        params[f"{N['bt']}[{k}]"] = sh.bt[k - 1]
        _phasor(params, N["u_init"], state.u_terminal[k - 1], k)
        _phasor(params, N["it_init"], state.i_transformer[k - 1], k)
    return params


def connections(names: tuple[str, ...]) -> list[Connection]:
    out = []
    for k, name in enumerate(names, start=1):
        for p in ref.PHASES:
            out.append(Connection(f"{name}.i_{p}", f"network.i_{p}[{k}]"))
            out.append(Connection(f"network.u_{p}[{k}]", f"{name}.u_{p}"))
    for p in ref.PHASES:
        out.append(Connection(f"network.i0_{p}", f"grid.i_{p}"))
        out.append(Connection(f"grid.u_{p}", f"network.u0_{p}"))
    return out
