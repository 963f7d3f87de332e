"""`cosim ssp export`: the archive's layout, an SSD shaped as the SSP 1.0 schema requires, and a
round trip TOML -> SSP -> `cosim run` that repeats the original run bit for bit."""
import json
import shutil
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pandas as pd
import pytest
from fmpy.model_description import read_model_description

from harness.cli import main
from harness.ssp.common import GRIDSYNC_ANNOTATION, q

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
CONNECTOR_KINDS = {"input", "output", "inout", "parameter", "calculatedParameter"}
TYPES = {q("ssc", t) for t in ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")}


def export(tmp_path, scenario, *overrides, name="study.ssp"):
    target = tmp_path / name
    args = ["ssp", "export", str(scenario), "-o", str(target)]
    for o in overrides:
        args += ["--set", o]
    assert main(args) == 0
    return target


def ssd_of(archive: Path) -> ET.Element:
    with zipfile.ZipFile(archive) as zf:
        return ET.fromstring(zf.read("SystemStructure.ssd"))


def children(el, *names):
    return [c for c in el if c.tag in {q(*n.split(":")) for n in names}]


def check_schema_shape(root: ET.Element, members: set[str]) -> None:
    """The parts of SystemStructureDescription.xsd (SSP 1.0) a GridSync archive uses: element
    order in each sequence, required attributes, one type per connector, connections between
    existing connectors of existing components, units declared where they are used."""
    assert root.tag == q("ssd", "SystemStructureDescription")
    assert root.get("version") == "1.0" and root.get("name")
    order = [c.tag for c in root]
    allowed = [q("ssd", t) for t in ("System", "Enumerations", "Units", "DefaultExperiment",
                                     "Annotations")]
    assert order == [t for t in allowed if t in order] and order[0] == q("ssd", "System")
    system = root.find(q("ssd", "System"))
    assert system.get("name")
    sys_order = [c.tag for c in system]
    assert sys_order == [t for t in (q("ssd", "Connectors"), q("ssd", "Elements"),
                                     q("ssd", "Connections"), q("ssd", "Annotations"))
                         if t in sys_order]
    declared_units = {u.get("name") for u in root.iter(q("ssc", "Unit"))}
    for u in root.iter(q("ssc", "Unit")):
        assert len(children(u, "ssc:BaseUnit")) == 1
    connectors = {}
    for comp in system.find(q("ssd", "Elements")):
        assert comp.tag == q("ssd", "Component")
        name, source = comp.get("name"), comp.get("source")
        assert name and source in members and source.endswith(".fmu")
        assert comp.get("type", "application/x-fmu-sharedlibrary") == "application/x-fmu-sharedlibrary"
        tags = [c.tag for c in comp]
        assert tags == [t for t in (q("ssd", "Connectors"), q("ssd", "ElementGeometry"),
                                    q("ssd", "ParameterBindings"), q("ssd", "Annotations"))
                        if t in tags]
        kinds = {}
        for con in comp.find(q("ssd", "Connectors")):
            assert con.get("name") and con.get("kind") in CONNECTOR_KINDS
            typed = [c for c in con if c.tag in TYPES]
            assert len(typed) == 1
            if typed[0].get("unit") is not None:
                assert typed[0].get("unit") in declared_units
            kinds[con.get("name")] = con.get("kind")
        connectors[name] = kinds
        for binding in comp.iter(q("ssd", "ParameterBinding")):
            values = binding.find(q("ssd", "ParameterValues"))
            pset = values.find(q("ssv", "ParameterSet"))
            assert pset.get("version") == "1.0" and pset.get("name")
            for p in pset.find(q("ssv", "Parameters")):
                assert p.get("name") in kinds and kinds[p.get("name")] == "parameter"
                assert len(list(p)) == 1 and list(p)[0].get("value") is not None
    for c in system.find(q("ssd", "Connections")):
        start, end = c.get("startElement"), c.get("endElement")
        assert connectors[start][c.get("startConnector")] == "output"
        assert connectors[end][c.get("endConnector")] == "input"
        for lt in c.iter(q("ssc", "LinearTransformation")):
            float(lt.get("factor", "1")), float(lt.get("offset", "0"))
    exp = root.find(q("ssd", "DefaultExperiment"))
    assert float(exp.get("startTime")) < float(exp.get("stopTime"))


def test_archive_layout_and_schema_shape(tmp_path):
    archive = export(tmp_path, SCENARIOS / "case_b_srf.toml")
    with zipfile.ZipFile(archive) as zf:
        members = set(zf.namelist())
        assert "SystemStructure.ssd" in members
        fmus = sorted(m for m in members if m.endswith(".fmu"))
        assert fmus == ["resources/CollectorNetwork_N2.fmu", "resources/Grid.fmu", "resources/VSC.fmu"]
        zf.extractall(tmp_path / "x")
    for fmu in fmus:                               # every resource is a whole, readable FMU
        md = read_model_description(str(tmp_path / "x" / fmu))
        assert md.fmiVersion == "2.0" and md.coSimulation is not None
    root = ssd_of(archive)
    check_schema_shape(root, members)
    system = root.find(q("ssd", "System"))
    assert [c.get("name") for c in system.find(q("ssd", "Elements"))] == ["grid", "network", "vsc1", "vsc2"]
    # one VSC.fmu for both converters, eight converter connections plus four at the grid
    assert len(system.find(q("ssd", "Connections"))) == 12
    exp = root.find(q("ssd", "DefaultExperiment"))
    assert float(exp.get("stopTime")) == 1.2
    step = next(root.iter("{http://opensimulationplatform.com/SSP/OSPAnnotations}FixedStepAlgorithm"))
    assert float(step.get("baseStepSize")) == 50e-6


def test_steady_state_delta0_is_bound_solved(tmp_path):
    """Another master starts in the same steady state: the bound delta0 is the solved one (u_q =
    0 through the FMUs); GridSync's own first guess stays in the annotation."""
    archive = export(tmp_path, SCENARIOS / "case_b_srf.toml")
    out = tmp_path / "toml"
    assert main(["run", str(SCENARIOS / "case_b_srf.toml"), "--out", str(out), "--quiet",
                 "--set", "simulation.stop=0.01"]) == 0
    notes = json.loads((out / "summary.json").read_text())["notes"]
    solved = dict(item.split(" = ") for item in
                  next(n for n in notes if n.startswith("steady state: "))
                  .removeprefix("steady state: ").split(", "))
    root = ssd_of(archive)
    for comp in ("vsc1", "vsc2"):
        el = next(c for c in root.iter(q("ssd", "Component")) if c.get("name") == comp)
        bound = next(p for p in el.iter(q("ssv", "Parameter")) if p.get("name") == "delta0")
        assert float(bound[0].get("value")) == pytest.approx(float(solved[f"{comp}.delta0"]),
                                                             abs=1e-11)
    ann = next(a for a in root.iter(q("ssc", "Annotation")) if a.get("type") == GRIDSYNC_ANNOTATION)
    doc = json.loads(ann[0].text)
    assert set(doc["initial_guess"]) == {"vsc1.delta0", "vsc2.delta0"}


@pytest.mark.parametrize("scenario", ["case_a_ffc.toml", "case_b_srf.toml"])
def test_round_trip_is_bit_identical(tmp_path, scenario):
    archive = export(tmp_path, SCENARIOS / scenario)
    for name, source in (("toml", SCENARIOS / scenario), ("ssp", archive)):
        assert main(["run", str(source), "--out", str(tmp_path / name), "--quiet"]) == 0
    a, b = (tmp_path / "toml" / "results.csv").read_bytes(), (tmp_path / "ssp" / "results.csv").read_bytes()
    assert a == b
    va = json.loads((tmp_path / "toml" / "summary.json").read_text())["verdicts"]
    vb = json.loads((tmp_path / "ssp" / "summary.json").read_text())["verdicts"]
    assert va == vb and va


def test_unpacked_folder_and_overrides(tmp_path):
    archive = export(tmp_path, SCENARIOS / "case_a_srf.toml")
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(folder)
    assert main(["run", str(folder), "--out", str(tmp_path / "a"), "--quiet",
                 "--set", "simulation.stop=0.3", "--set", "vsc1.kp=200.0"]) == 0
    assert main(["run", str(SCENARIOS / "case_a_srf.toml"), "--out", str(tmp_path / "b"), "--quiet",
                 "--set", "simulation.stop=0.3", "--set", "converters.vsc1.kp=200.0"]) == 0
    a, b = (pd.read_csv(tmp_path / p / "results.csv") for p in ("a", "b"))
    assert a.equals(b)


def test_vendor_converter_scaling_becomes_linear_transformations(tmp_path, vendor_scenario):
    """Port scaling and renaming of a vendor FMU in SI units: in the SSD the connections join the
    vendor's own variables with the factor GridSync applies; the round trip stays bit-identical."""
    archive = export(tmp_path, vendor_scenario)
    root = ssd_of(archive)
    factors = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                c.get("endConnector")): float(c.find(q("ssc", "LinearTransformation")).get("factor"))
               for c in root.iter(q("ssd", "Connection"))
               if c.find(q("ssc", "LinearTransformation")) is not None}
    v_base = 563.38
    assert factors[("network", "u_re[1]", "vsc1", "Vt_re")] == pytest.approx(v_base, rel=1e-15)
    i_base = 2e6 / (1.5 * v_base)
    assert factors[("vsc1", "Iout_im", "network", "i_im[1]")] == pytest.approx(1 / i_base, rel=1e-15)
    for name, source in (("toml", vendor_scenario), ("ssp", archive)):
        assert main(["run", str(source), "--out", str(tmp_path / name), "--quiet",
                     "--set", "simulation.stop=0.4"]) == 0
    assert (tmp_path / "toml" / "results.csv").read_bytes() == (tmp_path / "ssp" / "results.csv").read_bytes()


def test_sweep_exports_its_base_case_with_a_note(tmp_path, capsys):
    export(tmp_path, SCENARIOS / "case_a_methods.toml")
    assert "holds the base case" in capsys.readouterr().err
    assert "sweep" not in json.dumps(json.loads(
        zipfile.ZipFile(tmp_path / "study.ssp").read("resources/gridsync/scenario.json")))


def test_bad_scenario_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text((SCENARIOS / "case_a_srf.toml").read_text().replace("[simulation]", "[simulation]\nstpo = 1", 1))
    assert main(["ssp", "export", str(bad), "-o", str(tmp_path / "out.ssp")]) == 2
    assert "stpo" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.ssp")) and not list(tmp_path.glob(".*part"))
    assert main(["ssp", "export", str(SCENARIOS / "case_a_srf.toml"), "-o", str(tmp_path / "out.zip")]) == 2
    assert "ends in .ssp" in capsys.readouterr().err
