"""`cosim check FMU --role converter|network|grid [--ports contract=fmu_name ...]`.

Says whether an FMU fits a GridSync role (DESIGN section 3): FMI 2.0, co-simulation, a linux64
binary, the contract's ports after mapping (present, causality, the direct feedthrough the
master's evaluation order needs), the parameters the power-system front end sets, and a short
smoke run (10 ms) on an ideal source. A converter is then probed for its conventions and scaling
(`harness.probe.conventions`) against what is declared on the command line or, with
`--scenario`, in a scenario's converter; `--report DIR` writes its datasheet
(`harness.probe.datasheet`). Exit status 0 when it fits, 1 on a misfit or a mismatch of the
declared conventions, 2 when the FMU or the declaration cannot be read.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from dataclasses import dataclass, field

from harness.errors import UserError
from harness.scenario import reference as ref

SMOKE_TIME = 10e-3          # s
SMOKE_STEP = 50e-6          # s, the scenarios' default communication step

CONVERTER_REQUIRED_PARAMETERS = ("id_normal", "iq_normal", "id_fault", "iq_fault")
CONVERTER_OPTIONAL_PARAMETERS = ("kp", "ki", "sync_method", "delta0", "I_max", "f_nom", "x0")
GRID_PARAMETERS = ("U_pre", "R", "X", "t_fault", "t_clear", "U_fault", "phase_jump", "Z_change",
                   "R_fault", "X_fault", "df")
NETWORK_PARAMETERS = ("Rb", "Xb", "Rt", "Xt")      # the topology is structural (fixed at export)


def add_arguments(parser) -> None:
    parser.add_argument("fmu", help="FMU file")
    parser.add_argument("--role", required=True, choices=("converter", "network", "grid"))
    parser.add_argument("--ports", nargs="*", default=[], metavar="CONTRACT=NAME",
                        help="map contract names to the FMU's (ports and parameters), "
                             "e.g. u_re=Vt_re delta0=theta0")
    parser.add_argument("--v-base", type=float, default=None,
                        help="V at 1 p.u. of the FMU's voltage signals (SI FMUs, smoke run)")
    parser.add_argument("--i-base", type=float, default=None,
                        help="A at 1 p.u. of the FMU's current signals (SI FMUs, smoke run)")
    parser.add_argument("--s-base", type=float, default=None,
                        help="VA: the current base from --v-base as in the scenario's units "
                             "(with --phasor, --voltage)")
    parser.add_argument("--phasor", choices=("peak", "rms"), default=None)
    parser.add_argument("--voltage", choices=("phase-to-neutral", "phase-to-phase"), default=None)
    parser.add_argument("--convention", choices=("generator", "load"), default=None,
                        help="declared direction of the current ports (default generator)")
    parser.add_argument("--conjugate", choices=("true", "false"), default=None,
                        help="declared: the phasor ports carry conjugate phasors")
    parser.add_argument("--parameter-units", nargs="*", default=[], metavar="PARAMETER=UNIT",
                        help="vendor units of reference parameters, e.g. iq_fault=A kp=1/V")
    parser.add_argument("--scenario", type=Path, default=None,
                        help="take the declaration (ports, units, conventions) from this "
                             "scenario's converter that uses the FMU")
    parser.add_argument("--converter", default=None,
                        help="with --scenario: the converter's name (when several use the FMU)")
    parser.add_argument("--report", type=Path, default=None, metavar="DIR",
                        help="converter role: probe it and write its datasheet into DIR "
                             "(<FMU>_datasheet.md, .json, .png), once it fits as declared")
    parser.add_argument("--no-smoke", action="store_true", help="skip the smoke run")
    parser.add_argument("--isolation", choices=("process", "none"), default=None,
                        help="probe the FMU in a process of its own (default for FMUs the GridSync "
                             "exporter did not build) or in this one")
    parser.add_argument("--no-probe", action="store_true",
                        help="skip the conventions and scaling probes")


@dataclass
class Report:
    lines: list[str] = field(default_factory=list)
    misfits: int = 0
    warnings: int = 0
    emt: bool = False                # a converter of the EMT contract

    def ok(self, text: str) -> None:
        self.lines.append(f"  ok    {text}")

    def warn(self, text: str) -> None:
        self.warnings += 1
        self.lines.append(f"  warn  {text}")

    def fail(self, text: str) -> None:
        self.misfits += 1
        self.lines.append(f"  FAIL  {text}")


def run(args) -> int:
    from harness.app.vendor import declaration
    path = Path(args.fmu)
    decl = declaration(args, path)
    v_base, i_base = decl.bases()
    report = check(path, args.role, decl.ports, v_base, i_base, smoke=not args.no_smoke)
    mismatches = 0
    if args.role == "converter" and not report.misfits and not args.no_probe:
        mismatches = probe_emt(report, path, decl) if report.emt else probe(report, path, decl)
    print(f"{args.fmu}: role {args.role}" + (f" ({decl.source})" if decl.source else ""))
    print("\n".join(report.lines))
    if report.misfits:
        if mismatches:
            print(f"the declared conventions or scaling do not match the FMU: {mismatches} "
                  "mismatch(es); fix the keys above")
        else:
            print(f"does not fit the {args.role} role: {report.misfits} problem(s)")
        return 1
    if args.report is not None:
        if args.role != "converter":
            raise UserError("--report: a datasheet is written for the converter role only")
        from harness.app.vendor import write_datasheet
        written = write_datasheet(path, decl, args.report, emt=report.emt)
        print(f"datasheet: {written}")
    extra = f" ({report.warnings} warning(s))" if report.warnings else ""
    print(f"fits the {args.role} role{extra}")
    return 0


def probe(report: Report, path, decl) -> int:
    """Conventions and scaling on an ideal source; the number of mismatches (also misfits)."""
    from harness.app.vendor import infer_declared
    inferred = infer_declared(path, decl)
    if inferred is None:
        report.warn("conventions and scaling not probed: SI ports need --v-base and a current "
                    "base (--i-base or --s-base)")
        return 0
    _report_findings(report, inferred.findings, decl.cli_hint)
    return len(inferred.mismatches)


def probe_emt(report: Report, path, decl) -> int:
    """An EMT converter on an ideal abc source (`harness.probe.emt`): phase sequence, scaling
    and direction; the number of mismatches (also misfits)."""
    from harness.app.vendor import emt_probe
    found = emt_probe(path, decl)
    _report_findings(report, found.findings)
    return len(found.mismatches)


def _report_findings(report: Report, findings, hint=lambda fix: "") -> None:
    """Each probe finding as ok, a warning (not decided) or a failure with its fix (and the
    command-line flag that sets it, `hint`)."""
    for f in findings:
        if f.ok:
            report.ok(f.text)
        elif f.ok is None:
            report.warn(f.text)
        else:
            report.fail(f"{f.text}; fix: {f.fix}" + hint(f.fix))


def _array_size(names) -> int:
    ks = [int(m.group(1)) for n in names if (m := re.fullmatch(r"u_re\[(\d+)\]", n))]
    return max(ks) if ks else 0


def is_emt(role: str, names) -> bool:
    """A converter with the EMT contract's instantaneous ports (`u_a, u_b, u_c` in)."""
    return role == "converter" and all(n in set(names) for n in ref.EMT_CONVERTER_INPUTS)


