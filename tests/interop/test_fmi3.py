"""FMI 3.0 co-simulation FMUs wherever FMI 2.0 ones are accepted: `cosim check`, `cosim info`, the
master (through the FMI 2.0 -> 3.0 adapter) and SSP. The vendor converter is built twice from one
Python core, with pythonfmu (FMI 2.0) and pythonfmu3 (FMI 3.0): the twins must give the same run."""
import json
import zipfile
from pathlib import Path

import pandas as pd
import pytest
from interop_models import I_BASE, V_BASE, vendor_scenario

from harness.cli import main
from harness.fmu import FmuArchive, FmuCheckError

PORTS = ["u_re=Vt_re", "u_im=Vt_im", "i_re=I_re", "i_im=I_im"]


def test_check_and_info_take_fmi3(vendor_twins, capsys):
    fmi3 = vendor_twins[1]
    assert main(["check", str(fmi3), "--role", "converter", "--ports", *PORTS,
                 "--v-base", str(V_BASE), "--i-base", str(I_BASE)]) == 0
    out = capsys.readouterr().out
    assert "FMI 3.0, co-simulation" in out and "x86_64-linux binary" in out
    assert "fits the converter role" in out and "u_re -> Vt_re: input, Real" in out
    assert main(["info", str(fmi3)]) == 0
    out = capsys.readouterr().out
    assert "(FMI 3.0)" in out and "Vt_re" in out
    archive = FmuArchive(fmi3)
    try:                                          # FMI 3.0 types and units as the master sees them
        assert archive.variables["Vt_re"].type == "Real" and archive.variables["Vt_re"].unit == "V"
        assert archive.variables["sync_method"].type == "Integer"
        assert archive.output_dependencies["I_re"] == ("Vt_re", "Vt_im")   # not declared: all
        assert not archive.can_interpolate_inputs    # FMI 3.0 CS has no input derivatives
    finally:
        archive.close()


def test_fmi3_converter_runs_case_a_as_its_fmi2_twin(tmp_path, vendor_twins):
    runs = {}
    for fmu in vendor_twins:
        out = tmp_path / fmu.stem
        assert main(["run", str(vendor_scenario(tmp_path, fmu)), "--out", str(out), "--quiet"]) == 0
        runs[fmu.stem] = (pd.read_csv(out / "results.csv"), json.loads((out / "summary.json").read_text()))
    (df2, s2), (df3, s3) = runs["VendorConverter2"], runs["VendorConverter3"]
    assert s2["verdicts"] == s3["verdicts"]
    fault = s3["verdicts"]["vsc1"]["fault"]
    assert fault["verdict"] == "loss of synchronism" and fault["slips"] == 5  # as the reference VSC
    # one Python core, two FMI versions: the adapter passes every value through unchanged
    pd.testing.assert_frame_equal(df2, df3, check_exact=True)
    notes = " ".join(s3["notes"])
    assert "vsc1" in notes and "held" in notes         # inputs held: no input derivatives in FMI 3


def test_fmi3_converter_in_ssp_round_trip(tmp_path, vendor_twins):
    scenario = vendor_scenario(tmp_path, vendor_twins[1], stop=0.3)
    archive = tmp_path / "vendor3.ssp"
    assert main(["ssp", "export", str(scenario), "-o", str(archive)]) == 0
    assert "resources/VendorConverter3.fmu" in zipfile.ZipFile(archive).namelist()
    for name, source in (("toml", scenario), ("ssp", archive)):
        assert main(["run", str(source), "--out", str(tmp_path / name), "--quiet"]) == 0
    assert (tmp_path / "toml" / "results.csv").read_bytes() == (tmp_path / "ssp" / "results.csv").read_bytes()


MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{{0}}">
{interface}
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
{variables}
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/>
  </ModelStructure>
</fmiModelDescription>
"""
CS = '  <CoSimulation modelIdentifier="m"/>'
PLAIN = ('    <Float64 name="u" valueReference="1" causality="input" start="0"/>\n'
         '    <Float64 name="y" valueReference="2" causality="output"/>')
REFUSED = [
    ("model exchange", {"interface": '  <ModelExchange modelIdentifier="m"/>'},
     r"FMI 3.0 Model Exchange only \(no <CoSimulation>\)"),
    ("scheduled execution", {"interface": '  <ScheduledExecution modelIdentifier="m"/>'},
     r"FMI 3.0 Scheduled Execution only \(no <CoSimulation>\)"),
    ("clock", {"variables": PLAIN + '\n    <Clock name="tick" valueReference="3" causality="input" '
                                    'intervalVariability="constant" intervalDecimal="0.1"/>'},
     r"clock 'tick': FMI 3.0 clocks are not supported"),
    ("array", {"variables": '    <Float64 name="u" valueReference="1" causality="input" start="0 0 0">'
                            '<Dimension start="3"/></Float64>\n'
                            '    <Float64 name="y" valueReference="2" causality="output"/>'},
     r"input 'u' is an array \(<Dimension>\); FMI 3.0 arrays are not supported"),
    ("float32 input", {"variables": PLAIN.replace('<Float64 name="u"', '<Float32 name="u"')},
     r"input 'u' is a Float32; FMI 3.0 inputs and outputs must be Float64, Int32 or Boolean"),
    ("no binary", {"binary": None}, r"no x86_64-linux binary \(binaries/x86_64-linux/m.so missing; "
                                    r"binaries for: x86_64-windows\)"),
]


@pytest.mark.parametrize("name,spec,message", REFUSED, ids=[r[0] for r in REFUSED])
def test_unsupported_fmi3_features_refused_by_name(tmp_path, capsys, name, spec, message):
    path = tmp_path / "m.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", MD.format(interface=spec.get("interface", CS),
                                                      variables=spec.get("variables", PLAIN)))
        binary = spec.get("binary", "binaries/x86_64-linux/m.so")
        zf.writestr(binary or "binaries/x86_64-windows/m.dll", b"")
    with pytest.raises(FmuCheckError, match=message):
        FmuArchive(path)
    assert main(["check", str(path), "--role", "converter", "--no-smoke"]) == 2
    err = capsys.readouterr()
    assert str(path) in err.out + err.err
