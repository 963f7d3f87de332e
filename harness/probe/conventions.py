"""Infer a converter's current direction, phasor conjugation, current and voltage scaling from
its behaviour on an ideal source, and compare with what was declared.

The bench applies the declared conventions and units, so a correctly declared converter looks
like the contract: with the normal references (i_d > 0, i_q = 0) it generates (P > 0), its PLL
follows a source 1 Hz fast upwards, its current magnitude is the reference magnitude, and its
PLL responds as an SRF-PLL with the gains set on a 1 p.u. voltage (the loop gain is kp |u|,
ki |u|, so the response tells the voltage the FMU sees). Anything else is a mismatch with the
declaration, and the fix is stated as the scenario key.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from harness.probe.bench import Bench, rotating

#: the probe's own references (p.u.): distinct magnitudes and directions in and out of FRT
I_NORMAL = 0.8
PROBE_REFERENCES = {"id_normal": I_NORMAL, "iq_normal": 0.0, "id_fault": 0.0, "iq_fault": -0.4}
NORMAL_TIME = 20e-3             # s on 1 p.u., at rest from the start: 20 ms leaves any lag settled
#: frequency offset of the conjugation probe and its length: +1 Hz moves an SRF-PLL
#: (kp = 150, ki = 2500) by > 0.9 Hz within 40 ms; 0.1 Hz is far from numerical noise
FREQ_OFFSET = 1.0               # Hz
FREQ_TIME = 60e-3               # s
FREQ_DECISIVE = 0.1             # Hz (f_pll) or 2 pi * 0.1 Hz * FREQ_TIME rad (delta)
#: current magnitude against the reference: 1 % (a vendor's control may keep a small ripple
#: or static error; the wrong bases this looks for are >= 41 % off)
SCALE_TOLERANCE = 0.01
#: PLL gains the probe sets (where it can) to read the voltage the FMU sees from its response
PROBE_GAINS = {"kp": 150.0, "ki": 2500.0, "sync_method": 0}
#: seen / applied voltage: 2 % (the SRF-PLL fit is within 0.4 % on the reference VSC; the wrong
#: bases this looks for are >= 41 % off); a fit whose rms residual exceeds 5 % of the offset is
#: not an SRF-PLL with these gains: not checked
VOLTAGE_TOLERANCE = 0.02
FIT_RESIDUAL = 0.05
#: known ratios (measured / reference magnitude) -> likely cause
KNOWN_RATIOS = {
    2.0: "peak against rms phasors: the power factor 3/2 against 3 in i_base = s_base/(k v_base)",
    0.5: "rms against peak phasors: the power factor 3 against 3/2 in i_base = s_base/(k v_base)",
    math.sqrt(2): "peak against RMS current amplitude (x sqrt(2))",
    1 / math.sqrt(2): "RMS against peak current amplitude (/ sqrt(2))",
    math.sqrt(3): "a phase-to-phase voltage base taken as phase-to-neutral (x sqrt(3))",
    1 / math.sqrt(3): "a phase-to-neutral voltage base taken as phase-to-phase (/ sqrt(3))",
    1000.0: "A against kA (x 1000)",
    1e-3: "kA against A (/ 1000)",
}


@dataclass(frozen=True)
class Declared:
    """What the user declared; `units` holds the keys given (v_base, i_base, s_base, phasor,
    voltage) and `i_base` the resulting current base in A (None: p.u. signals)."""
    convention: str = "generator"
    conjugate: bool = False
    units: dict = field(default_factory=dict)
    i_base: float | None = None


@dataclass(frozen=True)
class Finding:
    what: str                   # "direction", "conjugation", "scaling", "operation"
    ok: bool | None             # None: could not be checked
    text: str
    fix: str | None = None      # the scenario key(s) that fix a mismatch

    @property
    def mismatch(self) -> bool:
        return self.ok is False


@dataclass
class Inferred:
    findings: list[Finding]
    convention: str | None = None     # what the FMU uses, where found
    conjugate: bool | None = None
    current_ratio: float | None = None
    voltage_ratio: float | None = None                # |u| the FMU sees on 1 p.u.

    @property
    def mismatches(self) -> list[Finding]:
        return [f for f in self.findings if f.mismatch]


def infer(bench: Bench, declared: Declared) -> Inferred:
    out = Inferred([])
    normal = bench.run(NORMAL_TIME, rotating(), settings=dict(PROBE_REFERENCES))
    tail = normal.time >= NORMAL_TIME - 5e-3
    s = np.mean(normal.u[tail] * np.conj(normal.i[tail]))
    i_mag = float(np.mean(np.abs(normal.i[tail])))
    _operation(out, bench, normal, tail, s, i_mag, declared)
    _conjugation(out, bench, declared)
    return out


#: seen / applied voltage -> likely cause (the FMU's base is the declared one / ratio)
VOLTAGE_RATIOS = {
    1 / math.sqrt(2): "the FMU's voltage base is peak, the declared one RMS (x sqrt(2))",
    math.sqrt(2): "the FMU's voltage base is RMS, the declared one peak (/ sqrt(2))",
    1 / math.sqrt(3): "the FMU's voltage base is phase-to-phase, the declared one "
                      "phase-to-neutral (x sqrt(3))",
    math.sqrt(3): "the FMU's voltage base is phase-to-neutral, the declared one "
                  "phase-to-phase (/ sqrt(3))",
    1e-3: "V against kV (x 1000)", 1e3: "kV against V (/ 1000)",
}


def srf_response(t: np.ndarray, kp: float, ki: float, u: float) -> np.ndarray:
    """f_pll - f_nom over the source's frequency step, for an SRF-PLL seeing |u|: the step
    response of (kp u s + ki u)/(s^2 + kp u s + ki u), in closed form."""
    a, b = kp * u, ki * u
    disc = complex(a * a - 4 * b) ** 0.5
    if abs(disc) < 1e-9 * a:                       # a double pole: nudge it apart
        disc = 1e-6 * a
    p1, p2 = (-a + disc) / 2, (-a - disc) / 2
    error = (p1 * np.exp(p1 * t) - p2 * np.exp(p2 * t)) / (p1 - p2)
    return 1.0 - error.real


def seen_voltage(t: np.ndarray, df: np.ndarray, kp: float, ki: float) -> tuple[float, float]:
    """The |u| an SRF-PLL with kp, ki must see to give the response df (normalized to the
    offset), and the fit's rms residual."""
    from scipy.optimize import minimize_scalar
    res = minimize_scalar(lambda lu: float(np.sum((srf_response(t, kp, ki, math.exp(lu)) - df)
                                                  ** 2)),
                          bounds=(math.log(1e-4), math.log(1e4)), method="bounded",
                          options={"xatol": 1e-7})
    return math.exp(res.x), math.sqrt(res.fun / len(t))