def contract(role: str, names) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """(inputs, outputs, optional outputs) of a role; the network's N from its `u_re[k]`;
    a converter's ports in the domain its inputs say (phasor or EMT)."""
    if role == "converter":
        ins, outs = ref.converter_ports("emt" if is_emt(role, names) else "phasor")
        return ins, outs, ref.CONVERTER_MONITORS
    if role == "grid":
        return ref.GRID_INPUTS, ref.GRID_OUTPUTS, ()
    n = max(_array_size(names), 1)
    return ref.network_inputs(n), ref.network_outputs(n), ()


def check(path, role: str, ports: dict[str, str], v_base=None, i_base=None,
          smoke: bool = True) -> Report:
    from harness.scenario.verify import read_fmu, unit_of

    report = Report()
    md = read_fmu(path)              # FMI 2.0/3.0, CS, binary: a UserError (exit 2) otherwise
    platform = "x86_64-linux" if md.fmiVersion == "3.0" else "linux64"
    report.ok(f"FMI {md.fmiVersion}, co-simulation (modelIdentifier "
              f"{md.coSimulation.modelIdentifier!r}), {platform} binary")
    variables = {v.name: _as_fmi2(v) if md.fmiVersion == "3.0" else v for v in md.modelVariables}
    fmu_inputs = [n for n, v in variables.items() if v.causality == "input"]
    deps = {n: tuple(fmu_inputs) for n, v in variables.items() if v.causality == "output"}
    for unknown in md.outputs:
        if unknown.dependencies is not None:
            deps[unknown.variable.name] = tuple(d.name for d in unknown.dependencies
                                                if d.causality == "input")
    inputs, outputs, optional = contract(role, [ports.get(n, n) for n in variables] + list(variables))
    mapped = {c: ports.get(c, c) for c in (*inputs, *outputs, *optional)}
    for c in ports:
        if c not in mapped and c not in variables and ports[c] not in variables:
            report.fail(f"--ports {c}={ports[c]}: the FMU has no variable {ports[c]!r}")
    _check_ports(report, role, inputs, outputs, optional, mapped, variables, deps, unit_of,
                 v_base, i_base)
    _check_parameters(report, role, ports, variables)
    unmapped_inputs = [n for n in fmu_inputs if n not in {mapped[c] for c in inputs}]
    if unmapped_inputs:
        report.fail(f"inputs outside the contract: {', '.join(unmapped_inputs)} (the front end "
                    "would leave them dangling)")
    report.emt = is_emt(role, [ports.get(n, n) for n in variables] + list(variables))
    if smoke and not report.misfits and not report.emt:
        _smoke(report, path, md, role, mapped, variables, ports, v_base, i_base)
    return report


