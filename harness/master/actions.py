"""The value pass bound to the FMUs: the schedule's batches as raw FMI calls on fixed buffers,
and the loops that run them (the master's hot path: no allocation per call).

An action is a tuple ``(fn, handle, vrs, n, ptr, copy, instance, fname)``: ``fn(handle, vrs,
n, ptr)`` is the raw fmi2GetReal / fmi2SetReal; `copy` is None or ``(src, dst, a, b)``: before
the call ``dst[:] = a * values[src] + b`` (`a` None: a plain gather).
"""
from __future__ import annotations

import ctypes
import math
from ctypes import POINTER, c_double, c_size_t, c_uint
from typing import NamedTuple

import numpy as np

from harness.master.errors import MasterError
from harness.master.graph import Loop
from harness.master.ports import Unit
from harness.master.schedule import GetPlan, Schedule, SetPlan


def ptr(array: np.ndarray, start: int):
    """A C pointer to array[start] (the array must outlive it)."""
    return ctypes.cast(array.ctypes.data + start * array.itemsize, POINTER(c_double))


def vrs(values: list[int]):
    """A C array of value references (never of length 0)."""
    return (c_uint * max(1, len(values)))(*values)


def get_action(unit: Unit, plan: GetPlan, values: np.ndarray) -> tuple:
    return (unit.instance.lib.raw_fmi2GetReal, unit.instance.handle,
            vrs([p.var.vr for p in plan.ports]), c_size_t(len(plan.ports)), ptr(values, plan.first),
            None, unit.instance, "fmi2GetReal")


def set_action(unit: Unit, plan: SetPlan, values: np.ndarray, in_vals: np.ndarray) -> tuple:
    n = len(plan.links)
    if plan.direct:
        target, copy = ptr(values, plan.start), None
    else:
        target = ptr(in_vals, plan.start)
        copy = (plan.src_idx, in_vals[plan.start:plan.start + n], plan.a, plan.b)
    return (unit.instance.lib.raw_fmi2SetReal, unit.instance.handle,
            vrs([lk.tgt.var.vr for lk in plan.links]), c_size_t(n), target, copy, unit.instance,
            "fmi2SetReal")


class ValuePass(NamedTuple):
    segments: list[tuple[Loop | None, list[tuple], list[tuple]]]   # (loop, torn, body actions)
    plain: list[tuple] | None     # every action in order, when there is no loop
    sets: list[tuple]             # every fmi2SetReal (Jacobi: all inputs, then step)
    gets: list[tuple]             # every fmi2GetReal (Jacobi: all outputs after the step)


def bind_value_pass(schedule: Schedule, units: dict[str, Unit], values: np.ndarray,
                    in_vals: np.ndarray) -> ValuePass:
    segments, sets, gets = [], [], []
    for loop, torn, body in schedule.segments:
        torn_actions = [set_action(units[p.unit], p, values, in_vals) for p in torn]
        body_actions = [get_action(units[p.unit], p, values) if isinstance(p, GetPlan)
                        else set_action(units[p.unit], p, values, in_vals) for p in body]
        segments.append((loop, torn_actions, body_actions))
        sets += torn_actions + [a for a in body_actions if a[7] == "fmi2SetReal"]
        gets += [a for a in body_actions if a[7] == "fmi2GetReal"]
    plain = ([a for _, t, b in segments for a in t + b]
             if all(loop is None for loop, _, _ in segments) else None)
    return ValuePass(segments, plain, sets, gets)


def run_actions(actions, vals: np.ndarray) -> None:
    take = np.take
    for fn, handle, vrs_, n, ptr_, copy, inst, fname in actions:
        if copy is not None:
            src, dst, a, b = copy
            take(vals, src, out=dst, mode="clip")
            if a is not None:
                dst *= a
                dst += b
        status = fn(handle, vrs_, n, ptr_)
        if status > 1:
            raise inst.error(status, fname)


def iterate(loop: Loop, torn, body, vals: np.ndarray, tolerance: float, max_iterations: int,
            time: float) -> None:
    """Fixed-point iteration of one loop's values until every torn input changes by at most
    ``tolerance * max(1, |value|)``."""
    residual = math.inf
    for _ in range(max_iterations):
        run_actions(torn, vals)
        run_actions(body, vals)
        residual = 0.0
        for _, _, _, _, _, (src, dst, a, b), inst, _ in torn:
            new = vals[src] if a is None else vals[src] * a + b
            err = np.abs(new - dst) / np.maximum(1.0, np.abs(new))
            k = int(np.argmax(err))
            if err[k] > residual:
                residual = float(err[k])
        if residual <= tolerance:
            return
    raise loop_error(loop, time, max_iterations, residual, tolerance)


def loop_error(loop: Loop, time: float, max_iterations: int, residual: float,
               tolerance: float) -> MasterError:
    """A loop's values did not converge (the same message from either executor)."""
    return MasterError(
        f"algebraic loop {loop} did not converge at t = {time:.9g} s in "
        f"{max_iterations} iterations: relative change {residual:.3g} on the "
        f"torn connection(s) {loop.torn_text} (tolerance {tolerance:g}); use algebraic_loops = "
        "'delay' or more loop_max_iterations")
