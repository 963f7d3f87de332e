"""An SSP 1.0 archive or folder as the generic `System` the master runs.

Read: one `ssd:System` of FMU components, their connectors, parameter bindings (inline
`ssd:ParameterValues` and `.ssv` files), connections with or without `ssc:LinearTransformation`,
`ssd:DefaultExperiment` with libcosim's fixed-step annotation, and GridSync's own annotation when
present (contract port names, master options, events, steady-state guesses, the scenario for the
verdicts). Everything else that changes what runs is refused, naming the element, rather than
silently dropped (`REFUSED`).
"""
from __future__ import annotations

import json
import math
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from xml.etree import ElementTree as ET

from harness.master.system import Component, Connection, Event, Options, PortMap, System
from harness.ssp.common import FMU_TYPE, GRIDSYNC_ANNOTATION, NAMESPACES, SSD_FILE, SspError, q

#: element -> why it is refused
REFUSED = {
    q("ssd", "SignalDictionaries"): "signal dictionaries are not supported",
    q("ssd", "SignalDictionaryReference"): "signal dictionary references are not supported",
    q("ssd", "System"): "nested systems (a ssd:System inside ssd:Elements) are not supported; "
                        "flatten the hierarchy",
    q("ssd", "ParameterMapping"): "parameter mappings are not supported; bind the parameters "
                                  "by their FMU names",
    q("ssc", "MapTransformation"): "enumeration map transformations are not supported",
    q("ssc", "BooleanMappingTransformation"): "boolean mapping transformations are not supported",
    q("ssc", "IntegerMappingTransformation"): "integer mapping transformations are not supported",
}


@dataclass
class SspStudy:
    """What `cosim run STUDY.ssp` needs: the system, and what the verdicts need."""
    path: Path
    name: str
    system: System
    converters: tuple[str, ...] = ()
    scenario_raw: dict | None = None
    notes: list[str] = field(default_factory=list)
    folder: Path | None = None               # the unpacked archive (removed by close())

    def close(self) -> None:
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
            self.folder = None


def is_ssp(path: Path) -> bool:
    path = Path(path)
    return path.suffix.lower() in (".ssp", ".ssd") or (path.is_dir() and (path / SSD_FILE).is_file())


def _unpack(path: Path) -> tuple[Path, Path | None]:
    """(folder holding SystemStructure.ssd, temporary folder to remove or None)."""
    if not path.exists():
        raise SspError(f"{path}: no such file or folder")
    if path.is_dir():
        if not (path / SSD_FILE).is_file():
            raise SspError(f"{path}: a folder given as an SSP must hold {SSD_FILE}")
        return path, None
    if path.suffix.lower() == ".ssd":
        return path.parent, None
    tmp = Path(tempfile.mkdtemp(prefix="gridsync-ssp-"))
    try:
        with zipfile.ZipFile(path) as zf:
            for member in zf.namelist():
                if member.startswith("/") or ".." in Path(member).parts:
                    raise SspError(f"{path}: archive member {member!r} points outside the archive")
            zf.extractall(tmp)
    except zipfile.BadZipFile:
        shutil.rmtree(tmp, ignore_errors=True)
        raise SspError(f"{path}: not an SSP archive (not a zip file)") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if not (tmp / SSD_FILE).is_file():
        shutil.rmtree(tmp, ignore_errors=True)
        raise SspError(f"{path}: the archive has no {SSD_FILE} at its root")
    return tmp, tmp


def _local(tag: str) -> str:
    """`{uri}name` as `prefix:name` for the error messages."""
    uri, _, name = tag[1:].partition("}") if tag.startswith("{") else ("", "", tag)
    prefix = next((p for p, u in NAMESPACES.items() if u == uri), "")
    return f"{prefix}:{name}" if prefix else name


