"""The co-simulation master: runs a `harness.master.system.System` of FMI 2.0 co-simulation FMUs.

Coupling
  gauss-seidel  each communication point is resolved in variable-level dependency order
                (`harness.master.graph`): outputs are read as soon as the inputs they depend on
                are set, so a chain of direct feedthroughs has no delay; then every FMU steps.
  jacobi        every input takes the outputs of the previous communication point; then all
                FMUs step (what libcosim and Ecos do).
Algebraic loops (cycles of direct feedthrough through connections)
  iterate       fixed-point iteration at the communication point on the torn connections,
                bounded by `loop_max_iterations`; converged when every torn value changes by
                at most `loop_tolerance * max(1, |value|)`.
  delay         the torn connections carry the source's value from the previous communication
                point (at the start: the value read with every input at its start value).
Input extrapolation (`input_extrapolation`): with "linear", once the values of a communication
point are resolved, their time derivatives are resolved in the same order: output derivatives
(fmi2GetRealOutputDerivatives, order 1) are carried along the connections with their gain and
port scales and set with fmi2SetRealInputDerivatives, so every input follows
u(t) = u + du/dt (t - t_c) over the next step (second order in the step instead of the first).
Jacobi uses the previous point's derivatives, as it uses its values; torn loop connections are
iterated or delayed like the values. Inputs driven by an event and discrete inputs are never
given a derivative (FMI 2.0: a derivative set applies to the next step only), and FMUs that do
not declare `canInterpolateInputs` / `maxOutputDerivativeOrder >= 1` are held (a note says which).
Events are applied exactly at their time: a step is split so that a communication point lands on
the event time, the value is set there, and the point is resolved before stepping on.
Initialization: all FMUs enter initialization mode, parameters are set, the first communication
point is resolved; then `steady-state` solves every component's `steady_state=(param, residual)`
jointly (the residuals are read through the FMUs in initialization mode; loops are iterated
there, since at a steady state a delayed value equals the current one), `settle` runs
`settle_time` before `start` without events or recording, `none` does neither. After
fmi2ExitInitializationMode the first point is resolved once more (delayed loop inputs kept), so
an FMU that computes its outputs only there (as pythonfmu FMUs do) is recorded and stepped
from those outputs, not from its stale initialization-mode ones.
Numerical health (`harness.master.health`): every output read at a communication point, and
every recorded row, is checked; the first NaN or infinity stops the run with its
`instance.variable` and time (the rows before it are kept).

Executors (`engine`): "native" (default) runs the stepping, both passes, loop iteration and
the recorded rows in C (`harness.master.native`), between events and in chunks of rows;
"python" is the reference loop below. Both run one schedule on the same bound calls and
buffers and give bit-identical results. Without a C compiler the Python loop runs, with a note.
`threads` (default the available cores, `harness.master.threads.DEFAULT_THREADS`) runs the
native executor's independent calls on a pool of threads, with the same results (`harness.master.threads` says which FMUs may be called
from several threads; the others are called on this one).
The Python loop calls the FMUs' FMI functions through raw ctypes pointers on buffers built
once; a connection whose sources lie side by side in the output buffer and need no scaling is
passed to fmi2SetReal as a pointer into that buffer (no copy at all).

Modules, each importing only those above it:
  errors          MasterError
  ports           components, contract names and connections resolved on the FMUs
  schedule        the resolution order (segments of get/set batches) and the buffer layout
  actions         the value pass as raw FMI calls, and the loops that run and iterate them
  derivatives     the same for the derivative pass (input extrapolation)
  events, recording, initialization
  hosting         which isolated instances share a host beyond their binary's (loop members)
  health          the non-finite check and its message (shared with any other run loop)
  native          the same passes, stepping and recording in C
  threads         how many threads, and which FMUs may be called from several
  engine          `Master`: lifecycle, stepping and the run loop
"""
from __future__ import annotations

