"""The native executor (`simulation.engine = "native"`, the default): the master's hot loop in C.

It runs the same `Schedule` as the Python loop, bound to the same FMU calls and buffers
(`harness.master.actions`, `derivatives`, `recording`): the value pass, the derivative pass,
loop iteration (same convergence test), `fmi2DoStep` of every FMU and the recorded rows, with
the FMUs' function pointers called directly from C. The Python loop stays the readable
reference; both give bit-identical results (tests/native/). A non-finite value read from an
FMU output stops the native run at once, naming the variable and the time (`nonfinite_error`:
C reports the slot, Python writes the message).

Python keeps events, initialization, progress, errors and writing: a span returns at an event
point (stepped, not yet resolved), when the row buffer is full (`ROWS` rows), or after
`WALL_LIMIT` s of wall time, so progress, Ctrl-C and disk writes happen at least that often.

Threads (`[simulation] threads`, `Program.parallel`): the steppers, the value and derivative
passes (loops when they are not iterated) and the Jacobi lists run their independent calls on a
persistent pool of threads (the caller is one of them; the others spin, then sleep on a futex).
The calls are cut into levels of independent calls (`binding.levels`) and consecutive levels
are fused into per-instance chains where no synchronization is needed between them
(`binding.fuse`); at a point without an event the steps and both passes are one such list
(Gauss-Seidel, no iterated loop), so a plant's point has three pooled levels; between two
pooled points without an event, the last of them (the converters' derivative sets) runs as one
level with the next point's first (its steps and first reads: `Program._wrap`, executor.c's
`wrapping`), so a pooled point synchronizes the pool twice. Each
level is partitioned by its chains' cost, measured over a few points at the start and every few
thousand points after (the large chains dealt first, the converters' in contiguous runs, so that
two threads do not write the same cache lines of the shared buffers; a thread claims several
chains at a time from the front of its share, and steals from the back of the others'); a level that would gain less than a few microseconds stays on the
caller (a chain's cost is its fastest measured point), and after each measurement 256 points
are timed, alternately in order and on the pool in blocks of 16 (32 when the pool is clearly
slower by then): the pool runs the next few thousand points only if it was faster (while it is
not, the measurements come at doubling intervals, up to 65536 points) (`binding.ADAPTIVE`; on a
machine whose other load leaves the threads no core it is not). An idle thread spins for
twice the longest stretch of calls the caller runs alone between two pooled levels (at least
`binding.SPIN_S`, at most 200 us; time it was preempted does not count), then sleeps.
`GRIDSYNC_POOL_TRACE=1` in the environment when the pool starts times the pool per level
(`NativeLoop.pool_stats`, `TRACE_FIELDS`; `benchmarks/parallel.py --trace`). Results are bit-identical to one thread: every FMU gets the
same calls in the same order, every buffer the same values. Calls of pinned instances (FMUs
not known to be safe to call from several threads: `Master`) are always made on the caller's
thread. Iterated algebraic loops and the recording's reads run on the caller, in order.

An iterated loop whose FMUs are all isolated in one host process is iterated in that host
(`hostloop`: the loop's segment becomes one call of the isolation shim, with the same calls,
arithmetic and convergence test; failures are raised as this executor raises them).

Modules: `executor.c` (the C source), `binding` (its build, structures, the program),
`hostloop` (loops iterated in an isolation host).
"""
from __future__ import annotations

import weakref
from typing import Callable

import numpy as np

from harness.master.actions import loop_error
from harness.master.derivatives import derivative_loop_error
from harness.master.errors import MasterError
from harness.master.native.binding import (DONE, EVENT, FMU_ERROR, FULL, LIMIT, LOOP, NONFINITE,
                                           NativeUnavailable, Program, State, library)

#: rows per chunk handed to the recorder, and the most wall time between two chunks (the
#: recorder's writer thread keeps at most two more: a crash loses at most three chunks)
ROWS = 500
WALL_LIMIT = 0.05

#: the pool's own timing, per level index of its lists (`GRIDSYNC_POOL_TRACE=1` in the
#: environment when the pool starts; executor.c's TR_* fields): `pool_stats()["trace"]`
TRACE_LEVELS = 16
TRACE_FIELDS = ("pooled", "setup", "own", "spin", "sleep", "sleeps", "caller_chains", "wake",
                "work", "worker_chains", "worker_slept", "lag", "serial", "serials", "idle",
                 "idle_long")

__all__ = ["DONE", "EVENT", "FULL", "LIMIT", "NativeLoop", "NativeUnavailable", "Program", "ROWS",
           "WALL_LIMIT", "nonfinite_error"]


def nonfinite_error(label: str, value: float, time: float, function: str) -> MasterError:
    """A non-finite output stops the run, naming the variable and the time: the same error and
    message as the Python loop's check (`harness.master.health`)."""
    from harness.master.health import NonFiniteError

    return NonFiniteError(label, value, time)


