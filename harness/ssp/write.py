"""A compiled GridSync system as an SSP 1.0 archive.

What goes where:
- `SystemStructure.ssd`: one `ssd:System` with a `ssd:Component` per instance (its FMU copied to
  `resources/`, one copy per distinct file), the connectors every connection and parameter binding
  uses (with their FMI units, declared in `ssd:Units`), the parameter values as inline
  `ssv:ParameterSet` bindings, every connection between FMU variables with the
  `ssc:LinearTransformation` that GridSync applies on it (port scaling and gain folded into one
  ``factor``/``offset``, written so that they read back to the same doubles), and the
  `ssd:DefaultExperiment` (start, stop, and libcosim's fixed-step annotation with the step).
- Parameters that the steady-state initialization solves (every converter's `delta0`) are bound to
  the *solved* values, so another master starts in the same steady state; GridSync's own initial
  guess for them is kept in the annotation, so a GridSync run of the archive repeats the original
  run bit for bit.
- The `org.gridsync.system` annotation (JSON): the master's options, contract port maps, each
  component's isolation, events,
  the steady-state unknowns with their guesses, the converters, and the resolved scenario (written
  to `resources/gridsync/scenario.json`) from which the verdicts' power system is rebuilt.
"""
from __future__ import annotations

import dataclasses
import json
import os
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from harness.fmu import FmuStore
from harness.hashing import file_sha256
from harness.master.ports import Link, open_units, resolve_links
from harness.master.system import System
from harness.ssp.common import (FMU_TYPE, GRIDSYNC_ANNOTATION, NAMESPACES, SCENARIO_RESOURCE,
                                SSD_FILE, SspError, q, real_text)

FORMAT_VERSION = 1


def _value_element(parent: ET.Element, fmi_type: str, value) -> ET.Element:
    """The ssv value element of an FMU variable's type (a Real given as 150 is written 150.0)."""
    if fmi_type == "Boolean":
        return ET.SubElement(parent, q("ssv", "Boolean"), value="true" if value else "false")
    if fmi_type in ("Integer", "Enumeration"):
        return ET.SubElement(parent, q("ssv", "Integer"), value=str(int(value)))
    if fmi_type == "String":
        return ET.SubElement(parent, q("ssv", "String"), value=str(value))
    if fmi_type != "Real":
        raise SspError(f"parameter of type {fmi_type}: GridSync writes Real, Integer, Boolean "
                       "and String")
    return ET.SubElement(parent, q("ssv", "Real"), value=real_text(value))


def _resource_names(system: System) -> dict[Path, str]:
    """`resources/NAME.fmu` per distinct FMU file (same name, other content: a suffix)."""
    names: dict[Path, str] = {}
    digests: dict[str, str] = {}
    for comp in system.components:
        path = Path(comp.fmu).resolve()
        if path in names:
            continue
        digest = file_sha256(path)
        stem, name, k = path.stem, path.name, 1
        while name in digests and digests[name] != digest:
            k += 1
            name = f"{stem}_{k}.fmu"
        digests[name] = digest
        names[path] = f"resources/{name}"
    return names


def _gridsync_annotation(system: System, converters, guesses: dict[str, float],
                         has_scenario: bool) -> dict:
    return {
        "format": "gridsync-system", "version": FORMAT_VERSION,
        "options": dataclasses.asdict(system.options),
        "components": {
            c.name: {"ports": {k: [p.fmu_name, p.scale, p.offset] for k, p in c.ports.items()},
                     "steady_state": list(c.steady_state) if c.steady_state else None,
                     "isolation": c.isolation}
            for c in system.components},
        "connections": [[c.source, c.target] for c in system.connections],
        "events": [[e.time, e.target, e.value] for e in system.events],
        "initial_guess": guesses,
        "converters": list(converters),
        "scenario": SCENARIO_RESOURCE if has_scenario else None,
    }


