"""Reading SSPs: every SSP feature GridSync does not run is refused with its element named, exit
status 2; and a hand-written SSP without GridSync's annotation runs with its own variable names."""
import re
import shutil
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from harness.cli import main
from harness.ssp.read import read_ssp

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ssp")
    archive = folder / "case_a.ssp"
    assert main(["ssp", "export", str(ROOT / "scenarios" / "case_a_srf.toml"), "-o", str(archive)]) == 0
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(folder / "base")
    return folder / "base"


def variant(tmp_path, base, edit):
    folder = tmp_path / "variant"
    shutil.copytree(base, folder)
    ssd = folder / "SystemStructure.ssd"
    text = edit(ssd.read_text())
    ssd.write_text(text)
    return folder


ELEMENTS_END = "</ssd:Elements>"
FIRST_CONNECTION_END = "</ssd:Connection>"
REFUSALS = [
    ("nested system", lambda t: t.replace(ELEMENTS_END, '<ssd:System name="sub"/>' + ELEMENTS_END, 1),
     r"<ssd:System 'sub'>: nested systems"),
    ("signal dictionary", lambda t: t.replace(ELEMENTS_END, '<ssd:SignalDictionaryReference name="d" '
                                              'dictionary="D"><ssd:Connectors/></ssd:SignalDictionaryReference>'
                                              + ELEMENTS_END, 1),
     r"<ssd:SignalDictionaryReference 'd'>: signal dictionary references"),
    ("parameter mapping", lambda t: t.replace("</ssd:ParameterBinding>",
                                              '<ssd:ParameterMapping source="m.ssm"/></ssd:ParameterBinding>', 1),
     r"<ssd:ParameterMapping>: parameter mappings are not supported"),
    ("map transformation", lambda t: t.replace('endConnector="i_re[1]" suppressUnitConversion="true" />',
                                               'endConnector="i_re[1]" suppressUnitConversion="true">'
                                               '<ssc:MapTransformation name="e"/></ssd:Connection>', 1),
     r"<ssc:MapTransformation 'e'>: enumeration map"),
    ("system connectors", lambda t: t.replace("<ssd:Elements>", "<ssd:Connectors><ssd:Connector "
                                              'name="x" kind="input"><ssc:Real/></ssd:Connector>'
                                              "</ssd:Connectors><ssd:Elements>", 1),
     r"system-level connectors are not supported"),
    ("other component type", lambda t: t.replace('source="resources/Grid.fmu" type="application/x-fmu-sharedlibrary"',
                                                 'source="resources/Grid.fmu" type="application/x-ssp-definition"', 1),
     r"<ssd:Component 'grid'>: type 'application/x-ssp-definition' is not supported"),
    ("model exchange", lambda t: t.replace('source="resources/Grid.fmu"',
                                           'source="resources/Grid.fmu" implementation="ModelExchange"', 1),
     r"implementation 'ModelExchange': GridSync runs FMUs as co-simulation"),
    ("string parameter", lambda t: t.replace('<ssv:Real value="0.1" />', '<ssv:String value="x" />', 1),
     r"parameter 'R': <ssv:String> for a connector of type ssc:Real; give <ssv:Real value=...>"),
    ("system connection", lambda t: re.sub(r'startElement="network" ', "", t, count=1),
     r"connections to the system's own connectors are not supported"),
    ("unknown element", lambda t: t.replace('startElement="network"', 'startElement="netwrk"', 1),
     r"startElement 'netwrk' is not a component"),
    ("missing FMU", lambda t: t.replace('source="resources/Grid.fmu"', 'source="resources/Grd.fmu"', 1),
     r"source 'resources/Grd.fmu' not found in the SSP"),
    ("bad value", lambda t: t.replace('<ssv:Real value="0.1" />', '<ssv:Real value="zero" />', 1),
     r"<ssv:Real value='zero'> is not a valid Real"),
    ("SSP 2.0", lambda t: t.replace('version="1.0" name="Case A', 'version="2.0" name="Case A', 1),
     r"SSP version '2.0'; GridSync reads SSP 1.0"),
    ("no step", lambda t: re.sub(r"<ssd:DefaultExperiment[^>]*>.*?</ssd:DefaultExperiment>",
                                 '<ssd:DefaultExperiment startTime="0.0" stopTime="1.2"/>',
                                 re.sub(r"\"step\": [^,\n]*,\s*", "", t), flags=re.S),
     r"no communication step: .*--set simulation.step"),
]


@pytest.mark.parametrize("name,edit,message", REFUSALS, ids=[r[0] for r in REFUSALS])
def test_refused_with_its_element_named(tmp_path, unpacked, capsys, name, edit, message):
    folder = variant(tmp_path, unpacked, edit)
    assert main(["run", str(folder), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert str(folder) in err                         # the file is named
    assert not (tmp_path / "out").exists()           # nothing was half-written


def test_not_an_archive(tmp_path, capsys):
    bad = tmp_path / "x.ssp"
    bad.write_bytes(b"not a zip")
    assert main(["run", str(bad), "--quiet"]) == 2
    assert "not an SSP archive (not a zip file)" in capsys.readouterr().err
    empty = tmp_path / "empty.ssp"
    with zipfile.ZipFile(empty, "w") as zf:
        zf.writestr("readme.txt", "x")
    assert main(["run", str(empty), "--quiet"]) == 2
    assert "has no SystemStructure.ssd at its root" in capsys.readouterr().err


def test_ssv_file_and_foreign_ssp_without_annotation(tmp_path, unpacked):
    """A system written by another tool: no GridSync annotation, a parameter set in an .ssv
    file. It runs with GridSync's default options and the FMUs' own names; no verdicts."""
    def edit(text):
        text = re.sub(r"<ssd:Annotations>\s*<ssc:Annotation type=\"org.gridsync.system\">.*?"
                      r"</ssd:Annotations>", "", text, flags=re.S)
        return text.replace('<ssv:Real value="0.1" />', '<ssv:Real value="0.2" />', 1)
    folder = variant(tmp_path, unpacked, edit)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    inline = re.search(r"<ssd:ParameterValues>\s*(<ssv:ParameterSet.*?</ssv:ParameterSet>)\s*"
                       r"</ssd:ParameterValues>", text, flags=re.S)
    (folder / "grid.ssv").write_text('<?xml version="1.0"?>\n' + inline.group(1).replace(
        "<ssv:ParameterSet", '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
        'SystemStructureParameterValues"', 1))
    ssd.write_text(text.replace(inline.group(0), "", 1).replace(
        "<ssd:ParameterBinding>", '<ssd:ParameterBinding source="grid.ssv">', 1))
    study = read_ssp(folder)
    assert study.notes and "no GridSync annotation" in study.notes[0]
    grid = next(c for c in study.system.components if c.name == "grid")
    assert grid.parameters["R"] == 0.2 and grid.parameters["X"] == 0.3
    assert study.system.options.coupling == "gauss-seidel" and study.system.options.step == 50e-6
    assert main(["run", str(folder), "--out", str(tmp_path / "out"), "--quiet",
                 "--set", "simulation.stop=0.05"]) == 0
    df = pd.read_csv(tmp_path / "out" / "results.csv")
    assert "vsc1.f_pll" in df.columns and abs(df["vsc1.f_pll"].iloc[-1] - 50) < 1.0