import logging
import math
import time as wallclock
from ctypes import c_double, c_int
from typing import Callable

import numpy as np

from harness.errors import UserError
from harness.fmu import FmuCallError, FmuStore
from harness.master.actions import bind_value_pass, iterate, run_actions
from harness.master.derivatives import bind_derivative_pass, iterate_derivatives, run_dactions
from harness.master.errors import MasterError, RunTimeoutError
from harness.master.events import SAME_POINT, build_events
from harness.master.graph import Loop
from harness.master.health import check_finite
from harness.master.hosting import loop_host_groups
from harness.master.initialization import (STEADY_STATE_TOLERANCE, instantiate, solve_steady_state,
                                           start_time)
from harness.master.native import (DONE, EVENT, FULL, LIMIT, ROWS, NativeLoop, NativeUnavailable,
                                   Program)
from harness.master.native import hostloop
from harness.master.native.binding import library
from harness.master.ports import Port, Unit, open_units, resolve_links, resolve_port, split_name
from harness.master.recording import Recorder, Recording
from harness.master.schedule import Schedule
from harness.master.system import System
from harness.master.threads import concurrent_calls, thread_count

__all__ = ["Master", "MasterError", "Port", "Recorder", "STEADY_STATE_TOLERANCE", "split_name"]

log = logging.getLogger("harness.master")
#: the native row buffer holds at most ROWS rows and about this many values
ROW_BUFFER_VALUES = 1 << 19

