"""The power-system front end: a validated scenario -> `PowerSystem` (p.u. data) + `System` (FMUs).

Per-unit conversion (DESIGN section 2), all onto the system base S_base:
- ohmic impedance at a voltage level V (kV): z = Z_ohm / (V^2 / S_base);
- a line: Z_ohm = length_km * (r + j x) ohm/km;
- p.u. on an own base S_own (transformers, grid): z = z_own * S_base / S_own;
- converter currents given on the converter rating S_r: i = i_own * S_r / S_base.

The bus tree of the scenario is mapped onto the CollectorNetwork(N) model, whose node k hosts
converter k: a bus with converters becomes the node of its first converter (further converters on
that bus hang from it through zero impedance); a bus without converters and one onward branch is
merged into that branch (series impedance); one whose onward branch leads to a leaf bus with a
single converter hosts that converter through branch + transformer impedance.
"""
from __future__ import annotations

import math
import re
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from harness.errors import UserError
from harness.master.system import Component, Connection, Event, Options, PortMap, System
from harness.powersystem import ConverterData, Fault, GridData, PowerSystem
from harness.scenario import reference as ref
from harness.scenario.load import LoadedScenario, _suggest, where
from harness.scenario.schema import SYNC_METHODS, Converter, Impedance, Scenario

RESERVED = ("grid", "network")


class TopologyError(UserError):
    """The buses, branches and converters do not form a radial tree the network model can take."""


@dataclass(frozen=True)
class Compiled:
    """What `cosim run` needs from a scenario."""
    system: System
    power: PowerSystem | None
    converters: tuple[str, ...] = ()             # converter instance names, network node order
    network_fmu: Path | None = None
    #: instance -> parameters set only where the FMU has them (f_nom, x0 of a vendor converter)
    optional: dict[str, frozenset[str]] = field(default_factory=dict)
    notes: tuple[str, ...] = field(default_factory=tuple)


# ---------------------------------------------------------------------------------------------
# per-unit conversion

def impedance_pu(z: Impedance, s_base_mva: float, kv: float | None, where: str) -> complex:
    if z.r_pu is not None:
        own = z.s_mva or s_base_mva
        return complex(z.r_pu, z.x_pu) * s_base_mva / own
    kv = z.kv or kv
    if kv is None:
        raise TopologyError(f"{where}: an ohmic impedance needs a voltage base: give kv on the "
                            "branch or on its nodes")
    z_base = kv ** 2 / s_base_mva                # ohm; kV^2 / MVA
    if z.r_ohm is not None:
        return complex(z.r_ohm, z.x_ohm) / z_base
    return z.length_km * complex(z.r_ohm_per_km, z.x_ohm_per_km) / z_base


def sync_method_number(value) -> int:
    return SYNC_METHODS[value] if isinstance(value, str) else int(value)


# ---------------------------------------------------------------------------------------------
# topology

@dataclass
class _Bus:
    name: str
    kv: float | None
    parent: str | None = None
    z: complex = 0j                              # branch from the parent bus, p.u.
    children: list[str] = field(default_factory=list)
    converters: list[int] = field(default_factory=list)   # indices into scenario.converters


def _buses(sc: Scenario) -> dict[str, _Bus]:
    s_base = sc.system.s_base_mva
    gcp = sc.grid.node
    buses: dict[str, _Bus] = {gcp: _Bus(gcp, None)}
    for i, node in enumerate(sc.nodes):
        if node.name in buses and node.name != gcp:
            raise TopologyError(f"nodes[{i}]: node {node.name!r} is defined twice")
        buses[node.name] = _Bus(node.name, node.kv)
    known = list(buses)
    adjacency: dict[str, list[tuple[str, int]]] = {n: [] for n in buses}
    for i, br in enumerate(sc.branches):
        for end in (br.from_, br.to):
            if end not in buses:
                raise TopologyError(f"branches[{i}]: unknown node {end!r}" + _suggest(end, known)
                                    + f"; nodes are {', '.join(known)}")
        if br.from_ == br.to:
            raise TopologyError(f"branches[{i}]: connects {br.from_!r} to itself")
        adjacency[br.from_].append((br.to, i))
        adjacency[br.to].append((br.from_, i))
    # breadth first from the grid-connection point: directions, loops, islands
    seen, queue, via = {gcp}, deque([gcp]), {}
    while queue:
        name = queue.popleft()
        for other, i in adjacency[name]:
            if i == via.get(name):
                continue
            if other in seen:
                raise TopologyError(f"branches[{i}] ({sc.branches[i].from_} - {sc.branches[i].to}) "
                                    "closes a loop; the collector network must be radial")
            seen.add(other)
            bus = buses[other]
            bus.parent, via[other] = name, i
            br = sc.branches[i]
            kv = _level(br, buses[br.from_].kv, buses[br.to].kv, i)
            bus.z = impedance_pu(br, s_base, kv, f"branches[{i}] ({br.from_} - {br.to})")
            buses[name].children.append(other)
            queue.append(other)
    for k, conv in enumerate(sc.converters):
        if conv.node not in buses:
            raise TopologyError(f"converters[{k}] ({conv.name!r}): unknown node {conv.node!r}"
                                + _suggest(conv.node, known))
        if conv.node not in seen:
            raise TopologyError(f"converters[{k}] ({conv.name!r}): node {conv.node!r} has no path "
                                f"to the grid-connection point {gcp!r}")
        buses[conv.node].converters.append(k)
    return buses


