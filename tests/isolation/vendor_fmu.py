"""Vendor-like FMUs for the isolation tests and benchmark: a hand-written FMI 2.0 co-simulation
binary (`acme_converter.c`, not built by the GridSync exporter) zipped with its model
description; and generic scenarios around them."""
from __future__ import annotations

import zipfile
from pathlib import Path

from harness.cbuild import build

SOURCE = Path(__file__).with_name("acme_converter.c")
IDENTIFIER = "AcmeConverter"

_VARIABLES = [  # name, causality, variability, start
    ("u", "input", "continuous", 0.0),
    ("y", "output", "continuous", None),
    ("z", "output", "continuous", None),
    ("T", "parameter", "fixed", 0.01),
    ("crash_at", "parameter", "fixed", -1.0),
    ("hang_at", "parameter", "fixed", -1.0),
    ("error_at", "parameter", "fixed", -1.0),
    ("k", "parameter", "fixed", 2.0),
    ("exit_at", "parameter", "fixed", -1.0),
    ("get_error_at", "parameter", "fixed", -1.0),
    ("get_crash_at", "parameter", "fixed", -1.0),
    ("k_at", "parameter", "fixed", -1.0),
    ("k_after", "parameter", "fixed", 2.0),
]


def model_description(once: bool) -> str:
    rows = []
    for vr, (name, causality, variability, start) in enumerate(_VARIABLES):
        initial = ' initial="exact"' if causality == "output" else ""
        real = f'<Real start="{start!r}"/>' if start is not None else "<Real/>"
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
                    f'variability="{variability}"{initial}>{real}</ScalarVariable>')
    rows.append('    <ScalarVariable name="mode" valueReference="0" causality="parameter" '
                'variability="tunable"><Integer start="0"/></ScalarVariable>')
    rows.append('    <ScalarVariable name="enable" valueReference="0" causality="parameter" '
                'variability="tunable"><Boolean start="false"/></ScalarVariable>')
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="AcmeConverter" guid="{{acme-0001}}"
  generationTool="Acme FMU SDK 1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{IDENTIFIER}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="{'true' if once else 'false'}"/>
  <LogCategories><Category name="logStatusError"/></LogCategories>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies="1"/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def build_vendor_fmu(path: Path, *, once: bool = False, substeps: int = 10) -> Path:
    """Acme's converter FMU at `path` (binary compiled with the system compiler, cached);
    `substeps`: Euler substeps per step (another count is another binary, costlier per step)."""
    source = (("#define ACME_ONCE 1\n" if once else "")
              + (f"#define ACME_SUBSTEPS {substeps}\n" if substeps != 10 else "") + SOURCE.read_text())
    name = "test-acme-converter" + ("-once" if once else "") + (
        f"-{substeps}" if substeps != 10 else "")
    binary = build(name, {"acme_converter.c": source})
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", model_description(once))
        zf.write(binary, f"binaries/linux64/{IDENTIFIER}.so")
    return path


def scenario(folder: Path, fmu: Path, *, instances: dict[str, dict] | None = None,
             simulation: str = "") -> Path:
    """A generic scenario: acme instances (name -> parameters), each driven by a step of its
    input u from 0 to 1 at t = 0.1 s, run to 1 s in steps of 1 ms."""
    instances = instances or {"acme1": {}}
    text = []
    for name, params in instances.items():
        params = {"u": 0.0, **params}
        body = ", ".join(f"{k} = {v!r}" for k, v in params.items())
        text.append(f'[[components]]\nname = "{name}"\nfmu = "{fmu}"\nparameters = {{ {body} }}\n')
        text.append(f'[[events]]\ntime = 0.1\ntarget = "{name}.u"\nvalue = 1.0\n')
    text.append(f"[simulation]\nstop = 1.0\nstep = 1e-3\n{simulation}\n")
    path = folder / "scenario.toml"
    path.write_text("\n".join(text))
    return path