def _refuse_unsupported(root: ET.Element, ssd_path: Path) -> None:
    system = root.find(q("ssd", "System"))
    for el in system.iter():
        reason = REFUSED.get(el.tag)
        if reason is None:
            continue
        if el.tag == q("ssd", "System") and el is system:
            continue
        owner = el.get("name") or el.get("dictionary") or ""
        raise SspError(f"{ssd_path}: <{_local(el.tag)}{' ' + repr(owner) if owner else ''}>: "
                       f"{reason}")
    if system.find(q("ssd", "Connectors")) is not None:
        raise SspError(f"{ssd_path}: <ssd:Connectors> of the system itself: system-level "
                       "connectors are not supported; connect the components directly")


def _parse_value(el: ET.Element, where: str):
    for child in el:
        kind = child.tag.rpartition("}")[2]
        text = child.get("value")
        if text is None:
            raise SspError(f"{where}: <ssv:{kind}> has no value attribute")
        try:
            if kind == "Real":
                return float(text)
            if kind == "Integer":
                return int(text)
            if kind == "Boolean":
                if text not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                return text in ("true", "1")
            if kind == "String":
                return text
        except ValueError:
            raise SspError(f"{where}: <ssv:{kind} value={text!r}> is not a valid {kind}") from None
        raise SspError(f"{where}: <ssv:{kind}> parameters are not supported (Real, Integer, "
                       "Boolean and String are)")
    raise SspError(f"{where}: no value")


def _parameter_set(pset: ET.Element, where: str) -> dict:
    if pset.tag != q("ssv", "ParameterSet"):
        raise SspError(f"{where}: expected <ssv:ParameterSet>, found <{_local(pset.tag)}>")
    out = {}
    params = pset.find(q("ssv", "Parameters"))
    for p in (params if params is not None else []):
        name = p.get("name")
        if not name:
            raise SspError(f"{where}: <ssv:Parameter> without a name")
        out[name] = _parse_value(p, f"{where}, parameter {name!r}")
    return out


def _bindings(comp: ET.Element, base: Path, ssd_path: Path) -> dict:
    out: dict = {}
    name = comp.get("name")
    bindings = comp.find(q("ssd", "ParameterBindings"))
    for i, b in enumerate(bindings if bindings is not None else [], start=1):
        where = f"{ssd_path}: component {name!r}, <ssd:ParameterBinding> #{i}"
        if b.get("prefix"):
            raise SspError(f"{where}: the prefix attribute is not supported")
        kind = b.get("type", "application/x-ssp-parameter-set")
        if kind != "application/x-ssp-parameter-set":
            raise SspError(f"{where}: type {kind!r} is not supported (parameter sets are)")
        source = b.get("source")
        if source is not None:
            ssv = base / source
            try:
                tree = ET.parse(ssv).getroot()
            except FileNotFoundError:
                raise SspError(f"{where}: source {source!r} not found") from None
            except ET.ParseError as exc:
                raise SspError(f"{where}: {source}: not valid XML: {exc}") from None
            out.update(_parameter_set(tree, f"{where} ({source})"))
        else:
            values = b.find(q("ssd", "ParameterValues"))
            if values is None or len(values) != 1:
                raise SspError(f"{where}: give a source .ssv or one inline <ssd:ParameterValues>")
            out.update(_parameter_set(values[0], where))
    return out


def _check_against_connectors(comp: ET.Element, values: dict, where: str) -> None:
    """A bound value whose kind (text or number) is not its connector's declared type is refused
    here, before anything runs; parameters without a connector are checked against the FMU when
    they are set."""
    connectors = comp.find(q("ssd", "Connectors"))
    for con in (connectors if connectors is not None else []):
        name = con.get("name")
        if name not in values:
            continue
        ssc = "{" + NAMESPACES["ssc"] + "}"
        typed = [c.tag.removeprefix(ssc) for c in con if c.tag.startswith(ssc)]
        if not typed or typed[0] not in ("Real", "Integer", "Boolean", "String"):
            continue
        is_text = isinstance(values[name], str)
        if is_text != (typed[0] == "String"):
            given = "<ssv:String>" if is_text else "a number or boolean"
            raise SspError(f"{where}: parameter {name!r}: {given} for a connector of type "
                           f"ssc:{typed[0]}; give <ssv:{typed[0]} value=...>")