def _level(br, kv_from, kv_to, i) -> float | None:
    if br.kv is not None or br.r_pu is not None:
        return br.kv
    if kv_from is not None and kv_to is not None and not math.isclose(kv_from, kv_to):
        raise TopologyError(f"branches[{i}] ({br.from_} - {br.to}): nodes at {kv_from} kV and "
                            f"{kv_to} kV; an ohmic branch joins one voltage level (model a "
                            "transformer as a p.u. branch)")
    return kv_from if kv_from is not None else kv_to


def _transformer_pu(conv: Converter, s_base: float) -> complex:
    own = conv.transformer.s_mva or conv.rating
    return complex(conv.transformer.r_pu, conv.transformer.x_pu) * s_base / own


def _tree(sc: Scenario, buses: dict[str, _Bus]):
    """Network nodes in order (parents first): (converter index, parent node, zb, zt)."""
    s_base = sc.system.s_base_mva
    nodes: list[tuple[int, int, complex, complex]] = []

    def host(k: int, parent: int, zb: complex, extra: complex = 0j) -> int:
        nodes.append((k, parent, zb, _transformer_pu(sc.converters[k], s_base) + extra))
        return len(nodes)

    def attach(name: str, parent: int, z_acc: complex) -> None:
        bus = buses[name]
        if bus.converters:
            first = host(bus.converters[0], parent, z_acc)
            for k in bus.converters[1:]:
                host(k, first, 0j)
            for child in bus.children:
                attach(child, first, buses[child].z)
            return
        live = [c for c in bus.children if _has_converters(buses, c)]
        if not live:
            return                                # a dead end carries no current
        if len(live) == 1:
            attach(live[0], parent, z_acc + buses[live[0]].z)
            return
        leaf = next((c for c in live if not buses[c].children and len(buses[c].converters) == 1),
                    None)
        if leaf is None:
            raise TopologyError(
                f"node {name!r} has no converter and {len(live)} branches with converters leave "
                "it; the CollectorNetwork model puts a converter at every junction. Put a "
                "converter there, or describe the network with generic [[components]]")
        first = host(buses[leaf].converters[0], parent, z_acc, extra=buses[leaf].z)
        for child in live:
            if child != leaf:
                attach(child, first, buses[child].z)

    gcp = buses[sc.grid.node]
    for k in gcp.converters:
        host(k, 0, 0j)
    for child in gcp.children:
        attach(child, 0, buses[child].z)
    return nodes


def _has_converters(buses, name) -> bool:
    bus = buses[name]
    return bool(bus.converters) or any(_has_converters(buses, c) for c in bus.children)


# ---------------------------------------------------------------------------------------------
# PowerSystem

def power_system(sc: Scenario) -> tuple[PowerSystem, list[int]]:
    """The scenario's power system on the system base, and the scenario index of each converter
    in network node order."""
    s_base = sc.system.s_base_mva
    for k, conv in enumerate(sc.converters):
        if conv.name in RESERVED:
            raise TopologyError(f"converters[{k}]: the name {conv.name!r} is reserved for the "
                                f"{conv.name} instance; choose another")
    nodes = _tree(sc, _buses(sc))
    g = sc.grid
    zg = complex(g.r_pu, g.x_pu) * s_base / (g.s_mva or s_base)
    fault = None
    if g.fault is not None:
        f = g.fault
        zf = None if f.r_pu is None else complex(f.r_pu, f.x_pu) * s_base / (g.s_mva or s_base)
        fault = Fault(f.start, f.clear, f.residual, math.radians(f.phase_jump_deg), zf)
    grid = GridData(g.voltage, zg, fault, g.freq_offset_hz)
    converters, order = [], []
    for node, (k, _, _, _) in enumerate(nodes, start=1):
        conv = sc.converters[k]
        scale = conv.rating / s_base
        params = converter_parameters(conv, s_base)
        converters.append(ConverterData(
            conv.name, node,
            complex(conv.i_normal.d, conv.i_normal.q) * scale,
            complex(conv.i_fault.d, conv.i_fault.q) * scale,
            kp=conv.kp if conv.kp is not None else ref.VSC_DEFAULTS["kp"],
            ki=conv.ki if conv.ki is not None else ref.VSC_DEFAULTS["ki"],
            sync_method=sync_method_number(conv.sync_method if conv.sync_method is not None
                                           else ref.VSC_DEFAULTS["sync_method"]),
            parameters=params))
        order.append(k)
    power = PowerSystem(
        s_base_mva=s_base, f_nom=sc.system.f_nom, grid=grid,
        parent=tuple(p for _, p, _, _ in nodes), zb=tuple(z for _, _, z, _ in nodes),
        zt=tuple(z for _, _, _, z in nodes), converters=tuple(converters))
    return power, order


