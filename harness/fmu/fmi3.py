"""FMI 3.0 co-simulation FMUs, run through the same FMI 2.0 function pointers as every other FMU.

`check_fmi3` says whether an FMI 3.0 FMU can run here; `adapter_library` places a private copy
of the C adapter (`fmi3_adapter.c`, built once with `harness.cbuild`) beside the FMU's binary, so
the master's executors call FMI 2.0 functions whatever version the vendor's tool exported.

What maps and what is refused (FMI 3.0, sections 2.4 and 4):
- Float64, Int32 and Boolean scalars are the FMI 2.0 Real, Integer and Boolean; variables of the
  other numeric types, strings and binaries may exist but not be connected, set or monitored.
- `fmi3DoStep` without early return, event mode or intermediate update: the FMU is instantiated
  with `eventModeUsed = earlyReturnAllowed = false` and no intermediate-update callback, which
  the standard requires every co-simulation FMU to support, so an FMU that offers those
  capabilities runs as a plain co-simulation FMU. An event or early return it reports anyway is
  an error.
- ModelStructure `Output` dependencies (by value reference) order the master's resolution as FMI
  2.0's do; FMI 3.0 co-simulation has no input derivatives, so the master holds the inputs of an
  FMI 3.0 FMU over a step (output derivatives are used where `maxOutputDerivativeOrder` allows).
- Refused by name: Model Exchange or Scheduled Execution only (no `<CoSimulation>`), clocks
  (Clock variables), arrays (variables with `<Dimension>`) on any port or parameter, inputs and
  outputs of types other than Float64/Int32/Boolean, binaries for other platforms only.
"""
from __future__ import annotations

import shutil
import zipfile
from importlib import resources
from pathlib import Path
from xml.etree import ElementTree

from harness.fmu.errors import FmuCheckError

PLATFORM = "x86_64-linux"
#: FMI 3.0 type -> the FMI 2.0 type the master sees
TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String",
         "Enumeration": "Enumeration"}
PORT_CAUSALITIES = ("input", "output", "parameter", "structuralParameter", "calculatedParameter")


def binary_name(identifier: str) -> str:
    return f"binaries/{PLATFORM}/{identifier}.so"


def check_fmi3(path: Path, md) -> None:
    """Refuse what the master cannot run, naming it; `md` is fmpy's model description."""
    if md.coSimulation is None:
        kinds = [k for k, v in (("Model Exchange", md.modelExchange),
                                ("Scheduled Execution", getattr(md, "scheduledExecution", None)))
                 if v is not None]
        raise FmuCheckError(f"{path}: FMI 3.0 {' and '.join(kinds) or 'without an interface'} only "
                            "(no <CoSimulation>); GridSync runs co-simulation FMUs")
    with zipfile.ZipFile(path) as zf:
        root = ElementTree.fromstring(zf.read("modelDescription.xml"))
        names = zf.namelist()
    variables = root.find("ModelVariables")
    for el in (variables if variables is not None else []):
        name, causality = el.get("name"), el.get("causality", "local")
        if el.tag == "Clock":
            raise FmuCheckError(f"{path}: clock {name!r}: FMI 3.0 clocks are not supported "
                                "(GridSync runs co-simulation without clocked partitions)")
        if causality not in PORT_CAUSALITIES:
            continue
        if el.find("Dimension") is not None:
            raise FmuCheckError(f"{path}: {causality} {name!r} is an array (<Dimension>); FMI 3.0 "
                                "arrays are not supported, only scalars")
        if causality in ("input", "output") and el.tag not in ("Float64", "Int32", "Boolean"):
            raise FmuCheckError(f"{path}: {causality} {name!r} is a {el.tag}; FMI 3.0 inputs and "
                                "outputs must be Float64, Int32 or Boolean")
    binary = binary_name(md.coSimulation.modelIdentifier)
    if binary not in names:
        platforms = sorted({n.split("/")[1] for n in names
                            if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[1]})
        have = f"binaries for: {', '.join(platforms)}" if platforms else "no binaries at all"
        raise FmuCheckError(f"{path}: no {PLATFORM} binary ({binary} missing; {have})")


def variable_type(fmi3_type: str) -> str:
    return TYPES.get(fmi3_type, fmi3_type)


def adapter_library(unzip_dir: Path, identifier: str) -> Path:
    """A private copy of the FMI 2.0 -> 3.0 adapter for the FMU unzipped at `unzip_dir`."""
    from harness.cbuild import build

    source = resources.files("harness.fmu").joinpath("fmi3_adapter.c").read_text()
    built = build("fmi3_adapter", {"fmi3_adapter.c": source}, libraries=("-ldl",))
    folder = unzip_dir / "binaries" / "gridsync-fmi2"
    folder.mkdir(parents=True, exist_ok=True)
    copy = folder / f"{identifier}.so"
    shutil.copyfile(built, copy)
    (folder / f"{identifier}.so.target").write_text(
        str((unzip_dir / binary_name(identifier)).resolve()) + "\n")
    return copy
