"""A converter FMU alone on a test bench: an ideal or Thevenin source drives its terminal.

The bench talks contract values (p.u., generator convention, grid-frame phasors) through the
port maps the run would use (`harness.master.system.PortMap`), so a probe sees the converter
exactly as the master will. Each `run` is a fresh instance from t = 0, started at rest on the
source's initial voltage (``delta0`` = the angle of the terminal voltage, ``x0`` = 0, where the
FMU has them).
Thevenin source: ``U = E + Z I`` (I flows out of the converter into the source, DESIGN
section 2); converters whose current depends directly on their voltage are iterated to a fixed
point at each communication point.
"""
from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from harness.errors import UserError
from harness.fmu.archive import FmuStore
from harness.fmu.isolation import isolated
from harness.fmu.errors import FmuCallError, FmuCheckError
from harness.fmu.instance import Instance
from harness.master.system import PortMap

STEP = 50e-6                    # s, the scenarios' default communication step
#: s per FMI call of an isolated FMU on the bench: a probe step takes microseconds, so a call
#: this long is a hang, and the host process is killed
CALL_TIMEOUT = 10.0
MONITORS = ("f_pll", "delta", "u_d", "u_q", "u_mag", "i_d", "i_q", "frt")


class ProbeError(UserError):
    """The FMU failed on the test bench."""


@dataclass(frozen=True)
class Target:
    """A converter FMU as the run would see it."""
    fmu: Path
    ports: dict[str, PortMap] = field(default_factory=dict)     # contract -> FMU port
    #: FMU parameters set as given (FMU names, vendor units), before the probe's own
    parameters: dict[str, float | int | bool] = field(default_factory=dict)
    #: reference parameter -> (FMU name, factor: vendor value = p.u. value * factor)
    settable: dict[str, tuple[str, float]] = field(default_factory=dict)
    #: "process" | "none" as the run places the instance (`harness.fmu.isolation`); None: a
    #: host process for every FMU the GridSync exporter did not build
    isolation: str | None = None

    def key(self) -> tuple:
        p = Path(self.fmu).resolve()
        stat = p.stat() if p.is_file() else None
        return (str(p), stat and (stat.st_size, stat.st_mtime_ns),
                tuple(sorted(self.ports.items())), tuple(sorted(self.parameters.items())),
                tuple(sorted(self.settable.items())), self.isolation)


@dataclass
class Trace:
    """Sampled contract values of one run (arrays over `time`)."""
    time: np.ndarray
    u: np.ndarray                                  # complex terminal voltage
    i: np.ndarray                                  # complex current
    monitors: dict[str, np.ndarray]

    def has(self, name: str) -> bool:
        return name in self.monitors


