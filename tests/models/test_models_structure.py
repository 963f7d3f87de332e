"""The committed FMUs are valid FMI 2.0 and state the direct feedthrough of DESIGN section 3."""
from __future__ import annotations

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from models_fmu import COMMITTED, FMUS

VSC_MONITORS_ON_U = ("f_pll", "u_d", "u_q", "u_mag")     # computed from the terminal voltage
VSC_MONITORS_STATE = ("delta", "i_d", "i_q", "frt", "a_hat", "ffc_on")


def expected_dependencies(fmu: str, n: int | None = None) -> dict[str, set[str]]:
    if fmu == "Grid.fmu":
        i = {"i_re", "i_im"}
        return {"u_re": i, "u_im": i, "e_re": set(), "e_im": set()}
    if fmu == "VSC.fmu":
        u = {"u_re", "u_im"}
        deps = {"i_re": set(), "i_im": set()}
        deps.update({m: u for m in VSC_MONITORS_ON_U})
        deps.update({m: set() for m in VSC_MONITORS_STATE})
        return deps
    # DESIGN: i0 on the i only (componentwise), listed exactly; u[k] and the bus voltages
    # ub[m] on u0 and (nearly) all i: declared with the FMI 2.0 default, every input (None)
    deps = {f"i0_{p}": {f"i_{p}[{k}]" for k in range(1, n + 1)} for p in ("re", "im")}
    for k in range(1, n + 1):
        for p in ("re", "im"):
            deps[f"u_{p}[{k}]"] = None
            deps[f"ub_{p}[{k}]"] = None
    return deps


@pytest.mark.parametrize("fmu", COMMITTED)
def test_validates(fmu):
    assert validate_fmu(str(FMUS / fmu)) == []


@pytest.mark.parametrize("fmu, n", [("Grid.fmu", None), ("VSC.fmu", None),
                                    ("CollectorNetwork_N1.fmu", 1), ("CollectorNetwork_N2.fmu", 2)])
def test_feedthrough_is_exactly_the_port_contract(fmu, n):
    md = read_model_description(str(FMUS / fmu))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    got = {}
    for unknown in md.outputs:
        # an absent dependencies attribute means "depends on every input" (FMI 2.0, 2.2.8)
        got[unknown.variable.name] = None if unknown.dependencies is None else \
            {d.name for d in unknown.dependencies if d.name in inputs}
    assert got == expected_dependencies(fmu, n)


@pytest.mark.parametrize("fmu", COMMITTED)
def test_every_parameter_has_a_description_and_reals_a_unit(fmu):
    md = read_model_description(str(FMUS / fmu))
    for v in md.modelVariables:
        if v.causality in ("parameter", "input", "output"):
            assert v.description, f"{fmu}: {v.name} has no description"
        if v.causality == "parameter" and v.type == "Real":
            assert v.unit or v.declaredType is not None, f"{fmu}: parameter {v.name} has no unit"


def test_vsc_ports():
    md = read_model_description(str(FMUS / "VSC.fmu"))
    by_causality = {}
    for v in md.modelVariables:
        by_causality.setdefault(v.causality, set()).add(v.name)
        if v.causality in ("input", "output"):
            assert v.type == "Real", v.name
    assert by_causality["input"] == {"u_re", "u_im"}
    assert by_causality["output"] == {"i_re", "i_im", *VSC_MONITORS_ON_U, *VSC_MONITORS_STATE}


@pytest.mark.parametrize("fmu", COMMITTED)
def test_readme_documents_every_parameter(fmu):
    readme = (FMUS / "README.md").read_text(encoding="utf-8")
    md = read_model_description(str(FMUS / fmu))
    for v in md.modelVariables:
        if v.causality in ("parameter", "calculatedParameter", "input", "output"):
            name = v.name.split("[")[0]
            assert f"`{name}" in readme, f"fmus/README.md does not document {fmu}: {name}"