class NativeLoop:
    """One master's program in C and the state it runs on.

    `state` holds the time grid and the run's position; the master writes its fields before a
    call and reads them after (`Master._to_native` / `_from_native`)."""

    def __init__(self, program: Program, slot_labels: dict[int, str]):
        self.lib = library()
        self.program = program
        self.struct = program.finish()
        self.state = State()
        self.state.wall_limit = WALL_LIMIT
        self.state.check_finite = 1
        self.state.max_points = 2 ** 62
        self.slot_labels = slot_labels
        self._p = _addr(self.struct)
        self._s = _addr(self.state)
        self._close_pool = (weakref.finalize(self, self.lib.gs_pool_destroy, program.pool)
                            if program.pool is not None else None)

    @property
    def threads(self) -> int:
        """The threads the loop runs on (1: no pool)."""
        return self.program.nthreads if self.program.pool is not None else 1

    def pooled_share(self) -> float | None:
        """The share of the points stepped so far that ran on the pool (None: no pool)."""
        if self.program.pool is None or self._close_pool is None or not self._close_pool.alive:
            return getattr(self, "_last_share", None)
        self._stats()
        return self._last_share

    def pool_stats(self) -> dict | None:
        """The pool's figures so far (None: no pool): `points`, `pooled` points, `calibrated`
        points (those timed call by call: `Program.plist_arrays`' cost_total), `spin_s`,
        `wrapped` points (whose first level ran with the last point's last level as one
        synchronization), and `trace` (per level: `TRACE_FIELDS`) when the pool is traced."""
        if self.program.pool is None:
            return None
        if self._close_pool is not None and self._close_pool.alive:
            self._stats()
        return getattr(self, "_last_stats", None)

    def _stats(self) -> None:
        import ctypes
        out = (ctypes.c_int64 * 5)()
        self.lib.gs_pool_stats(self.program.pool, out)
        self._last_share = out[1] / out[0] if out[0] else 0.0
        self._last_stats = {"points": out[0], "pooled": out[1], "calibrated": out[2],
                            "spin_s": out[3] * 1e-9, "wrapped": out[4]}
        trace = np.zeros((TRACE_LEVELS, len(TRACE_FIELDS)))
        if self.lib.gs_pool_trace(self.program.pool, trace.ctypes.data):
            self._last_stats["trace"] = {f: trace[:, j].copy() for j, f in enumerate(TRACE_FIELDS)}

    def close(self) -> None:
        """Stop the pool's threads (the loop must not be run after this)."""
        if self._close_pool is not None:
            if self._close_pool.alive:
                self._stats()
            self._close_pool()

    def span(self) -> int:
        return self.lib.gs_span(self._p, self._s)

    def finish_point(self) -> int:
        return self.lib.gs_finish_point(self._p, self._s)

    def record_row(self) -> int:
        return self.lib.gs_record_row(self._p, self._s)

    def rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The buffered rows (views; valid until `clear_rows`)."""
        n = self.state.nrows
        return self.program.times[:n], self.program.rows[:n, :self.program.ncols]

    def clear_rows(self) -> None:
        self.state.nrows = 0

    def flush(self, recorder) -> None:
        """The buffered rows to the recorder, as one chunk when it takes chunks."""
        if self.state.nrows == 0:
            return
        times, rows = self.rows()
        self.clear_rows()
        write_rows: Callable | None = getattr(recorder, "write_rows", None)
        if write_rows is not None:
            write_rows(times, rows)
        else:
            for t, row in zip(times, rows):
                recorder.write(float(t), row)

    def error(self, code: int) -> Exception:
        """The exception for a failed call (`code` < 0), as the Python loop raises it."""
        s = self.state
        if code == FMU_ERROR:
            inst, fname, timed = self.program.meta[s.err_id]
            exc = inst.error(s.err_status, fname)
            if not timed:
                return exc
            return exc.at_time(s.t_from, s.t_to) if s.err_phase == 0 else exc.at_time(s.time)
        if code == LOOP:
            make = derivative_loop_error if s.err_derivative else loop_error
            loop = (self.program.dloops if s.err_derivative else self.program.loops)[s.err_segment]
            return make(loop, s.time, s.max_iterations, s.err_residual, s.tolerance)
        if code == NONFINITE:
            _, fname, _ = self.program.meta[s.err_id]
            label = self.slot_labels.get(s.err_slot, f"slot {s.err_slot}")
            return nonfinite_error(label, float(self.program.values[s.err_slot]), s.time, fname)
        return MasterError(f"native executor: unexpected status {code}")



def _addr(struct) -> int:
    import ctypes
    return ctypes.addressof(struct)