def _scale(var, v_base, i_base) -> float:
    """contract = fmu * scale, from the declared unit and the given bases (nan: base missing)."""
    from harness.scenario.verify import SI_UNITS, unit_of
    si = SI_UNITS.get(unit_of(var) or "")
    if si is None:
        return 1.0
    base = v_base if si[0] == "voltage" else i_base
    return si[1] / base if base else float("nan")


def _check_ports(report, role, inputs, outputs, optional, mapped, variables, deps, unit_of,
                 v_base, i_base) -> None:
    from harness.scenario.verify import SI_UNITS
    for c in (*inputs, *outputs, *optional):
        name = mapped[c]
        var = variables.get(name)
        want = "input" if c in inputs else "output"
        shown = c if name == c else f"{c} -> {name}"
        if var is None:
            if c in optional:
                continue
            from harness.scenario.load import _suggest
            report.fail(f"{shown}: missing {want}" + _suggest(
                name, [n for n, v in variables.items() if v.causality == want]))
            continue
        if var.causality != want:
            report.fail(f"{shown}: is {var.causality}, the contract needs {want}")
            continue
        if var.type != "Real":
            report.fail(f"{shown}: is {var.type}, the contract needs Real")
            continue
        unit = unit_of(var)
        si = SI_UNITS.get(unit or "")
        if si is not None:
            base = v_base if si[0] == "voltage" else i_base
            hint = "" if base else f" (give --{'v' if si[0] == 'voltage' else 'i'}-base)"
            report.ok(f"{shown}: {want}, Real, in {unit}: scaled to p.u. by the scenario's units"
                      + hint)
        else:
            report.ok(f"{shown}: {want}, Real" + (f" [{unit}]" if unit else ""))
    # direct feedthrough the evaluation order relies on
    inv = {mapped[c]: c for c in inputs}
    for c in outputs:
        name = mapped[c]
        if name not in deps:
            continue
        on = [inv.get(d, d) for d in deps[name]]
        if role == "converter" and on:
            report.warn(f"{c} depends directly on {', '.join(on)}: an algebraic loop with the "
                        "network; the master iterates it at each communication point (the "
                        "reference VSC has none)")
        if role == "network" and c.startswith("i0") and any(d.startswith("u0") for d in on):
            report.fail(f"{c} depends directly on {', '.join(d for d in on if d.startswith('u0'))}"
                        ": the contract's i0 depends on the converter currents only, else the "
                        "grid and the network form an algebraic loop")
    if role == "converter" and not report.misfits and not any(deps.get(mapped[c]) for c in outputs):
        report.ok(f"{', '.join(outputs)} depend on no input (no algebraic loop with the "
                  "network)")


