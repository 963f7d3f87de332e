"""Infer a converter's current direction, phasor conjugation and current scaling from its
behaviour on an ideal source, and compare with what was declared.

The bench applies the declared conventions and units, so a correctly declared converter looks
like the contract: with the normal references (i_d > 0, i_q = 0) it generates (P > 0), its PLL
follows a source 1 Hz fast upwards, and its current magnitude is the reference magnitude.
Anything else is a mismatch with the declaration, and the fix is stated as the scenario key.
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


def _operation(out, bench, normal, tail, s, i_mag, declared) -> None:
    p, q = s.real, s.imag
    if i_mag < 1e-6:
        out.findings.append(Finding("operation", False,
                                    f"no current on a 1 p.u. source with i_d = {I_NORMAL} "
                                    f"(|i| = {i_mag:.3g}): are id_normal/iq_normal mapped?"))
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
            "units.v_base (the FMU's voltage signal at 1 p.u.)"))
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
        return
    trace = bench.run(FREQ_TIME, rotating(df=FREQ_OFFSET), settings=dict(PROBE_REFERENCES))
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