class Bench:
    """Opens the FMU once; `run` drives a fresh instance."""

    def __init__(self, target: Target, step: float = STEP):
        """A vendor FMU is probed in a host process of its own unless `target.isolation` says
        "none", so a crash or a hang (bounded by `CALL_TIMEOUT`) ends the probe, not the program."""
        self.target, self.step = target, step
        self.store = FmuStore()
        try:
            self.archive = self.store.open(target.fmu)
        except FmuCheckError as exc:
            raise ProbeError(str(exc)) from None
        self.isolated = isolated(self.archive.built_by_gridsync, target.isolation)
        self.vars = self.archive.variables
        self.ports = {c: target.ports.get(c, PortMap(c)) for c in
                      ("u_re", "u_im", "i_re", "i_im", *MONITORS)}
        self.monitors = tuple(c for c in MONITORS if self.ports[c].fmu_name in self.vars
                              and self.vars[self.ports[c].fmu_name].causality == "output")
        for c in ("u_re", "u_im", "i_re", "i_im"):
            if self.ports[c].fmu_name not in self.vars:
                raise ProbeError(f"{self.archive.label}: no {c!r} port "
                                 f"({self.ports[c].fmu_name!r}) to probe")
        deps = self.archive.output_dependencies
        self.feedthrough = any(deps.get(self.ports[c].fmu_name) for c in ("i_re", "i_im"))

    #: the datasheet's fine (dip) and coarse (ramp) probe steps on this bench
    probe_steps = {"dip": 10e-6, "ramp": 100e-6}

    def with_step(self, step: float) -> "Bench":
        """The same target on a bench of another step."""
        return Bench(self.target, step=step)

    def can_set(self, name: str) -> bool:
        entry = self.target.settable.get(name)
        return entry is not None and entry[0] in self.vars

    def close(self) -> None:
        self.store.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def run(self, duration: float, source: Callable[[float], complex], *,
            settings: dict[str, float] | None = None, z: complex = 0j) -> Trace:
        """Drive the converter for `duration` s; `source(t)` is E (p.u.), `z` the Thevenin
        impedance, `settings` reference parameters in p.u. (where the FMU has them)."""
        steps = int(round(duration / self.step))
        v = self.vars
        port = {c: (v[pm.fmu_name], pm) for c, pm in self.ports.items() if pm.fmu_name in v}
        try:
            inst = Instance(self.archive, "probe", isolated=self.isolated,
                            call_timeout=CALL_TIMEOUT if self.isolated else None)
        except FmuCallError as exc:
            raise ProbeError(f"{self.archive.label} failed on the test bench: {exc}") from None
        try:
            return self._run(inst, steps, source, dict(settings or {}), z, port)
        except FmuCallError as exc:
            raise ProbeError(f"{self.archive.label} failed on the test bench: {exc}") from None
        finally:
            inst.close()

    def _run(self, inst, steps, source, settings, z, port) -> Trace:
        """Set up, start at rest on the source, then record `steps` points; the domain's
        `_terminal` says how the source meets the converter's ports."""
        explicit_delta0 = "delta0" in settings
        settings.setdefault("delta0", cmath.phase(source(0.0)))
        settings.setdefault("x0", 0.0)
        inst.setup_experiment(0.0)
        for name, value in self.target.parameters.items():
            inst.set(self.vars[name], value)
        for name, value in settings.items():
            if self.can_set(name):
                fmu_name, factor = self.target.settable[name]
                var = self.vars[fmu_name]
                inst.set(var, value * factor if var.type == "Real" else value)
        terminal = self._terminal(inst, source, z, port)
        inst.enter_initialization_mode()
        u0 = terminal(0.0)[0]
        if z != 0 and self.can_set("delta0") and not explicit_delta0:
            # at rest on a Thevenin source: the PLL angle is that of the terminal voltage,
            # which depends on the current it sets (a fixed point; fixed parameters may be
            # set in initialization mode, FMI 2.0)
            var = self.vars[self.target.settable["delta0"][0]]
            for _ in range(100):
                inst.set(var, cmath.phase(u0))
                u1 = terminal(0.0)[0]
                if abs(u1 - u0) < 1e-14:
                    break
                u0 = u1
        inst.exit_initialization_mode()
        time = np.arange(steps + 1) * self.step
        us = np.empty(steps + 1, complex)
        is_ = np.empty(steps + 1, complex)
        mons = {c: np.empty(steps + 1) for c in self.monitors}
        for k in range(steps + 1):
            t = time[k]
            us[k], is_[k], values = terminal(t)
            for c, v in zip(self.monitors, values):
                mons[c][k] = v
            if k < steps:
                inst.do_step(t, self.step)
        bad = [c for c, a in (("i", is_), *mons.items()) if not np.all(np.isfinite(a))]
        if bad:
            raise ProbeError(f"{self.archive.label}: non-finite {', '.join(bad)} on the test bench")
        return Trace(time, us, is_, mons)

    def _terminal(self, inst, source, z, port):
        """t -> (U, I, monitor values): the phasor source put on `u_re, u_im` (through the
        Thevenin impedance, iterated where the current depends on the voltage)."""
        def put(c, value):
            var, pm = port[c]
            inst.set(var, (value - pm.offset) / pm.scale)

        def get(c):
            var, pm = port[c]
            return inst.get([var])[0] * pm.scale + pm.offset

        def current_at(u):
            put("u_re", u.real)
            put("u_im", u.imag)
            return complex(get("i_re"), get("i_im"))

        def terminal(t):
            e = source(t)
            if z == 0:
                u, i = e, current_at(e)
            else:
                u = e
                for _ in range(1 if not self.feedthrough else 50):
                    i = current_at(u)
                    new = e + z * i
                    if abs(new - u) < 1e-12:
                        break
                    u = new
                i = current_at(u)
            return u, i, [get(c) for c in self.monitors]

        return terminal


def rotating(magnitude: float = 1.0, df: float = 0.0, phase: float = 0.0):
    """An ideal source ``|E| e^{j(2 pi df t + phase)}`` (df in Hz against the grid frame)."""
    return lambda t: cmath.rect(magnitude, 2 * math.pi * df * t + phase)