def _check_parameters(report, role, ports, variables) -> None:
    params = {n for n, v in variables.items() if v.causality == "parameter"}

    def have(name):
        return ports.get(name, name) in params

    if role == "converter":
        missing = [p for p in CONVERTER_REQUIRED_PARAMETERS if not have(p)]
        if missing:
            report.fail("parameters the front end sets are missing: " + ", ".join(missing)
                        + " (map them with --ports / the scenario's ports)")
        found = [p for p in CONVERTER_REQUIRED_PARAMETERS + CONVERTER_OPTIONAL_PARAMETERS if have(p)]
        report.ok(f"parameters found: {', '.join(found) or 'none'}")
        if not have("delta0"):
            report.warn("no delta0 parameter: no steady-state initialization of this converter "
                        "(use initialization = 'settle')")
        for p in ("kp", "ki", "sync_method"):
            if not have(p):
                report.warn(f"no {p} parameter: the scenario key {p} cannot be applied")
    elif role == "grid":
        missing = [p for p in GRID_PARAMETERS if not have(p)]
        (report.fail if missing else report.ok)(
            ("parameters missing: " + ", ".join(missing)) if missing
            else f"parameters found: {', '.join(GRID_PARAMETERS)}")
    else:
        n = max(_array_size(variables), 1)
        missing = [f"{p}[{k}]" for p in NETWORK_PARAMETERS for k in range(1, n + 1)
                   if not have(f"{p}[{k}]")]
        (report.fail if missing else report.ok)(
            ("parameters missing: " + ", ".join(missing)) if missing
            else f"parameters found: Rb, Xb, Rt, Xt for N = {n}")


def _smoke(report, path, md, role, mapped, variables, ports, v_base, i_base) -> None:
    """10 ms on an ideal source: finite outputs, and the exact values where they are known.
    Driven through `harness.fmu` in this process, FMI 2.0 and FMI 3.0 alike."""
    from harness.fmu import FmuArchive, Instance

    def name(contract_name):
        return mapped.get(contract_name, ports.get(contract_name, contract_name))

    def scale(contract_name):
        return _scale(variables[mapped.get(contract_name, contract_name)], v_base, i_base)

    if any(math.isnan(scale(c)) for c in mapped if mapped[c] in variables
           and variables[mapped[c]].causality in ("input", "output")):
        report.warn("smoke run skipped: SI ports need --v-base and --i-base")
        return
    archive = inst = None
    try:
        archive = FmuArchive(path)
        var = archive.variables
        inst = Instance(archive, "check")
        inst.setup_experiment(0.0)
        inst.enter_initialization_mode()
        inputs: dict[str, float] = {}
        if role == "converter":
            inputs = {"u_re": 1.0, "u_im": 0.0}
            if ports.get("delta0", "delta0") in var:
                inst.set(var[ports.get("delta0", "delta0")], 0.0)
        elif role == "grid":
            inputs = {"i_re": 0.0, "i_im": 0.0}
        else:
            inputs = {c: (1.0 if c == "u0_re" else 0.0) for c in mapped
                      if c.startswith(("u0", "i_"))}
            inputs["i_re[1]"] = 0.5
        for c, v in inputs.items():
            inst.set(var[name(c)], v / scale(c))
        inst.exit_initialization_mode()
        for k in range(int(round(SMOKE_TIME / SMOKE_STEP))):
            inst.do_step(k * SMOKE_STEP, SMOKE_STEP)
        outs = [c for c in mapped if mapped[c] in variables
                and variables[mapped[c]].causality == "output"]
        values = {c: inst.get([var[name(c)]])[0] * scale(c) for c in outs}
    except UserError as exc:     # fmi2Error/fmi2Fatal with the FMU's text, a binary that fails
        report.fail(f"smoke run failed: {exc}")
        return
    finally:
        if inst is not None:
            inst.close()
        if archive is not None:
            archive.close()
    bad = [c for c, v in values.items() if not math.isfinite(v)]
    if bad:
        report.fail(f"smoke run: non-finite outputs {', '.join(bad)}")
        return
    shown = ", ".join(f"{c} = {values[c]:.6g}" for c in list(values)[:6])
    if role == "network":
        n = max(_array_size(variables), 1)
        # with only i[1] = 0.5 + j0 flowing: i0 = 0.5 exactly; every u[k] = u0 + (Z drop)
        if abs(values.get("i0_re", 0.0) - 0.5) > 1e-12 or abs(values.get("i0_im", 0.0)) > 1e-12:
            report.fail(f"smoke run: i0 = {values.get('i0_re')} + j{values.get('i0_im')} with "
                        "i[1] = 0.5 alone; expected the sum of the converter currents, 0.5")
            return
        shown = f"N = {n}, " + shown
    report.ok(f"smoke run {SMOKE_TIME * 1e3:g} ms on an ideal source: {shown}")


def _as_fmi2(var):
    """An FMI 3.0 variable with its FMI 2.0 type name (Float64 -> Real, Int32 -> Integer)."""
    import copy

    from harness.fmu.fmi3 import variable_type

    shown = copy.copy(var)
    shown.type = variable_type(var.type)
    return shown
