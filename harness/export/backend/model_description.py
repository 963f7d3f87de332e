"""FlatModel -> modelDescription.xml (FMI 2.0 co-simulation)."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from harness.export.ir import FlatModel

from .variables import FmuVariable, ModelError, VariableTable, model_identifier

GUID_PLACEHOLDER = "@GUID@"
SOURCE_FILES = ("model.c", "gridsync_runtime.c")
LOG_CATEGORIES = (
    ("logEvents", "events: when-clauses firing, sample instants, reinit"),
    ("logStatusError", "errors: failed asserts, NaN/Inf states, bad parameters, invalid calls"),
    ("logAll", "every call the runtime traces"),
)


def _number(value: float | int | bool) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    value = float(value)
    if not math.isfinite(value):
        raise ModelError(f"non-finite number {value!r} cannot be written to modelDescription.xml")
    return repr(value)


def _variability(fv: FmuVariable, table: VariableTable) -> str:
    v = fv.var
    if v.causality == "input" and v.type != "Real":
        return "discrete"
    if v.type == "Real" and v.variability == "continuous" and v.name in table.when_assigned:
        return "discrete"    # only changed at events
    if v.type != "Real" and v.variability == "continuous":
        return "discrete"    # FMI 2.0: only Reals are continuous
    return v.variability


def _check_dependencies(model: FlatModel, table: VariableTable) -> dict[str, list[int] | None]:
    outputs = [fv for fv in table.variables if fv.var.causality == "output"]
    missing = [fv.name for fv in outputs if fv.name not in model.output_dependencies]
    if missing:
        raise ModelError(f"model {model.name}: output_dependencies lacks the outputs {missing}")
    deps: dict[str, list[int] | None] = {}
    for out, inputs in model.output_dependencies.items():
        fv = table.by_name.get(out)
        if fv is None or fv.var.causality != "output":
            raise ModelError(f"model {model.name}: output_dependencies names {out!r}, which is not an output")
        if inputs is None:
            deps[out] = None
            continue
        idx = []
        for name in inputs:
            dv = table.by_name.get(name)
            if dv is None or dv.var.causality != "input":
                raise ModelError(f"model {model.name}: output {out!r} depends on {name!r}, which is not an input")
            idx.append(dv.index)
        deps[out] = sorted(set(idx))
    return deps


def generate(model: FlatModel, table: VariableTable, guid: str = GUID_PLACEHOLDER) -> str:
    deps = _check_dependencies(model, table)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": model.name,
        "guid": guid,
        "description": model.description or "",
        "generationTool": "GridSync exporter",
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0",
    })
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier(model),
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "true",
        "maxOutputDerivativeOrder": "1",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    sources = ET.SubElement(cs, "SourceFiles")
    for name in SOURCE_FILES:
        ET.SubElement(sources, "File", {"name": name})

    units = sorted({fv.var.unit for fv in table.variables if fv.var.unit and fv.var.type == "Real"})
    if units:
        ud = ET.SubElement(root, "UnitDefinitions")
        for u in units:
            ET.SubElement(ud, "Unit", {"name": u})

    cats = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", {"name": name, "description": text})

    exp = {k: model.default_experiment[k] for k in ("startTime", "stopTime", "tolerance", "stepSize")
           if k in model.default_experiment}
    unknown = sorted(set(model.default_experiment) - set(exp))
    if unknown:
        raise ModelError(f"model {model.name}: unknown default_experiment keys {unknown} "
                         "(expected startTime, stopTime, tolerance, stepSize)")
    if exp:
        ET.SubElement(root, "DefaultExperiment", {k: _number(float(v)) for k, v in exp.items()})

    mv = ET.SubElement(root, "ModelVariables")
    for fv in table.variables:
        v = fv.var
        attrs = {"name": v.name, "valueReference": str(fv.vr)}
        if v.description:
            attrs["description"] = v.description
        attrs["causality"] = v.causality
        attrs["variability"] = _variability(fv, table)
        if fv.initial is not None:
            attrs["initial"] = fv.initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        tattrs: dict[str, str] = {}
        if fv.start is not None:
            tattrs["start"] = _number(fv.start if v.type != "Real" else float(fv.start))
        if v.type == "Real":
            if v.derivative_of is not None:
                tattrs["derivative"] = str(table.by_name[v.derivative_of].index)
            if v.unit:
                tattrs["unit"] = v.unit
        if v.type in ("Real", "Integer"):
            if v.min is not None:
                tattrs["min"] = _number(float(v.min) if v.type == "Real" else int(v.min))
            if v.max is not None:
                tattrs["max"] = _number(float(v.max) if v.type == "Real" else int(v.max))
        ET.SubElement(sv, v.type, tattrs)

    ms = ET.SubElement(root, "ModelStructure")
    outputs = [fv for fv in table.variables if fv.var.causality == "output"]
    if outputs:
        eo = ET.SubElement(ms, "Outputs")
        for fv in outputs:
            attrs = {"index": str(fv.index)}
            if deps[fv.name] is not None:     # None: the FMI 2.0 default, every input
                attrs["dependencies"] = " ".join(str(i) for i in deps[fv.name])
            ET.SubElement(eo, "Unknown", attrs)
    ders = [fv for fv in table.variables if fv.var.derivative_of is not None]
    if ders:
        ed = ET.SubElement(ms, "Derivatives")
        for fv in ders:
            ET.SubElement(ed, "Unknown", {"index": str(fv.index)})
    initial_unknowns = set()
    for fv in table.variables:
        if fv.var.causality == "output" and fv.initial in ("approx", "calculated"):
            initial_unknowns.add(fv.index)
        if fv.var.causality == "calculatedParameter":
            initial_unknowns.add(fv.index)
    for fv in ders:
        for x in (fv, table.by_name[fv.var.derivative_of]):
            if x.initial in ("approx", "calculated"):
                initial_unknowns.add(x.index)
    if initial_unknowns:
        ei = ET.SubElement(ms, "InitialUnknowns")
        for index in sorted(initial_unknowns):
            ET.SubElement(ei, "Unknown", {"index": str(index)})

    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