class Master:
    """Runs one `System`. Use `run(recorder)`, or `initialize()` then `step()` for finer control."""

    def __init__(self, system: System):
        self.system = system
        self.options = system.options
        self.notes: list[str] = []            # what the master decided (loops, delays, ...)
        self.loops: list[Loop] = []
        self.steady_state: dict[str, float] = {}
        self.time = system.options.start
        self._initialized = False
        self._closed = False
        self._deadline: float | None = None   # time.monotonic() when run_timeout is up
        self._native: NativeLoop | None = None
        self._store = FmuStore()
        self._units: dict[str, Unit] = {}
        try:
            self._check_options()
            self._units = open_units(system, self._store)
            self._isolation_notes()
            self._links = resolve_links(system, self._units)
            self._schedule = Schedule(self._units, self._links, self.options.algebraic_loops)
            self.graph, self.loops = self._schedule.graph, self._schedule.loops
            self.notes += self._schedule.notes
            self._events, notes = build_events(system, self._units, self._links, self.port)
            self.notes += notes
            self._recording = rec = Recording(self.options.outputs, self._units, self._schedule,
                                              self.port)
            self.names, self.row = rec.names, rec.row
            self.values = np.zeros(max(1, rec.n_values))   # [graph outputs | recording-only]
            self.dvalues = np.zeros(max(1, self._schedule.n_out))  # derivatives of the outputs
            self.in_vals = np.zeros(max(1, self._schedule.n_in))   # inputs copied before a set
            # what the health check scans at every point: the outputs the schedule reads
            self._read = self.values[:self._schedule.n_out]
            self._read_labels = [""] * self._schedule.n_out
            for n, i in self._schedule.out_index.items():
                self._read_labels[i] = self._schedule.node_port[n].label
            self.din_vals = np.zeros(max(1, self._schedule.n_in))  # the same for derivatives
        except BaseException:
            self.close()
            raise

    def _check_options(self) -> None:
        o = self.options
        if not (o.step > 0 and math.isfinite(o.step)):
            raise UserError(f"simulation.step must be > 0, got {o.step!r}")
        if not o.stop > o.start:
            raise UserError(f"simulation.stop ({o.stop!r}) must be after start ({o.start!r})")
        if o.coupling not in ("gauss-seidel", "jacobi"):
            raise UserError(f"simulation.coupling: expected 'gauss-seidel' or 'jacobi', got {o.coupling!r}")
        if o.algebraic_loops not in ("iterate", "delay"):
            raise UserError(f"simulation.algebraic_loops: expected 'iterate' or 'delay', "
                            f"got {o.algebraic_loops!r}")
        if o.initialization not in ("steady-state", "settle", "none"):
            raise UserError(f"simulation.initialization: expected 'steady-state', 'settle' or "
                            f"'none', got {o.initialization!r}")
        if o.initialization == "settle" and not o.settle_time > 0:
            raise UserError(f"simulation.settle_time must be > 0 with initialization 'settle', "
                            f"got {o.settle_time!r}")
        if o.output_interval is not None and not o.output_interval > 0:
            raise UserError(f"simulation.output_interval must be > 0, got {o.output_interval!r}")
        if o.input_extrapolation not in ("linear", "hold"):
            raise UserError(f"simulation.input_extrapolation: expected 'linear' or 'hold', "
                            f"got {o.input_extrapolation!r}")
        if o.loop_max_iterations < 1 or not o.loop_tolerance > 0:
            raise UserError("simulation.loop_max_iterations must be >= 1 and loop_tolerance > 0")
        if o.isolation not in ("auto", "process", "none"):
            raise UserError(f"simulation.isolation: expected 'auto', 'process' or 'none', "
                            f"got {o.isolation!r}")
        for key in ("step_timeout", "run_timeout"):
            value = getattr(o, key)
            if value is not None and not (value > 0 and math.isfinite(value)):
                raise UserError(f"simulation.{key} must be a number of seconds > 0, got {value!r}")
        if o.engine not in ("native", "python"):
            raise UserError(f"simulation.engine: expected 'native' or 'python', got {o.engine!r}")
        self.threads = thread_count(o.threads)

    def _isolation_notes(self) -> None:
        isolated = [u.name for u in self._units.values() if u.isolated]
        if isolated:
            self.notes.append("isolation: in their own processes: " + ", ".join(isolated))
        inproc = [u.name for u in self._units.values() if not u.isolated]
        if self.options.step_timeout is not None and inproc:
            self.notes.append(f"step_timeout applies to isolated FMUs only; in this process (a "
                              f"call that hangs cannot be interrupted): {', '.join(inproc)}")

    def port(self, text: str, causality: tuple[str, ...] | None = None, what: str = "variable",
             where: str = "") -> Port:
        """`instance.variable` resolved (contract name, scale and offset of its port map)."""
        return resolve_port(self._units, text, causality, what, where)

    # ====================================================================== instantiation
    def _instantiate(self) -> None:
        instantiate(self._units, self.options,
                    loop_host_groups(self._units, self.loops, self.options))
        if self._deadline is not None:      # isolated FMUs are killed in a call that outlasts it
            for u in self._units.values():
                u.instance.set_deadline(self._deadline, self.options.run_timeout)
        self._t0 = start_time(self.options)
        vp = bind_value_pass(self._schedule, self._units, self.values, self.in_vals)
        self._segments, self._plain = vp.segments, vp.plain
        self._jacobi_sets, self._jacobi_gets = vp.sets, vp.gets
        self._tc, self._hc, self._one = c_double(), c_double(), c_int(1)
        self._jacobi = self.options.coupling == "jacobi"
        # isolated FMUs step first: the last of a host's instances to queue its step sends the
        # host its message, and the host steps them while this process steps the others (the
        # steps of one point are independent: their order changes no result)
        self._steppers = [(u.instance.lib.raw_fmi2DoStep, u.instance.handle, u.instance)
                          for u in sorted(self._units.values(), key=lambda u: not u.isolated)]
        self._recording.bind(self.values)
        self._extrapolate = False
        self._dsegments, self._jacobi_dsets, self._jacobi_dgets = [], [], []
        if self.options.input_extrapolation == "linear":
            dp = bind_derivative_pass(self._schedule, self._units, self._links, self.dvalues,
                                      self.din_vals)
            self._dsegments, self._jacobi_dsets, self._jacobi_dgets = dp.segments, dp.sets, dp.gets
            self._own_buffers = dp.own_buffers
            self._extrapolate = bool(self._jacobi_dsets)
            self.notes += dp.notes
        self._native: NativeLoop | None = None
        if self.options.engine == "native":
            try:
                self._native = self._bind_native()
            except NativeUnavailable as exc:
                note = f"engine: the native executor is not available ({exc}); the Python loop ran"
                self.notes.append(note)
                log.warning(note)

    def _bind_native(self) -> NativeLoop:
        """The same passes, steppers and row as a C program on the same calls and buffers."""
        rec = self._recording
        capacity = max(1, min(ROWS, ROW_BUFFER_VALUES // max(1, len(rec.names))))
        program = Program(self.values, self.dvalues, capacity)
        program.value_pass(self._segments, self._jacobi_sets, self._jacobi_gets,
                           self._host_loop_binder())
        program.derivative_pass(self._dsegments, self._jacobi_dsets, self._jacobi_dgets)
        program.recording(rec.extra_reads, rec.row_index, rec.row_affine, len(rec.names))
        for fn, handle, inst in self._steppers:
            program.stepper(fn, handle, inst)
        if self.threads > 1:
            self._parallel(program)
        native = NativeLoop(program, rec.slot_labels)
        o, st = self.options, native.state
        st.step, st.eps, st.same_point = o.step, SAME_POINT * o.step, SAME_POINT
        st.iterate = int(o.algebraic_loops == "iterate")
        st.max_iterations, st.tolerance = o.loop_max_iterations, o.loop_tolerance
        st.jacobi, st.extrapolate = int(self._jacobi), int(self._extrapolate)
        for hosted in program.host_loops:
            hosted.clock = lambda: native.state.time
        return native

    def _host_loop_binder(self):
        """Iterated loops whose FMUs are all isolated in one host process iterate there, one
        message per point (`harness.master.native.hostloop`); None: no such loop possible."""
        o = self.options
        if o.algebraic_loops != "iterate" or self._jacobi or not any(
                u.isolated for u in self._units.values()):
            return None

        def bind(loop, torn, body):
            hosted = hostloop.define(loop, torn, body, self.values, o.loop_tolerance,
                                     o.loop_max_iterations)
            if hosted is not None:
                self.notes.append(f"loops: {loop} iterated in the process of its isolated "
                                  "FMUs, one message per communication point")
            return hosted
        return bind

    def _parallel(self, program: Program) -> None:
        """A pool of `threads` for the program; the FMUs that must stay on this thread noted."""
        by_instance, shimmed, pinned = {}, {}, []
        for u in self._units.values():
            ok, why = concurrent_calls(u)
            by_instance[id(u.instance)] = not ok
            shimmed[id(u.instance)] = u.isolated
            if not ok:
                pinned.append(f"{u.name} ({why})")
        if len(pinned) == len(self._units):
            self.notes.append(f"threads: {self.threads} asked, the loop ran on one: no FMU is "
                              "known to be safe to call from several threads; "
                              + ", ".join(pinned))
            return
        if not program.parallel(library(), self.threads, lambda inst: by_instance[id(inst)],
                                self.options.algebraic_loops == "iterate", self._jacobi,
                                self._extrapolate, lambda inst: shimmed[id(inst)]):
            self.notes.append(f"threads: could not start {self.threads} threads; the loop ran on one")
            return
        if pinned:
            self.notes.append("threads: called on the master's thread only: " + ", ".join(pinned))

    @property
    def engine(self) -> str:
        """The executor that runs (or ran) the loop: "native" or "python"."""
        if not self._initialized:
            return self.options.engine
        return "native" if self._native is not None else "python"

    # ======================================================================== hot paths
    def _resolve(self, iterate_loops: bool | None = None, hold_delayed: bool = False) -> None:
        """Resolve the current communication point in dependency order; with `hold_delayed`,
        delayed loop connections keep the inputs the last resolution gave them (resolving the
        same point again must not advance a one-step delay)."""
        if self._plain is not None:
            run_actions(self._plain, self.values)
            return
        o, vals = self.options, self.values
        iterating = o.algebraic_loops == "iterate" if iterate_loops is None else iterate_loops
        for loop, torn, body in self._segments:
            if loop is None:
                run_actions(body, vals)
            elif not iterating:
                if not hold_delayed:
                    run_actions(torn, vals)
                run_actions(body, vals)
            else:
                iterate(loop, torn, body, vals, o.loop_tolerance, o.loop_max_iterations, self.time)

    def _resolve_derivatives(self) -> None:
        """Resolve the current point's derivatives in dependency order (after its values)."""
        o, dvals = self.options, self.dvalues
        iterating = o.algebraic_loops == "iterate"
        for loop, torn, body in self._dsegments:
            if loop is None or not iterating:
                run_dactions(torn, dvals)
                run_dactions(body, dvals)
            else:
                iterate_derivatives(loop, torn, body, dvals, o.loop_tolerance,
                                    o.loop_max_iterations, self.time)

    def _fill_row(self) -> np.ndarray:
        return self._recording.fill()

    # ======================================================================== lifecycle
    def initialize(self) -> None:
        """Instantiate, set parameters, initialize; the master then stands at `options.start`."""
        if self._initialized:
            return
        if self._closed:
            raise MasterError("the master is closed")
        o = self.options
        self._instantiate()
        units = list(self._units.values())
        for u in units:
            u.instance.enter_initialization_mode()
        # every output once, so a delayed connection has a value at the first point
        for action in self._jacobi_gets:
            run_actions([action], self.values)
        self.time = self._t0
        self._resolve()
        if o.initialization == "steady-state":
            self.steady_state = solve_steady_state(self._units,
                                                   lambda: self._resolve(iterate_loops=True))
            if self.steady_state:
                self.notes.append("steady state: " + ", ".join(
                    f"{k} = {v:.12g}" for k, v in self.steady_state.items()))
        for u in units:
            u.instance.exit_initialization_mode()
        # an FMU may compute its outputs only now (pythonfmu does): what the first point and the
        # first step use must be resolved again
        self._resolve(hold_delayed=True)
        check_finite(self._read, self._read_labels, self.time)
        self._k = 0                   # index on the step grid from self._grid_t0
        self._grid_t0 = self._t0
        self._event_i = 0
        self._initialized = True
        if self._extrapolate:
            self._resolve_derivatives()
        if o.initialization == "settle":
            self._end, self._events_on = o.start, False
            while self.time < o.start:
                self.step()
            self._k, self._grid_t0 = 0, o.start
        self._end, self._events_on = o.stop, True
        if self._apply_events():
            self._resolve()
        if self._extrapolate:
            self._resolve_derivatives()

    def _next_time(self) -> float:
        o = self.options
        t_grid = self._grid_t0 + (self._k + 1) * o.step
        eps = SAME_POINT * o.step
        if t_grid > self._end - eps:
            t_grid = self._end
        if self._events_on and self._event_i < len(self._events):
            te = self._events[self._event_i][0]
            if te < t_grid - eps:
                return te             # a split step: the point lands on the event
            if te <= t_grid + eps:
                t_grid = te
        self._k += 1
        return t_grid

    def _apply_events(self) -> int:
        eps = SAME_POINT * self.options.step
        events, first = self._events, self._event_i
        while self._event_i < len(events) and events[self._event_i][0] <= self.time + eps:
            _, port, value = events[self._event_i]
            self._units[port.component].instance.set(port.var, value)
            self._event_i += 1
        return self._event_i - first

    def step(self) -> float:
        """Advance to the next communication point (a grid point or an event time); the new time."""
        if not self._initialized:
            self.initialize()
        if self._closed:
            raise MasterError("the master is closed")
        t = self.time
        if t >= self._end - SAME_POINT * self.options.step:
            raise MasterError(f"already at the stop time t = {t:.9g} s")
        if self._native is not None:
            self._advance_native(self._end - SAME_POINT * self.options.step, 1)
            return self.time
        t_next = self._next_time()
        tc, hc, one = self._tc, self._hc, self._one
        tc.value, hc.value = t, t_next - t
        jacobi = self._jacobi
        try:
            if jacobi:
                run_actions(self._jacobi_sets, self.values)
                if self._extrapolate:
                    run_dactions(self._jacobi_dsets, self.dvalues)
            for fn, handle, inst in self._steppers:
                status = fn(handle, tc, hc, one)
                if status > 1:
                    raise inst.error(status, "fmi2DoStep")
        except FmuCallError as exc:
            raise exc.at_time(t, t_next) from None
        self.time = t_next
        try:
            if self._events_on:
                self._apply_events()
            if jacobi:
                run_actions(self._jacobi_gets, self.values)
                if self._extrapolate:
                    run_dactions(self._jacobi_dgets, self.dvalues)
            else:
                self._resolve()
                if self._extrapolate:
                    self._resolve_derivatives()
        except FmuCallError as exc:
            raise exc.at_time(t_next) from None
        check_finite(self._read, self._read_labels, t_next)
        return t_next

    def advance(self, points: int) -> None:
        """Step `points` communication points (or to the stop time) without recording."""
        if not self._initialized:
            self.initialize()
        stop = self._end - SAME_POINT * self.options.step
        if self._native is not None:
            self._advance_native(stop, points)
            return
        for _ in range(points):
            if self.time >= stop:
                return
            self.step()

    # ===================================================================== native executor
    def _to_native(self) -> None:
        st = self._native.state
        st.time, st.k, st.grid_t0, st.end = self.time, self._k, self._grid_t0, self._end
        st.events_on = int(self._events_on)
        self._next_event_to_native()

    def _next_event_to_native(self) -> None:
        st = self._native.state
        st.has_event = int(self._events_on and self._event_i < len(self._events))
        if st.has_event:
            st.te = self._events[self._event_i][0]

    def _advance_native(self, until: float, max_points: int, recorder: Recorder | None = None,
                        progress: Callable[[float], None] | None = None) -> None:
        """Spans of native points to `until` (or `max_points` points); events applied between
        spans, rows handed to `recorder` in chunks (and before an error is raised)."""
        native = self._native
        st = native.state
        self._to_native()
        st.until, st.points, st.max_points = until, 0, max_points
        st.record = int(recorder is not None)
        report_every = (self.options.stop - self.options.start) / 200.0
        st.pause_at = self.time + report_every if progress is not None else math.inf
        try:
            while True:
                code = native.span()
                if code == EVENT:
                    self.time = st.time
                    self._apply_events()
                    self._next_event_to_native()
                    code = native.finish_point()
                    if code == 0:
                        code = (LIMIT if st.points >= st.max_points else
                                FULL if st.nrows >= native.program.row_capacity else 0)
                if code < 0:
                    raise native.error(code)
                if recorder is not None and code != 0:
                    native.flush(recorder)
                if progress is not None and st.time >= st.pause_at:
                    progress(st.time)
                    st.pause_at = st.time + report_every
                if code == DONE or st.points >= st.max_points:
                    return
                if self._deadline is not None and wallclock.monotonic() > self._deadline:
                    self.time = st.time      # spans return at least every 0.05 s of wall time
                    raise self._timeout()
        finally:
            self.time, self._k = st.time, st.k
            if recorder is not None:
                native.flush(recorder)

    def _run_native(self, recorder: Recorder, progress: Callable[[float], None] | None) -> None:
        o, native = self.options, self._native
        st = native.state
        st.has_interval = int(o.output_interval is not None)
        st.start, st.interval = o.start, o.output_interval or 0.0
        st.next_out = o.start + o.output_interval if o.output_interval is not None else -math.inf
        self._to_native()
        code = native.record_row()                   # the start
        if code < 0:
            raise native.error(code)
        self._advance_native(o.stop - SAME_POINT * o.step, 1 << 62, recorder, progress)
        if progress is not None:
            progress(self.time)

    def read(self, name: str) -> float:
        """The current value of `instance.variable` (contract name and units)."""
        port = self.port(name)
        instance = self._units[port.component].instance
        if instance is None:
            raise MasterError(f"{name}: the FMUs are not instantiated (call initialize()) or "
                              "already closed")
        return instance.get([port.var])[0] * port.scale + port.offset

    def run(self, recorder: Recorder, progress: Callable[[float], None] | None = None) -> None:
        """Initialize, run to `stop` and write rows at the output interval; closes the FMUs.

        Rows: the start, then the first communication point at or after each multiple of
        `output_interval` from `start` (every point, event points included, when it is None).

        `recorder.write(t, row)` gets the same numpy array every time (copy it to keep it);
        the native executor hands a recorder with `write_rows(times, rows)` a chunk of rows at a
        time (views of its buffer: copy them to keep them), at least every 0.05 s of wall time.
        `progress(t)` is called with the simulation time about 200 times over the run (the
        native executor: after each chunk).
        On failure the recorder is closed with the rows written so far and the error re-raised
        with the time and the FMU's message.
        """
        opened = False
        limit = self.options.run_timeout
        self._deadline = None if limit is None else wallclock.monotonic() + limit
        try:
            self.initialize()
            recorder.open(list(self.names))
            opened = True
            self._run_loop(recorder, progress)
        finally:
            try:
                if opened:
                    recorder.close()
            finally:
                self.close()

    def _run_loop(self, recorder: Recorder, progress: Callable[[float], None] | None) -> None:
        if self._native is not None:
            self._run_native(recorder, progress)
            return
        o = self.options
        interval = o.output_interval
        eps = SAME_POINT * o.step
        write, fill = recorder.write, self._fill_row
        names = self.names

        def checked_row(t):
            row = fill()
            check_finite(row, names, t)
            return row

        write(self.time, checked_row(self.time))
        j = 1
        next_out = o.start + interval if interval is not None else -math.inf
        report_every = (o.stop - o.start) / 200.0
        next_report = o.start + report_every
        step = self.step
        stop = o.stop - eps
        deadline, now = self._deadline, wallclock.monotonic
        while self.time < stop:
            if deadline is not None and now() > deadline:
                raise self._timeout()
            t = step()
            if t >= next_out - eps:
                write(t, checked_row(t))
                if interval is not None:
                    j = int((t - o.start) / interval + SAME_POINT) + 1
                    next_out = o.start + j * interval
            if progress is not None and t >= next_report:
                progress(t)
                next_report = t + report_every
        if progress is not None:
            progress(self.time)

    def _timeout(self) -> RunTimeoutError:
        o = self.options
        return RunTimeoutError(
            f"run_timeout of {o.run_timeout:g} s exceeded at t = {self.time:.9g} s "
            f"(simulated {self.time - o.start:.6g} of {o.stop - o.start:.6g} s); the run "
            "was stopped")

    def close(self) -> None:
        """Terminate and free every instance and remove the unzipped FMUs."""
        if self._closed:
            return
        self._closed = True
        if self._native is not None:
            self._native.close()         # the pool's threads, before the instances they call
        for unit in getattr(self, "_units", {}).values():
            if unit.instance is not None:
                try:
                    unit.instance.close()
                except Exception:  # freeing must not hide the error that brought us here
                    pass
                unit.instance = None
        self._store.close()

    def __enter__(self) -> "Master":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