def _voltage(out, bench, trace, series, sign, declared) -> None:
    if not all(bench.can_set(k) for k in ("kp", "ki")):
        out.findings.append(Finding("voltage", None, "voltage scaling: cannot be checked: kp and "
                                    "ki are not mapped (the PLL response tells the voltage the "
                                    "FMU sees only with known gains)"))
        return
    u, residual = seen_voltage(trace.time, sign * (series - series[0]) / FREQ_OFFSET,
                               PROBE_GAINS["kp"], PROBE_GAINS["ki"])
    if residual > FIT_RESIDUAL:
        out.findings.append(Finding("voltage", None,
                                    f"voltage scaling: cannot be checked: its f_pll response is "
                                    f"not an SRF-PLL's with kp, ki (rms residual {residual:.3g})"))
        return
    out.voltage_ratio = u
    if abs(u - 1) <= VOLTAGE_TOLERANCE:
        out.findings.append(Finding("voltage", True,
                                    f"voltage scaling: its PLL responds as if |u| = {u:.4f} p.u. "
                                    f"on a 1 p.u. source (tolerance {VOLTAGE_TOLERANCE:.0%})"))
        return
    known = next((r for r in VOLTAGE_RATIOS if abs(u / r - 1) <= VOLTAGE_TOLERANCE), None)
    cause = f", likely {VOLTAGE_RATIOS[known]}" if known is not None else " (no known cause)"
    v_base = declared.units.get("v_base")
    # a known cause is an exact factor; the fit itself is good to a few 0.1 %
    fix = (f"units.v_base = {v_base / (known or u):.6g} (V at 1 p.u.)" if v_base else
           "units = { v_base = ..., ... } (its voltage is not p.u. on the system base)")
    out.findings.append(Finding("voltage", False,
                                f"voltage scaling: its PLL responds as if |u| = {u:.4g} p.u. on a "
                                f"1 p.u. source{cause}", fix))


def _operation(out, bench, normal, tail, s, i_mag, declared) -> None:
    p, q = s.real, s.imag
    if i_mag < 1e-6:
        out.findings.append(Finding("operation", False,
                                    f"no current on a 1 p.u. source with i_d = {I_NORMAL} "
                                    f"(|i| = {i_mag:.3g})",
                                    "ports = { id_normal = ..., iq_normal = ... } (map its "
                                    "current references)"))
        return
    frt = normal.monitors.get("frt")
    if abs(q) > abs(p) or (frt is not None and frt[tail].max() > 0.5):
        shown = f"P = {p:.4g}, Q = {q:.4g} p.u."
        out.findings.append(Finding(
            "operation", False,
            f"not in normal operation on a 1 p.u. source with i_d = {I_NORMAL}, i_q = 0 ({shown}"
            + (", frt = 1" if frt is not None and frt[tail].max() > 0.5 else "")
            + "): it sees a voltage below its fault ride-through threshold, so its voltage "
            "base is larger than the declared one (peak against RMS: x sqrt(2); "
            "phase-to-phase against phase-to-neutral: x sqrt(3))",
            "units.v_base (the FMU's voltage signal at 1 p.u.; the voltage scaling probe "
            "below measures it where kp, ki and f_pll are mapped)"))
        return
    direction = "generator" if p > 0 else "load"
    found = direction if declared.convention == "generator" else \
        ("load" if direction == "generator" else "generator")
    out.convention = found
    if direction == "generator":
        out.findings.append(Finding("direction", True,
                                    f"direction: generates P = {p:.4g} p.u. with i_d > 0 "
                                    f"({declared.convention} convention as declared)"))
    else:
        out.findings.append(Finding(
            "direction", False,
            f"direction: P = {p:.4g} p.u. flows into the converter with i_d > 0 as declared "
            f"({declared.convention} convention): its current ports use the {found} convention",
            f'convention = "{found}"'))
    ratio = i_mag / I_NORMAL
    out.current_ratio = ratio
    if abs(ratio - 1) <= SCALE_TOLERANCE:
        out.findings.append(Finding("scaling", True,
                                    f"scaling: |i| = {i_mag:.6g} p.u. for a reference of "
                                    f"{I_NORMAL} (ratio {ratio:.6f}, tolerance "
                                    f"{SCALE_TOLERANCE:.0%})"))
        return
    out.findings.append(Finding("scaling", False,
                                f"scaling: |i| = {i_mag:.6g} p.u. for a reference of {I_NORMAL}: "
                                f"ratio {ratio:.6g}" + _cause(ratio),
                                _scale_fix(ratio, declared)))


