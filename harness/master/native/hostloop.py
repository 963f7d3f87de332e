"""Algebraic loops iterated inside the host process of their isolated FMUs.

When every call of an iterated loop goes to isolated instances served by one host process
(`harness.fmu.isolation`), the executor would send one message per read (a Gauss-Seidel chain
needs each value before it sets the next input). Instead the loop's calls and convergence test
are handed to that host once (`isolation.define_loop`), and the loop's segment becomes one
action, the shim's gsiso_loop_run, which iterates it there in one message per point, followed
by one no-op read per get of the loop (gsiso_loop_read) on which the executor runs its usual
finiteness check. The host performs the same calls with the same floating-point operations in
the same order as executor.c's run_segments, so values, iteration counts and residuals are
bit-identical; a failure is reported as the master's own iteration would report it
(`HostLoop.error`). Loops with in-process members or members in several hosts keep the
executor's iteration; `harness.master.hosting` places a loop's isolated members in one host
whatever their binaries (a controller and its plant), so that such a loop is iterated here.
"""
from __future__ import annotations

import ctypes
from typing import Callable

import numpy as np

from harness.master.actions import loop_error
from harness.master.graph import Loop


def _address(obj) -> int:
    if obj is None:
        return 0
    if isinstance(obj, np.ndarray):
        return obj.ctypes.data
    if isinstance(obj, ctypes.Array):
        return ctypes.addressof(obj)
    return ctypes.cast(obj, ctypes.c_void_p).value or 0


class HostLoop:
    """One loop iterated in a host: its shim handle, and the error its failure raises.

    `functions`: the addresses of the shim's gsiso_loop_run and gsiso_loop_read; `clock()`
    gives the master's time at the failing point (set once the executor exists)."""

    def __init__(self, handle: int, loop: Loop, first, tolerance: float, max_iterations: int):
        from harness.fmu import isolation
        self.handle, self.loop, self.first = handle, loop, first
        self.functions = isolation.loop_functions()
        self.tolerance, self.max_iterations = tolerance, max_iterations
        self.clock: Callable[[], float] = lambda: float("nan")

    def error(self, status: int, function: str) -> Exception:
        """What the master's own iteration raises: no convergence (the same message), or the
        member's failed call (the shim blames the instance and the function), at the point."""
        from harness.fmu import isolation
        outcome, _, residual = isolation.loop_outcome(self.handle)
        t = self.clock()
        if outcome == isolation.LOOP_NOT_CONVERGED:
            return loop_error(self.loop, t, self.max_iterations, residual, self.tolerance)
        return self.first.error(status, function).at_time(t)


def define(loop: Loop, torn: list[tuple], body: list[tuple], values: np.ndarray,
           tolerance: float, max_iterations: int) -> HostLoop | None:
    """The loop of these value-pass actions (`harness.master.actions`) iterated in the host of
    its instances; None when they are not all isolated in one host (or it is too large)."""
    from harness.fmu import isolation
    calls = []
    for fn, handle, vrs_, n, ptr_, copy, inst, fname in list(torn) + list(body):
        if not getattr(inst, "isolated", False):
            return None
        is_set = fname == "fmi2SetReal"
        src = srcbuf = mul = add = 0
        if copy is not None:
            idx, _dst, a, b = copy
            if not isinstance(idx, np.ndarray) or idx.dtype != np.intp:
                return None
            src, srcbuf, mul, add = idx.ctypes.data, values.ctypes.data, _address(a), _address(b)
        calls.append((int(is_set), handle.value, _address(vrs_), n.value, _address(ptr_), src,
                      srcbuf, mul, add, int(not is_set)))
    handle = isolation.define_loop(calls, len(torn), tolerance, max_iterations)
    if handle is None:
        return None
    first = (list(torn) + list(body))[0][6]
    return HostLoop(handle, loop, first, tolerance, max_iterations)


__all__ = ["HostLoop", "define"]