def build_ssd(system: System, links: dict[tuple[str, str], Link], units_of: dict,
              resources: dict[Path, str], parameters: dict[str, dict], name: str,
              annotation: dict) -> ET.Element:
    """The `ssd:SystemStructureDescription` element."""
    for prefix, uri in NAMESPACES.items():
        ET.register_namespace(prefix, uri)
    root = ET.Element(q("ssd", "SystemStructureDescription"), version="1.0", name=name,
                      generationTool="GridSync")
    sys_el = ET.SubElement(root, q("ssd", "System"), name=name)
    elements = ET.SubElement(sys_el, q("ssd", "Elements"))
    used_units: dict[str, object] = {}
    connectors: dict[str, dict[str, tuple[str, object]]] = {c.name: {} for c in system.components}
    for lk in links.values():
        connectors[lk.src.component][lk.src.var.name] = ("output", lk.src.var)
        connectors[lk.tgt.component][lk.tgt.var.name] = ("input", lk.tgt.var)
    for comp in system.components:
        variables = units_of[comp.name].archive.variables
        for pname in parameters[comp.name]:
            connectors[comp.name].setdefault(pname, ("parameter", variables[pname]))
        comp_el = ET.SubElement(elements, q("ssd", "Component"), name=comp.name,
                                source=resources[Path(comp.fmu).resolve()], type=FMU_TYPE)
        if connectors[comp.name]:
            conns_el = ET.SubElement(comp_el, q("ssd", "Connectors"))
            for var_name, (kind, var) in connectors[comp.name].items():
                con = ET.SubElement(conns_el, q("ssd", "Connector"), name=var_name, kind=kind)
                attrs = {}
                if var.type == "Real" and var.unit:
                    attrs["unit"] = var.unit
                    used_units[var.unit] = units_of[comp.name].unit_definition(var.unit)
                ET.SubElement(con, q("ssc", var.type if var.type in ("Real", "Integer", "Boolean",
                                                                  "String") else "Real"), **attrs)
        if parameters[comp.name]:
            bindings = ET.SubElement(comp_el, q("ssd", "ParameterBindings"))
            binding = ET.SubElement(bindings, q("ssd", "ParameterBinding"))
            values = ET.SubElement(binding, q("ssd", "ParameterValues"))
            pset = ET.SubElement(values, q("ssv", "ParameterSet"), version="1.0",
                                 name=f"{comp.name}_parameters")
            params_el = ET.SubElement(pset, q("ssv", "Parameters"))
            for pname, value in parameters[comp.name].items():
                p_el = ET.SubElement(params_el, q("ssv", "Parameter"), name=pname)
                _value_element(p_el, variables[pname].type, value)
    if links:
        conns = ET.SubElement(sys_el, q("ssd", "Connections"))
        for lk in links.values():
            c_el = ET.SubElement(conns, q("ssd", "Connection"), startElement=lk.src.component,
                                 startConnector=lk.src.var.name, endElement=lk.tgt.component,
                                 endConnector=lk.tgt.var.name, suppressUnitConversion="true")
            if lk.a != 1.0 or lk.b != 0.0:
                ET.SubElement(c_el, q("ssc", "LinearTransformation"), factor=real_text(lk.a),
                              offset=real_text(lk.b))
    if used_units:
        units_el = ET.SubElement(root, q("ssd", "Units"))
        for unit_name, base in sorted(used_units.items()):
            u_el = ET.SubElement(units_el, q("ssc", "Unit"), name=unit_name)
            ET.SubElement(u_el, q("ssc", "BaseUnit"), **base)
    o = system.options
    exp = ET.SubElement(root, q("ssd", "DefaultExperiment"), startTime=real_text(o.start),
                        stopTime=real_text(o.stop))
    exp_ann = ET.SubElement(exp, q("ssd", "Annotations"))
    osp = ET.SubElement(exp_ann, q("ssc", "Annotation"), type="com.opensimulationplatform")
    alg = ET.SubElement(osp, q("osp", "Algorithm"))
    ET.SubElement(alg, q("osp", "FixedStepAlgorithm"), baseStepSize=real_text(o.step))
    anns = ET.SubElement(root, q("ssd", "Annotations"))
    gs = ET.SubElement(anns, q("ssc", "Annotation"), type=GRIDSYNC_ANNOTATION)
    doc = ET.SubElement(gs, q("gs", "System"))
    doc.text = json.dumps(annotation, indent=1, sort_keys=True)
    ET.indent(root)
    return root


class _Units:
    """An opened unit's unit definitions, as SSP base-unit attributes."""

    def __init__(self, archive):
        self.archive = archive
        self._defs = {u.name: u for u in archive.model_description.unitDefinitions}

    def unit_definition(self, name: str) -> dict[str, str]:
        unit = self._defs.get(name)
        base = getattr(unit, "baseUnit", None) if unit is not None else None
        if base is None:
            return {}
        attrs = {}
        for key in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
            value = getattr(base, key, 0)
            if value:
                attrs[key] = str(value)
        for key, default in (("factor", 1.0), ("offset", 0.0)):
            value = getattr(base, key, default)
            if value is not None and float(value) != default:
                attrs[key] = real_text(float(value))
        return attrs


def write_ssp(system: System, target: Path, *, name: str, converters=(),
              solved: dict[str, float] | None = None, scenario_raw: dict | None = None) -> Path:
    """Write `system` to the archive `target` (atomically: no half-written file on failure).

    `solved` (``instance.param`` -> value) replaces the bound value of the steady-state unknowns;
    their original values stay in the annotation as the initial guess.
    """
    solved = solved or {}
    resources = _resource_names(system)
    store = FmuStore()
    try:
        opened = open_units(system, store)
        links = resolve_links(system, opened)
        parameters: dict[str, dict] = {}
        guesses: dict[str, float] = {}
        for comp in system.components:
            params = dict(comp.parameters)
            for key, value in solved.items():
                inst, _, pname = key.partition(".")
                if inst == comp.name:
                    if pname in params:
                        guesses[key] = params[pname]
                    params[pname] = value
            for pname in params:
                if pname not in opened[comp.name].archive.variables:
                    raise SspError(f"component {comp.name!r}: parameter {pname!r} is not a "
                                   f"variable of {Path(comp.fmu).name}")
            parameters[comp.name] = params
        annotation = _gridsync_annotation(system, converters, guesses, scenario_raw is not None)
        units_of = {n: _Units(u.archive) for n, u in opened.items()}
        root = build_ssd(system, links, units_of, resources, parameters, name, annotation)
    finally:
        store.close()
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{target.name}.{os.getpid()}.part")
    try:
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(SSD_FILE, b'<?xml version="1.0" encoding="UTF-8"?>\n'
                        + ET.tostring(root, encoding="utf-8") + b"\n")
            for path, arc in sorted(resources.items(), key=lambda kv: kv[1]):
                zf.write(path, arc)
            if scenario_raw is not None:
                zf.writestr(SCENARIO_RESOURCE, json.dumps(scenario_raw, indent=1) + "\n")
        os.replace(partial, target)
    except OSError as exc:
        raise SspError(f"{target}: cannot write the SSP archive: {exc.strerror or exc}") from None
    finally:
        partial.unlink(missing_ok=True)
    return target
