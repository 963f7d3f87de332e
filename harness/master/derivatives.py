"""The derivative pass (linear input extrapolation): the value pass's batches with
fmi2GetRealOutputDerivatives / fmi2SetRealInputDerivatives on `dvalues` / `din_vals`, which
have the layout of `values` / `in_vals`; only for FMUs that declare the capability.

A derivative action is ``(fn, handle, vrs, n, orders, ptr, copy, instance, fname)``; `copy` is
None or ``(src, dst, a)``: ``dst[:] = a * dvalues[src]`` since d(a*y + b)/dt = a dy/dt.
"""
from __future__ import annotations

import logging
import math
from ctypes import c_int, c_size_t
from typing import NamedTuple

import numpy as np

from harness.master.actions import ptr, vrs
from harness.master.errors import MasterError
from harness.master.graph import Loop
from harness.master.ports import Link, Unit
from harness.master.schedule import GetPlan, Schedule, SetPlan

log = logging.getLogger("harness.master")


def derives(unit: Unit) -> bool:
    """The unit's FMU provides output derivatives (order 1)."""
    return (unit.archive.max_output_derivative_order >= 1
            and unit.instance.lib.raw_fmi2GetRealOutputDerivatives is not None)


def interpolates(unit: Unit) -> bool:
    """The unit's FMU accepts input derivatives."""
    return (unit.archive.can_interpolate_inputs
            and unit.instance.lib.raw_fmi2SetRealInputDerivatives is not None)


def _orders(n: int):
    return (c_int * max(1, n))(*([1] * n))


def _get_action(unit: Unit, plan: GetPlan, dvals: np.ndarray) -> tuple | None:
    if not derives(unit):
        return None
    n = len(plan.ports)
    return (unit.instance.lib.raw_fmi2GetRealOutputDerivatives, unit.instance.handle,
            vrs([p.var.vr for p in plan.ports]), c_size_t(n), _orders(n), ptr(dvals, plan.first),
            None, unit.instance, "fmi2GetRealOutputDerivatives")


def _set_action(unit: Unit, plan: SetPlan, schedule: Schedule, dvals: np.ndarray,
                din_vals: np.ndarray, own_buffers: list[np.ndarray]) -> tuple | None:
    if not interpolates(unit):
        return None
    fn, handle = unit.instance.lib.raw_fmi2SetRealInputDerivatives, unit.instance.handle
    ports = [schedule.node_port[n] for n in plan.nodes]
    if any(p.var.variability == "discrete" for p in ports):
        # discrete inputs have no derivative: the continuous ones in a buffer of their own
        keep = [n for n, p in zip(plan.nodes, ports) if p.var.variability != "discrete"]
        if not keep:
            return None
        links = [schedule.link(n) for n in keep]
        src = np.array([schedule.source_slot(lk) for lk in links], dtype=np.intp)
        own = np.zeros(len(keep))
        own_buffers.append(own)
        return (fn, handle, vrs([lk.tgt.var.vr for lk in links]), c_size_t(len(keep)),
                _orders(len(keep)), ptr(own, 0), (src, own, np.array([lk.a for lk in links])),
                unit.instance, "fmi2SetRealInputDerivatives")
    n = len(plan.links)
    if plan.direct:
        target, copy = ptr(dvals, plan.start), None
    else:
        target = ptr(din_vals, plan.start)
        copy = (plan.src_idx, din_vals[plan.start:plan.start + n], plan.a)
    return (fn, handle, vrs([lk.tgt.var.vr for lk in plan.links]), c_size_t(n), _orders(n),
            target, copy, unit.instance, "fmi2SetRealInputDerivatives")


class DerivativePass(NamedTuple):
    segments: list[tuple[Loop | None, list[tuple], list[tuple]]]   # (loop, torn, body actions)
    sets: list[tuple]             # Jacobi: every input derivative, before the step
    gets: list[tuple]             # Jacobi: every output derivative, after the step
    own_buffers: list[np.ndarray]  # keeps the discrete-free input buffers alive
    notes: list[str]              # which components are held, and why


def bind_derivative_pass(schedule: Schedule, units: dict[str, Unit],
                         links: dict[tuple[str, str], Link], dvals: np.ndarray,
                         din_vals: np.ndarray) -> DerivativePass:
    segments, sets, gets, own = [], [], [], []
    for loop, torn, body in schedule.segments:
        torn_actions = [_set_action(units[p.unit], p, schedule, dvals, din_vals, own) for p in torn]
        body_actions = [_get_action(units[p.unit], p, dvals) if isinstance(p, GetPlan)
                        else _set_action(units[p.unit], p, schedule, dvals, din_vals, own)
                        for p in body]
        torn_actions = [a for a in torn_actions if a is not None]
        body_actions = [a for a in body_actions if a is not None]
        segments.append((loop, torn_actions, body_actions))
        sets += torn_actions + [a for a in body_actions if a[8] == "fmi2SetRealInputDerivatives"]
        gets += [a for a in body_actions if a[8] == "fmi2GetRealOutputDerivatives"]
    return DerivativePass(segments, sets, gets, own, _held_notes(units, links))


def _held_notes(units: dict[str, Unit], links: dict[tuple[str, str], Link]) -> list[str]:
    held_targets, held_sources = [], set()
    for src, tgt, _, _ in links.values():
        tu, su = units[tgt.component], units[src.component]
        if not interpolates(tu):
            held_targets.append(tu.name)
        elif not derives(su):
            held_sources.add(su.name)
    notes = []
    for name in dict.fromkeys(held_targets):
        notes.append(f"input extrapolation: component {name!r} ({units[name].archive.label}) does "
                     "not declare canInterpolateInputs; its inputs are held over each step")
    for name in sorted(held_sources):
        notes.append(f"input extrapolation: component {name!r} ({units[name].archive.label}) does "
                     "not declare maxOutputDerivativeOrder >= 1; the inputs it drives are held over "
                     "each step")
    for note in notes:
        log.info(note)
    return notes


def run_dactions(actions, dvals: np.ndarray) -> None:
    take = np.take
    for fn, handle, vrs_, n, orders, ptr_, copy, inst, fname in actions:
        if copy is not None:
            src, dst, a = copy
            take(dvals, src, out=dst, mode="clip")
            if a is not None:
                dst *= a
        status = fn(handle, vrs_, n, orders, ptr_)
        if status > 1:
            raise inst.error(status, fname)


def iterate_derivatives(loop: Loop, torn, body, dvals: np.ndarray, tolerance: float,
                        max_iterations: int, time: float) -> None:
    """The loop's linearization by the same fixed-point iteration as its values."""
    residual = math.inf
    for _ in range(max_iterations):
        run_dactions(torn, dvals)
        run_dactions(body, dvals)
        residual = 0.0
        for *_, copy, inst, fname in torn:
            if copy is None:
                continue
            src, dst, a = copy
            new = dvals[src] if a is None else dvals[src] * a
            err = np.abs(new - dst) / np.maximum(1.0, np.abs(new))
            residual = max(residual, float(np.max(err)))
        if residual <= tolerance:
            return
    raise derivative_loop_error(loop, time, max_iterations, residual, tolerance)


def derivative_loop_error(loop: Loop, time: float, max_iterations: int, residual: float,
                          tolerance: float) -> MasterError:
    """A loop's derivatives did not converge (the same message from either executor)."""
    return MasterError(
        f"algebraic loop {loop}: the time derivatives did not converge at t = {time:.9g} s "
        f"in {max_iterations} iterations (relative change {residual:.3g}, "
        f"tolerance {tolerance:g}); use input_extrapolation = 'hold' or more loop_max_iterations")