def converter_parameters(conv: Converter, s_base: float) -> dict[str, float]:
    """Reference-VSC parameters of a converter (reference names, before `ports` renaming):
    only the keys the scenario gives (the FMU's own defaults hold otherwise)."""
    scale = conv.rating / s_base
    params: dict[str, float] = {
        "id_normal": conv.i_normal.d * scale, "iq_normal": conv.i_normal.q * scale,
        "id_fault": conv.i_fault.d * scale, "iq_fault": conv.i_fault.q * scale,
    }
    if conv.i_max is not None:
        params["I_max"] = conv.i_max * scale
    for key in ("kp", "ki", "sync_method"):
        value = getattr(conv, key)
        if value is not None:
            params[key] = sync_method_number(value) if key == "sync_method" else value
    return params


# ---------------------------------------------------------------------------------------------
# System

def options(sc: Scenario) -> Options:
    s = sc.simulation
    return Options(start=s.start, stop=s.stop, step=s.step, coupling=s.coupling,
                   algebraic_loops=s.algebraic_loops, loop_tolerance=s.loop_tolerance,
                   loop_max_iterations=s.loop_max_iterations, initialization=s.initialization,
                   settle_time=s.settle_time, output_interval=s.output.interval,
                   outputs=tuple(s.output.variables), input_extrapolation=s.input_extrapolation)


def resolve(folder: Path, fmu: str | None, default: Path) -> Path:
    if fmu is None:
        return default
    p = Path(fmu).expanduser()
    return p if p.is_absolute() else (folder / p)


def compile_scenario(loaded: LoadedScenario, *, network_fmu: Path | None = None,
                     export_missing: bool = True, initial_angles: bool = True) -> Compiled:
    """The `System` (and the `PowerSystem` when the scenario has one) of a loaded scenario.

    `network_fmu` overrides the collector-network FMU; otherwise `[network] fmu`, the committed
    `fmus/CollectorNetwork_N{N}.fmu`, or (with `export_missing`) an on-demand export.
    """
    sc, folder = loaded.model, loaded.folder
    components: list[Component] = []
    connections: list[Connection] = []
    power, names, notes, net_path, optional = None, (), [], None, {}
    if sc.grid is not None:
        try:
            power, order = power_system(sc)
        except TopologyError as exc:
            raise TopologyError(f"{_locate(loaded, str(exc))}: {exc}") from None
        n = power.n
        if network_fmu is not None:
            net_path = network_fmu
        elif sc.network.fmu is not None:
            net_path = resolve(folder, sc.network.fmu, Path())
        else:
            from harness.scenario.network_fmu import network_fmu_for
            # node k of the tree is bus k and hosts converter k
            net_path, note = network_fmu_for(power.parent, range(1, n + 1),
                                             export_missing=export_missing)
            if note:
                notes.append(note)
        components.append(Component("grid", resolve(folder, sc.grid.fmu, ref.fmu_folder() / "Grid.fmu"),
                                    grid_parameters(power, sc.grid.parameters)))
        components.append(Component("network", net_path, network_parameters(power, sc.network.parameters)))
        angles = _initial_angles(power) if initial_angles else [0.0] * n
        for node, k in enumerate(order, start=1):
            conv = sc.converters[k]
            comp = converter_component(conv, power.converters[node - 1], folder,
                                       angles[node - 1], sc.system.s_base_mva)
            # nominal frequency and the PLL integrator at rest on a grid with frequency offset
            extra = {ref.VSC["f_nom"]: sc.system.f_nom,
                     ref.VSC["x0"]: 2 * math.pi * sc.grid.freq_offset_hz}
            extra = {conv.ports.get(k, k): v for k, v in extra.items()}
            optional[conv.name] = frozenset(k for k in extra if k not in comp.parameters)
            comp.parameters.update({k: v for k, v in extra.items() if k not in comp.parameters})
            components.append(comp)
            connections += [
                Connection(f"{conv.name}.i_re", f"network.i_re[{node}]"),
                Connection(f"{conv.name}.i_im", f"network.i_im[{node}]"),
                Connection(f"network.u_re[{node}]", f"{conv.name}.u_re"),
                Connection(f"network.u_im[{node}]", f"{conv.name}.u_im"),
            ]
        connections += [
            Connection("network.i0_re", "grid.i_re"), Connection("network.i0_im", "grid.i_im"),
            Connection("grid.u_re", "network.u0_re"), Connection("grid.u_im", "network.u0_im"),
        ]
        names = tuple(c.name for c in power.converters)
    for spec in sc.components:
        if spec.name in RESERVED and sc.grid is not None:
            raise TopologyError(f"components: the name {spec.name!r} is taken by the power-system "
                                "front end; choose another")
        components.append(Component(
            spec.name, resolve(folder, spec.fmu, Path()), dict(spec.parameters),
            {c: PortMap(f) for c, f in spec.ports.items()},
            tuple(spec.steady_state) if spec.steady_state else None))
    connections += [Connection(c.from_, c.to, c.gain, c.offset) for c in sc.connections]
    events = tuple(Event(e.time, e.target, float(e.value)) for e in sc.events)
    system = System(tuple(components), tuple(connections), events, options(sc))
    return Compiled(system, power, names, net_path, optional, tuple(notes))