def _annotation(root: ET.Element) -> dict | None:
    for ann in root.findall(f"{q('ssd', 'Annotations')}/{q('ssc', 'Annotation')}"):
        if ann.get("type") == GRIDSYNC_ANNOTATION:
            doc = next(iter(ann), None)
            return json.loads(doc.text if doc is not None else ann.text)
    return None


def _experiment(root: ET.Element, ssd_path: Path) -> dict:
    exp = root.find(q("ssd", "DefaultExperiment"))
    out = {}
    if exp is None:
        return out
    for attr, key in (("startTime", "start"), ("stopTime", "stop")):
        if exp.get(attr) is not None:
            out[key] = float(exp.get(attr))
    for el in exp.iter():
        if el.tag.endswith("}FixedStepAlgorithm") and el.get("baseStepSize") is not None:
            out["step"] = float(el.get("baseStepSize"))
    return out


def _options(values: dict, ssd_path: Path) -> Options:
    known = {f.name for f in fields(Options)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise SspError(f"{ssd_path}: unknown simulation option(s) {', '.join(unknown)}; known: "
                       f"{', '.join(sorted(known))}")
    if "step" not in values:
        raise SspError(f"{ssd_path}: no communication step: give <ssd:DefaultExperiment> the "
                       "osp:FixedStepAlgorithm baseStepSize annotation, or --set simulation.step=...")
    if "stop" not in values:
        raise SspError(f"{ssd_path}: no stop time: give <ssd:DefaultExperiment stopTime=...>, or "
                       "--set simulation.stop=...")
    values = dict(values)
    if "outputs" in values:
        values["outputs"] = tuple(values["outputs"])
    return Options(**values)


def _apply_overrides(overrides, options: dict, params: dict[str, dict], ssd_path: Path) -> None:
    from harness.scenario.load import parse_override

    for item in overrides:
        key, value = parse_override(item) if isinstance(item, str) else item
        head, _, rest = key.partition(".")
        if head == "simulation" and rest:
            options[rest] = value
        elif head in params and rest:
            params[head][rest] = value
        else:
            raise SspError(f"--set {key}: an SSP run takes 'simulation.<option>' or "
                           f"'<component>.<parameter>' (components: {', '.join(params)})")


def read_ssp(path: str | Path, overrides=()) -> SspStudy:
    """The system of the SSP at `path` (archive, folder, or its .ssd), `--set` overrides applied."""
    path = Path(path)
    folder, tmp = _unpack(path)
    try:
        return _read(path, folder, tmp, overrides)
    except BaseException:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise


def _read(path: Path, folder: Path, tmp: Path | None, overrides) -> SspStudy:
    ssd_path = folder / SSD_FILE if path.suffix.lower() != ".ssd" else path
    label = path if tmp is not None else ssd_path
    try:
        root = ET.parse(ssd_path).getroot()
    except ET.ParseError as exc:
        raise SspError(f"{label}: {SSD_FILE} is not valid XML: {exc}") from None
    if root.tag != q("ssd", "SystemStructureDescription"):
        raise SspError(f"{label}: the root element is <{_local(root.tag)}>, expected "
                       "<ssd:SystemStructureDescription> (SSP 1.0)")
    if root.get("version") not in ("1.0",):
        raise SspError(f"{label}: SSP version {root.get('version')!r}; GridSync reads SSP 1.0")
    system_el = root.find(q("ssd", "System"))
    if system_el is None:
        raise SspError(f"{label}: no <ssd:System>")
    _refuse_unsupported(root, label)
    gs = _annotation(root)
    comps_gs = (gs or {}).get("components", {})
    params: dict[str, dict] = {}
    sources: dict[str, Path] = {}
    elements = system_el.find(q("ssd", "Elements"))
    for comp in (elements if elements is not None else []):
        name = comp.get("name")
        where = f"{label}: <ssd:Component {name!r}>"
        if not name:
            raise SspError(f"{label}: <ssd:Component> without a name")
        kind = comp.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise SspError(f"{where}: type {kind!r} is not supported (FMUs, {FMU_TYPE}, are)")
        if comp.get("implementation", "any") not in ("any", "CoSimulation"):
            raise SspError(f"{where}: implementation {comp.get('implementation')!r}: GridSync runs "
                           "FMUs as co-simulation")
        source = comp.get("source")
        if not source:
            raise SspError(f"{where}: no source attribute")
        if "://" in source and not source.startswith("file:"):
            raise SspError(f"{where}: source {source!r}: only files inside the SSP are supported")
        fmu = folder / source.removeprefix("file:")
        if not fmu.is_file():
            raise SspError(f"{where}: source {source!r} not found in the SSP")
        sources[name] = fmu
        params[name] = _bindings(comp, ssd_path.parent, label)
        _check_against_connectors(comp, params[name], where)
    if not sources:
        raise SspError(f"{label}: the system has no components")
    options = dict((gs or {}).get("options", {}))
    options.update(_experiment(root, label))
    for key, guess in (gs or {}).get("initial_guess", {}).items():
        inst, _, pname = key.partition(".")
        if options.get("initialization", "steady-state") == "steady-state" and inst in params:
            params[inst][pname] = guess
    _apply_overrides(overrides, options, params, label)
    components = []
    contract_of: dict[str, dict[str, str]] = {}
    for name, fmu in sources.items():
        meta = comps_gs.get(name, {})
        ports = {c: PortMap(f, s, o) for c, (f, s, o) in meta.get("ports", {}).items()}
        contract_of[name] = {pm.fmu_name: c for c, pm in ports.items()}
        steady = tuple(meta["steady_state"]) if meta.get("steady_state") else None
        components.append(Component(name, fmu, params[name], ports, steady, meta.get("isolation")))
    connections = []
    conns_el = system_el.find(q("ssd", "Connections"))
    for i, c in enumerate(conns_el if conns_el is not None else [], start=1):
        where = f"{label}: <ssd:Connection> #{i}"
        ends = [c.get(a) for a in ("startElement", "startConnector", "endElement", "endConnector")]
        if not ends[0] or not ends[2]:
            raise SspError(f"{where}: connections to the system's own connectors are not supported "
                           "(startElement and endElement are required)")
        for e, label_ in ((ends[0], "startElement"), (ends[2], "endElement")):
            if e not in sources:
                raise SspError(f"{where}: {label_} {e!r} is not a component of the system")
        factor, offset = 1.0, 0.0
        for child in c:
            if child.tag == q("ssc", "LinearTransformation"):
                factor = float(child.get("factor", "1"))
                offset = float(child.get("offset", "0"))
                if not (math.isfinite(factor) and math.isfinite(offset)):
                    raise SspError(f"{where}: <ssc:LinearTransformation> needs finite factor and "
                                   "offset")
            elif child.tag in REFUSED:
                raise SspError(f"{where}: <{_local(child.tag)}>: {REFUSED[child.tag]}")
        src = f"{ends[0]}.{contract_of[ends[0]].get(ends[1], ends[1])}"
        tgt = f"{ends[2]}.{contract_of[ends[2]].get(ends[3], ends[3])}"
        connections.append(Connection(src, tgt, factor, offset, fmu_units=True))
    events = tuple(Event(float(t), target, float(v)) for t, target, v in (gs or {}).get("events", []))
    system = System(tuple(components), tuple(connections), events, _options(options, label))
    scenario_raw = None
    if gs and gs.get("scenario"):
        scenario_file = folder / gs["scenario"]
        if scenario_file.is_file():
            scenario_raw = json.loads(scenario_file.read_text(encoding="utf-8"))
    notes = [] if gs else [f"{label}: no GridSync annotation: contract port names, events and "
                           "verdicts are not available; the FMUs' own variable names are used"]
    return SspStudy(path, root.get("name") or path.stem, system,
                    tuple((gs or {}).get("converters", ())), scenario_raw, notes, tmp)
