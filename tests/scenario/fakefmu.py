"""Minimal FMU archives for front-end checks: a modelDescription.xml and a placeholder binary.

Enough for everything that reads model descriptions (variables, causality, units, FMI version,
co-simulation, platform binary); nothing here can be instantiated.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr


def fake_fmu(path: Path, variables: list[tuple], *, fmi_version: str = "2.0",
             cosim: bool = True, binary: bool = True, identifier: str = "m") -> Path:
    """variables: (name, causality[, variability[, unit[, type]]]) tuples."""
    rows, outputs = [], []
    for i, spec in enumerate(variables, start=1):
        name, causality = spec[0], spec[1]
        variability = spec[2] if len(spec) > 2 and spec[2] else (
            "fixed" if causality == "parameter" else "continuous")
        unit = spec[3] if len(spec) > 3 else None
        typ = spec[4] if len(spec) > 4 else "Real"
        start = ' start="0"' if causality in ("input", "parameter") else ""
        unit_attr = f" unit={quoteattr(unit)}" if unit and typ == "Real" else ""
        rows.append(f'    <ScalarVariable name={quoteattr(name)} valueReference="{i}" '
                    f'causality="{causality}" variability="{variability}">'
                    f"<{typ}{start}{unit_attr}/></ScalarVariable>")
        if causality == "output":
            outputs.append(f'      <Unknown index="{i}"/>')
    cs = f'  <CoSimulation modelIdentifier="{identifier}"/>\n' if cosim else \
        f'  <ModelExchange modelIdentifier="{identifier}"/>\n'
    xml = (f'<?xml version="1.0" encoding="UTF-8"?>\n'
           f'<fmiModelDescription fmiVersion="{fmi_version}" modelName="{identifier}" '
           f'guid="{{00000000-0000-0000-0000-000000000000}}" variableNamingConvention="structured">\n'
           f"{cs}  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n"
           "  <ModelStructure>\n    <Outputs>\n" + "\n".join(outputs) +
           "\n    </Outputs>\n  </ModelStructure>\n</fmiModelDescription>\n")
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", xml)
        if binary:
            zf.writestr(f"binaries/linux64/{identifier}.so", b"")
    return path


def grid_fmu(path: Path) -> Path:
    return fake_fmu(path, [(n, "parameter") for n in (
        "U_pre", "R", "X", "t_fault", "t_clear", "U_fault", "phase_jump", "R_fault", "X_fault",
        "df")] + [("Z_change", "parameter", None, None, "Boolean"),
                  ("i_re", "input"), ("i_im", "input"), ("u_re", "output"), ("u_im", "output")])


def network_fmu(path: Path, n: int) -> Path:
    """The reference network's interface with one bus per converter (topology structural)."""
    vs = []
    for k in range(1, n + 1):
        vs += [(f"{p}[{k}]", "parameter") for p in ("Rb", "Xb", "Rt", "Xt")]
    vs += [("u0_re", "input"), ("u0_im", "input")]
    vs += [(f"i_{p}[{k}]", "input") for k in range(1, n + 1) for p in ("re", "im")]
    vs += [(f"u_{p}[{k}]", "output") for k in range(1, n + 1) for p in ("re", "im")]
    vs += [("i0_re", "output"), ("i0_im", "output")]
    return fake_fmu(path, vs)


VSC_PARAMETERS = ("kp", "ki", "delta0", "x0", "f_nom", "id_normal", "iq_normal", "id_fault",
                  "iq_fault", "I_max", "Tc")
VSC_MONITORS = ("f_pll", "delta", "u_d", "u_q", "u_mag", "i_d", "i_q", "frt", "a_hat", "ffc_on")


def vsc_fmu(path: Path, rename: dict[str, str] | None = None, units: dict[str, str] | None = None,
            drop: tuple[str, ...] = ()) -> Path:
    rename, units = rename or {}, units or {}
    vs = [(rename.get(p, p), "parameter") for p in VSC_PARAMETERS if p not in drop]
    vs += [("sync_method", "parameter", None, None, "Integer")]
    vs += [(rename.get(p, p), "input", None, units.get(p)) for p in ("u_re", "u_im") if p not in drop]
    vs += [(rename.get(p, p), "output", None, units.get(p))
           for p in ("i_re", "i_im", *VSC_MONITORS) if p not in drop]
    return fake_fmu(path, vs)