def _locate(loaded: LoadedScenario, message: str) -> str:
    """file:line of the table a topology message starts with (`branches[1]`, `node 'J'`)."""
    m = re.match(r"(nodes|branches|converters|components)\[(\d+)\]", message)
    if m:
        return where(loaded, m.group(1), int(m.group(2)))
    m = re.match(r"node '([^']*)'", message)
    if m:
        names = [n.name for n in loaded.model.nodes]
        if m.group(1) in names:
            return where(loaded, "nodes", names.index(m.group(1)))
    return str(loaded.path)


def grid_parameters(power: PowerSystem, extra: dict) -> dict:
    g, G = power.grid, ref.GRID
    params = {G["voltage"]: g.voltage, G["r_pu"]: g.zg.real, G["x_pu"]: g.zg.imag,
              G["freq_offset_hz"]: g.freq_offset_hz}
    f = g.fault
    if f is not None:
        params.update({G["fault_start"]: f.start, G["fault_clear"]: f.clear,
                       G["residual"]: f.residual, G["phase_jump"]: f.phase_jump,
                       G["z_change"]: f.zg_fault is not None})
        if f.zg_fault is not None:
            params.update({G["r_fault"]: f.zg_fault.real, G["x_fault"]: f.zg_fault.imag})
    else:                                          # no fault: a fault window that never opens
        params.update({G["fault_start"]: 1e30, G["fault_clear"]: 2e30,
                       G["residual"]: g.voltage, G["phase_jump"]: 0.0, G["z_change"]: False})
    params.update(extra)
    return params


def network_parameters(power: PowerSystem, extra: dict) -> dict:
    N = ref.NETWORK
    params: dict = {}
    for k in range(1, power.n + 1):
        params[f"{N['rb']}[{k}]"] = power.zb[k - 1].real
        params[f"{N['xb']}[{k}]"] = power.zb[k - 1].imag
        params[f"{N['rt']}[{k}]"] = power.zt[k - 1].real
        params[f"{N['xt']}[{k}]"] = power.zt[k - 1].imag
    params.update(extra)
    return params


def _initial_angles(power: PowerSystem) -> list[float]:
    """Steady-state PLL angles as the initialization's first guess (0 where none is found)."""
    from harness.analysis.network import steady_state_angles

    try:
        return [float(a) for a in steady_state_angles(power)]
    except UserError:
        return [0.0] * power.n          # no pre-fault equilibrium: the master's solver reports it


def converter_component(conv: Converter, data: ConverterData, folder: Path, delta0: float,
                        s_base_mva: float) -> Component:
    """A converter instance: reference parameters renamed through `ports`, SI scaling of ports."""
    rename = dict(conv.ports)
    params = {rename.get(k, ref.VSC.get(k, k)): v for k, v in data.parameters.items()}
    params[rename.get("delta0", "delta0")] = delta0
    params.update(conv.parameters)
    ports: dict[str, PortMap] = {}
    contract = ref.CONVERTER_INPUTS + ref.CONVERTER_OUTPUTS + ref.CONVERTER_MONITORS
    for name in contract:
        fmu_name = rename.get(name, name)
        scale = 1.0
        if conv.units is not None:
            dim = ref.PORT_DIMENSION.get(name)
            if dim == "voltage":
                scale = 1.0 / conv.units.v_base
            elif dim == "current":
                scale = 1.0 / conv.units.current_base(s_base_mva * 1e6)
        if fmu_name != name or scale != 1.0:
            ports[name] = PortMap(fmu_name, scale)
    return Component(conv.name, resolve(folder, conv.fmu, ref.fmu_folder() / "VSC.fmu"), params,
                     ports, (rename.get("delta0", "delta0"), "u_q"))
