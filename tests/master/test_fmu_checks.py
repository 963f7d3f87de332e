"""FMU checks: clear errors for FMUs the master cannot run; one extraction per FMU file."""
from __future__ import annotations

import zipfile

import pytest

from harness.fmu import FmuArchive, FmuCheckError, FmuStore, UnknownVariableError
from harness.master.engine import Master
from harness.master.system import Component, Connection, Options, System


def rewrite(src, dst, edit):
    """Copy FMU `src` to `dst`, passing each (name, bytes) through `edit` (None drops it)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            out = edit(item.filename, zin.read(item.filename))
            if out is not None:
                zout.writestr(out[0], out[1])
    return dst


def edit_description(fn):
    return lambda name, data: (name, fn(data.decode()).encode() if name == "modelDescription.xml"
                               else data)


@pytest.mark.parametrize("version", ["1.0", "4.0"])
def test_other_fmi_versions_are_refused(fmu, tmp_path, version):
    bad = rewrite(fmu("Gain"), tmp_path / "Gain.fmu", edit_description(
        lambda x: x.replace('fmiVersion="2.0"', f'fmiVersion="{version}"')))
    with pytest.raises(FmuCheckError, match=rf"FMI version {version}; the master runs FMI 2.0 "
                                            "and FMI 3.0"):
        FmuArchive(bad)


def test_model_exchange_only_is_refused(fmu, tmp_path):
    def to_me(xml):
        return xml.replace("<CoSimulation", "<ModelExchange").replace("</CoSimulation>",
                                                                     "</ModelExchange>")
    bad = rewrite(fmu("Gain"), tmp_path / "Gain.fmu", edit_description(to_me))
    with pytest.raises(FmuCheckError, match="model-exchange only FMU"):
        FmuArchive(bad)


def test_missing_linux64_binary_is_refused(fmu, tmp_path):
    def move(name, data):
        if name.startswith("binaries/linux64/"):
            return name.replace("linux64", "win64").replace(".so", ".dll"), data
        return name, data
    bad = rewrite(fmu("Gain"), tmp_path / "Gain.fmu", move)
    with pytest.raises(FmuCheckError, match=r"no linux64 binary \(binaries/linux64/Gain.so missing; "
                                            r"binaries for: win64\); it has sources/"):
        FmuArchive(bad)


def test_missing_and_non_fmu_files(tmp_path):
    with pytest.raises(FmuCheckError, match="FMU file not found"):
        FmuArchive(tmp_path / "nothing.fmu")
    (tmp_path / "text.fmu").write_text("not a zip")
    with pytest.raises(FmuCheckError, match="not a zip archive"):
        FmuArchive(tmp_path / "text.fmu")


def test_unknown_variable_suggests_close_names(fmu):
    system = System((Component("g1", fmu("Gain")), Component("g2", fmu("Gain"))),
                    (Connection("g1.yy", "g2.u"),), options=Options(initialization="none"))
    with pytest.raises(UnknownVariableError, match=r"connection #1 \(g1.yy -> g2.u\).*no output "
                                                   r"named 'yy'; did you mean 'y'\?"):
        Master(system)


def test_instances_share_one_extraction(fmu):
    store = FmuStore()
    a, b = store.open(fmu("Gain")), store.open(fmu("Gain"))
    assert a is b
    folder = a.unzip_dir
    assert folder.is_dir()
    store.close()
    assert not folder.exists()


def test_master_removes_the_extracted_files(fmu, recorder):
    master = Master(System((Component("g1", fmu("Gain")), Component("g2", fmu("Gain"))),
                           (Connection("g1.y", "g2.u"),),
                           options=Options(stop=0.1, step=0.05, initialization="none")))
    archives = {u.archive.unzip_dir for u in master._units.values()}
    assert len(archives) == 1
    master.run(recorder)
    assert not next(iter(archives)).exists()


def test_output_dependencies_from_model_structure(fmu, tmp_path):
    import re

    assert FmuArchive(fmu("Gain")).output_dependencies == {"y": ("u", "w")}
    assert FmuArchive(fmu("Integrator")).output_dependencies == {"x": ()}
    # an Unknown without the dependencies attribute may depend on every input (FMI 2.0)
    absent = rewrite(fmu("Integrator"), tmp_path / "Integrator.fmu", edit_description(
        lambda xml: re.sub(r'(<Outputs>\s*<Unknown index="\d+")\s+dependencies="[^"]*"', r"\1", xml)))
    archive = FmuArchive(absent)
    assert archive.output_dependencies == {"x": ("w",)}
    assert archive.depends_on_every_input == {"x"}
    assert FmuArchive(fmu("Gain")).depends_on_every_input == frozenset()


def test_network_voltages_depend_on_every_input_by_the_fmi_default():
    from pathlib import Path

    net = FmuArchive(Path(__file__).parents[2] / "fmus" / "CollectorNetwork_N2.fmu")
    voltages = {f"{v}_{p}[{k}]" for v in ("u", "ub") for p in ("re", "im") for k in (1, 2)}
    assert net.depends_on_every_input == voltages
    # one shared tuple of the inputs, not a copy per output
    assert len({id(net.output_dependencies[o]) for o in voltages}) == 1
    assert net.output_dependencies["i0_re"] == ("i_re[1]", "i_re[2]")