def _known(ratio: float) -> float | None:
    for r in KNOWN_RATIOS:
        if abs(ratio / r - 1) <= SCALE_TOLERANCE:
            return r
    return None


def _cause(ratio: float) -> str:
    r = _known(ratio)
    return f", likely {KNOWN_RATIOS[r]}" if r is not None else " (no known cause)"


def _scale_fix(ratio: float, declared: Declared) -> str:
    """The keys that make the current scale right (measured = true * ratio)."""
    if declared.i_base is None:
        return ("units = { v_base = ..., s_base = ... } (its current is not p.u. on the system "
                f"base: off by a factor {ratio:.6g})")
    units = declared.units
    exact = f"units.i_base = {declared.i_base * ratio:.6g} (A at 1 p.u.)"
    r = _known(ratio)
    derived = units.get("i_base") is None
    phasor, voltage = units.get("phasor", "peak"), units.get("voltage", "phase-to-neutral")
    if derived and r == 0.5 and phasor == "peak":
        return f'units.phasor = "rms" (or {exact})'
    if derived and r == 2.0 and phasor == "rms":
        return f'units.phasor = "peak" (or {exact})'
    if derived and r == math.sqrt(3) and voltage == "phase-to-neutral":
        return f'units.voltage = "phase-to-phase" (or {exact})'
    if derived and r == 1 / math.sqrt(3) and voltage == "phase-to-phase":
        return f'units.voltage = "phase-to-neutral" (or {exact})'
    return exact


def _conjugation(out, bench, declared) -> None:
    mon = "f_pll" if "f_pll" in bench.monitors else "delta" if "delta" in bench.monitors else None
    if mon is None:
        out.findings.append(Finding("conjugation", None,
                                    "conjugation: cannot be checked: no PLL frequency (f_pll) or "
                                    "angle (delta) monitor is mapped"))
        out.findings.append(Finding("voltage", None, "voltage scaling: cannot be checked: no "
                                    "f_pll monitor is mapped"))
        return
    trace = bench.run(FREQ_TIME, rotating(df=FREQ_OFFSET),
                      settings={**PROBE_REFERENCES, **PROBE_GAINS})
    series = trace.monitors[mon]
    change = float(series[-1] - series[0])
    decisive = FREQ_DECISIVE if mon == "f_pll" else 2 * math.pi * FREQ_DECISIVE * FREQ_TIME
    unit = "Hz" if mon == "f_pll" else "rad"
    if abs(change) < decisive:
        out.findings.append(Finding("conjugation", None,
                                    f"conjugation: inconclusive: {mon} moved {change:+.3g} {unit} "
                                    f"on a source {FREQ_OFFSET:+g} Hz fast"))
        return
    follows = change > 0
    if mon == "f_pll":
        _voltage(out, bench, trace, series, 1.0 if follows else -1.0, declared)
    else:
        out.findings.append(Finding("voltage", None, "voltage scaling: cannot be checked: no "
                                    "f_pll monitor is mapped"))
    found = declared.conjugate if follows else not declared.conjugate
    out.conjugate = found
    if follows:
        out.findings.append(Finding("conjugation", True,
                                    f"conjugation: {mon} rises {change:+.3g} {unit} on a source "
                                    f"{FREQ_OFFSET:+g} Hz fast (conjugate = "
                                    f"{str(declared.conjugate).lower()} as declared)"))
    else:
        out.findings.append(Finding(
            "conjugation", False,
            f"conjugation: {mon} falls {change:+.3g} {unit} on a source {FREQ_OFFSET:+g} Hz fast: "
            f"the imaginary parts of its phasor ports have the opposite sign of the declared "
            f"(conjugate = {str(declared.conjugate).lower()})",
            f"conjugate = {str(found).lower()}"))
