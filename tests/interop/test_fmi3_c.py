"""A hand-written FMI 3.0 FMU in C (tests/interop/models/fmi3_integrator.c) as a `[[components]]`
entry: Float64, Int32 and Boolean through the adapter, in this process and in a host process
of its own (the adapter copy is what the host loads), with the same results."""
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.cbuild import build
from harness.cli import main

SOURCE = Path(__file__).parent / "models" / "fmi3_integrator.c"
MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Integrator3" instantiationToken="{{f3-test}}"
                     generationTool="hand-written test FMU">
  <CoSimulation modelIdentifier="Integrator3" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="2"/>
    <Boolean name="negate" valueReference="2" causality="parameter" variability="fixed" start="false"/>
    <Float64 name="u" valueReference="3" causality="input" start="0"/>
    <Float64 name="y" valueReference="4" causality="output"/>
    <Float64 name="x" valueReference="5" causality="output" initial="exact" start="0"/>
    <Int32 name="steps" valueReference="6" causality="output" initial="exact" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="4" dependencies="3"/>
    <Output valueReference="5" dependencies=""/>
    <Output valueReference="6" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
"""


@pytest.fixture(scope="module")
def integrator3(tmp_path_factory):
    binary = build("fmi3_integrator", {"fmi3_integrator.c": SOURCE.read_text()})
    path = tmp_path_factory.mktemp("fmi3") / "Integrator3.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", MD)
        zf.write(binary, "binaries/x86_64-linux/Integrator3.so")
    return path


def scenario(folder: Path, fmu: Path, isolation: str) -> Path:
    path = folder / f"{isolation}.toml"
    path.write_text(f"""
[[components]]
name = "src"
fmu = "{fmu.as_posix()}"
isolation = "{isolation}"
parameters = {{ k = 3.0, negate = true, u = 0.0 }}

[[components]]
name = "int"
fmu = "{fmu.as_posix()}"
isolation = "{isolation}"

[[connections]]
from = "src.y"
to = "int.u"

[[events]]
time = 0.25
target = "src.u"
value = 1.0

[simulation]
stop = 0.5
step = 0.05
initialization = "none"
""")
    return path


@pytest.mark.parametrize("isolation", ["none", "process"])
def test_fmi3_c_fmu_runs_here_and_in_its_own_process(tmp_path, integrator3, isolation):
    out = tmp_path / isolation
    assert main(["run", str(scenario(tmp_path, integrator3, isolation)), "--out", str(out),
                 "--quiet"]) == 0
    df = pd.read_csv(out / "results.csv")
    t = df["time"].to_numpy()
    # src.u = 1 from 0.25 s (event), src.y = -3 u (Boolean negate, Float64 k), int.x = integral
    # of src.y with the input held over each step: exact on the step grid
    np.testing.assert_allclose(df["src.y"], np.where(t >= 0.25 - 1e-12, -3.0, 0.0))
    np.testing.assert_allclose(df["int.x"], -3.0 * np.clip(t - 0.25, 0, None), atol=1e-12)
    assert list(df["int.steps"]) == list(range(len(t)))          # Int32 through the adapter


def test_isolated_and_in_process_fmi3_runs_are_identical(tmp_path, integrator3):
    for isolation in ("none", "process"):
        assert main(["run", str(scenario(tmp_path, integrator3, isolation)),
                     "--out", str(tmp_path / isolation), "--quiet"]) == 0
    assert ((tmp_path / "none" / "results.csv").read_bytes()
            == (tmp_path / "process" / "results.csv").read_bytes())
