"""The test bench for an EMT converter (instantaneous `u_a, u_b, u_c` in, `i_a, i_b, i_c` out,
p.u. of peak phase values): the datasheet's probes (`harness.probe.datasheet`) run on it as on
the phasor bench (`harness.probe.bench`), in the EMT domain.

The source is the same phasor E(t) in the grid frame; the converter's terminal gets its
instantaneous balanced voltages ``u_k = Re(U e^{j(w t - k 2 pi/3)})`` (w = 2 pi f_nom), and
the trace's u and i are the grid-frame space vectors ``(2/3)(x_a + a x_b + a^2 x_c) e^{-j w t}``
(a = e^{j 2 pi/3}): for balanced positive-sequence waves, the phasors. A Thevenin source acts
on the current's space vector, ``U = E + Z I`` (as on the phasor bench): the network's own
inductive transient is not modelled, only its steady-state drop.
"""
from __future__ import annotations

import cmath
import math

from harness.fmu.archive import FmuStore
from harness.fmu.errors import FmuCheckError
from harness.fmu.isolation import isolated
from harness.master.system import PortMap
from harness.probe.bench import MONITORS, Bench, ProbeError, Target

#: s: the EMT domain's communication step (the paper's 5 us)
EMT_STEP = 5e-6
INPUTS = ("u_a", "u_b", "u_c")
OUTPUTS = ("i_a", "i_b", "i_c")
A = cmath.exp(2j * math.pi / 3)


class EmtBench(Bench):
    """Opens the EMT FMU once; `run` drives a fresh instance."""

    #: the datasheet's fine and coarse probe steps: the EMT step for the dip; a 20 us step
    #: (1000 points per cycle) for the 4 s ramp of the ride-through thresholds
    probe_steps = {"dip": EMT_STEP, "ramp": 20e-6}
    domain = "emt"

    def __init__(self, target: Target, step: float = EMT_STEP, f_nom: float = 50.0):
        self.target, self.step, self.f_nom = target, step, f_nom
        self.store = FmuStore()
        try:
            self.archive = self.store.open(target.fmu)
        except FmuCheckError as exc:
            raise ProbeError(str(exc)) from None
        self.isolated = isolated(self.archive.built_by_gridsync, target.isolation)
        self.vars = self.archive.variables
        self.ports = {c: target.ports.get(c, PortMap(c)) for c in (*INPUTS, *OUTPUTS, *MONITORS)}
        self.monitors = tuple(c for c in MONITORS if self.ports[c].fmu_name in self.vars
                              and self.vars[self.ports[c].fmu_name].causality == "output")
        for c in INPUTS + OUTPUTS:
            if self.ports[c].fmu_name not in self.vars:
                raise ProbeError(f"{self.archive.label}: no {c!r} port "
                                 f"({self.ports[c].fmu_name!r}) to probe")
        deps = self.archive.output_dependencies
        self.feedthrough = any(deps.get(self.ports[c].fmu_name) for c in OUTPUTS)

    def with_step(self, step: float) -> "EmtBench":
        return EmtBench(self.target, step=step, f_nom=self.f_nom)

    def _terminal(self, inst, source, z, port):
        """t -> (U, I, monitor values): the phasor source put on `u_a, u_b, u_c` as its
        instantaneous balanced phases; U and I are the grid-frame space vectors."""
        w = 2 * math.pi * self.f_nom
        ins = [port[c] for c in INPUTS]
        reads = [port[c] for c in (*OUTPUTS, *self.monitors)]
        read_vars = [var for var, _ in reads]

        def put(t: float, u: complex) -> None:
            for k, (var, pm) in enumerate(ins):
                inst.set(var, ((u * cmath.exp(1j * (w * t - k * 2 * math.pi / 3))).real
                               - pm.offset) / pm.scale)

        def read(t: float) -> tuple[complex, list[float]]:
            vals = [v * pm.scale + pm.offset for v, (_, pm) in zip(inst.get(read_vars), reads)]
            i = 2 / 3 * (vals[0] + A * vals[1] + A * A * vals[2]) * cmath.exp(-1j * w * t)
            return i, vals[3:]

        def terminal(t: float) -> tuple[complex, complex, list[float]]:
            e = source(t)
            if not self.feedthrough:          # the current does not depend on u at this point
                i, mons = read(t)
                u = e + z * i
                put(t, u)
                return u, i, mons
            u = e
            for _ in range(50):
                put(t, u)
                i, mons = read(t)
                new = e + z * i
                if abs(new - u) < 1e-12:
                    break
                u = new
            return u, i, mons

        return terminal
