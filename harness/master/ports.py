"""Name resolution: components to their FMUs, contract names to FMU variables, connections to
the affine maps they apply.

A port is a contract name resolved on one component, ``contract = fmu_value * scale + offset``
(`harness.master.system.PortMap`); a connection ``target = gain * source + offset`` between
contract values becomes ``fmu_target = a * fmu_source + b`` between FMU values (a `Link`).
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import NamedTuple

from harness.errors import UserError
from harness.fmu import FmuStore, Instance, UnknownVariableError, Variable
from harness.fmu.isolation import isolated
from harness.master.system import Component, PortMap, System


@dataclass(frozen=True)
class Port:
    """A contract name resolved on one component: ``contract = fmu_value * scale + offset``."""
    component: str
    name: str                  # contract name
    var: Variable
    scale: float = 1.0
    offset: float = 0.0

    @property
    def label(self) -> str:
        return f"{self.component}.{self.name}"


class Link(NamedTuple):
    """One connection in FMU units: ``fmu_target = a * fmu_source + b``."""
    src: Port
    tgt: Port
    a: float
    b: float


def prefixed(exc: UserError, where: str) -> UserError:
    """The same error, its message prefixed with where it came from."""
    exc.args = (f"{where}: {exc}",) + exc.args[1:]
    return exc


def split_name(text: str, where: str) -> tuple[str, str]:
    inst, dot, var = text.partition(".")
    if not dot or not inst or not var:
        raise UserError(f"{where}: {text!r} is not 'instance.variable'")
    return inst, var


ISOLATION = ("process", "none")


class Unit:
    """One component: its archive, instance and name resolution through the port map.

    `isolated`: the instance runs in a host process of its own (the run-level `isolation`
    unless "auto", else the component's, else "process" unless the GridSync exporter built it).
    """

    def __init__(self, component: Component, store: FmuStore, isolation: str = "auto"):
        self.component = component
        self.name = component.name
        if component.isolation is not None and component.isolation not in ISOLATION:
            raise UserError(f"component {component.name!r}: isolation must be 'process' or "
                            f"'none', got {component.isolation!r}")
        try:
            self.archive = store.open(component.fmu)
        except UserError as exc:
            raise prefixed(exc, f"component {component.name!r}") from None
        self.isolated = isolated(self.archive.built_by_gridsync, component.isolation, isolation)
        self.instance: Instance | None = None
        self._contract_of = {pm.fmu_name: c for c, pm in component.ports.items()}
        for contract, pm in component.ports.items():
            if pm.fmu_name not in self.archive.variables:
                raise UnknownVariableError(
                    f"component {self.name!r} ({self.archive.label}), port {contract!r}",
                    pm.fmu_name, list(self.archive.variables))
            if pm.scale == 0 or not math.isfinite(pm.scale):
                raise UserError(f"component {self.name!r}, port {contract!r}: scale must be a "
                                f"finite non-zero number, got {pm.scale!r}")

    def resolve(self, name: str, causality: tuple[str, ...] | None = None,
                what: str = "variable") -> Port:
        pm: PortMap | None = self.component.ports.get(name)
        if pm is None:
            if name in self._contract_of:   # an FMU name that is mapped to another contract name
                raise UserError(f"{self.name}.{name}: {name!r} is mapped to the contract port "
                                f"{self._contract_of[name]!r}; use that name")
            if name not in self.archive.variables:
                known = list(self.component.ports) + [
                    n for n, v in self.archive.variables.items()
                    if n not in self._contract_of and (causality is None or v.causality in causality)]
                raise UnknownVariableError(f"component {self.name!r} ({self.archive.label})", name,
                                           known, what)
            var = self.archive.variable(name, causality=causality, what=what)
            return Port(self.name, name, var)
        var = self.archive.variable(pm.fmu_name, causality=causality, what=what)
        return Port(self.name, name, var, pm.scale, pm.offset)

    def contract_name(self, fmu_name: str) -> str:
        return self._contract_of.get(fmu_name, fmu_name)


def open_units(system: System, store: FmuStore) -> dict[str, Unit]:
    """Every component's unit by name (names unique, non-empty, without '.')."""
    units: dict[str, Unit] = {}
    for comp in system.components:
        if comp.name in units:
            raise UserError(f"component name {comp.name!r} is used twice")
        if not comp.name or "." in comp.name:
            raise UserError(f"component name {comp.name!r}: must be non-empty, without '.'")
        units[comp.name] = Unit(comp, store, system.options.isolation)
    return units


def resolve_port(units: dict[str, Unit], text: str, causality: tuple[str, ...] | None = None,
                 what: str = "variable", where: str = "") -> Port:
    """`instance.variable` resolved on its unit; errors name `where` (default: the text)."""
    inst, var = split_name(text, where or text)
    unit = units.get(inst)
    if unit is None:
        close = difflib.get_close_matches(inst, list(units), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        raise UserError(f"{where or text}: no component named {inst!r}{hint}")
    try:
        return unit.resolve(var, causality, what)
    except UserError as exc:
        raise (prefixed(exc, where) if where else exc) from None


def resolve_links(system: System, units: dict[str, Unit]) -> dict[tuple[str, str], Link]:
    """Every connection as a `Link`, by its target (component, FMU variable name)."""
    links: dict[tuple[str, str], Link] = {}
    for i, c in enumerate(system.connections, start=1):
        where = f"connection #{i} ({c.source} -> {c.target})"
        src = resolve_port(units, c.source, ("output",), "output", where)
        tgt = resolve_port(units, c.target, ("input",), "input", where)
        for p in (src, tgt):
            if p.var.type != "Real":
                raise UserError(f"{where}: {p.label} is {p.var.type}; connections carry Real values")
        key = (tgt.component, tgt.var.name)
        if key in links:
            raise UserError(f"{where}: input {tgt.label} is already driven by {links[key].src.label}")
        if c.fmu_units:
            a, b = c.gain, c.offset
        else:
            a = src.scale * c.gain / tgt.scale
            b = (src.offset * c.gain + c.offset - tgt.offset) / tgt.scale
        links[key] = Link(src, tgt, a, b)
    return links
