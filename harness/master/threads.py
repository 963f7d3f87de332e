"""How many threads the native executor runs on, and which FMUs it may call from several.

`[simulation] threads` (`Options.threads`): None is `DEFAULT_THREADS`, the cores this process
may run on (`available_cores`); 1 is the serial loop. `benchmarks/parallel.py --sizes 200 1000
--repeat 3 --stop 0.05` on the 2-core machine at load 0.2-0.8, interleaved with the previous
executor (dealt in turn, one chain per claim) in the same minutes: N = 200 1.57x and 1.40x
(2.0 -> 1.27-1.50 s per simulated second; before 1.23x and 1.25x, 1.69), N = 1000 7.2-8.7 s per
simulated second on 2 threads (before 9.6-11.6; one thread 11-16); the measured costs bound
the speed-up at 1.71 (N = 200) and 1.73 (N = 1000). The full benchmark at load 0.7-0.8: N = 50
1.04x, the EMT plant of 50 1.40x, the isolated vendor plant of 50 1.04x, Case B 0.03 s either
way. With both threads on a core, a pooled level at N = 200 took 0.51x (steps and reads), 0.44x
(sets and derivative reads) and 0.36x (derivative sets) of its time on one thread at best (the
fastest of 1000 points). With no core free (load 2-21) the adaptive check keeps the loop serial
within a few points (0.81-1.15x measured), so the default costs little where it cannot gain. The
costs the executor measures bound the speed-up on two cores at about 1.7 at N = 200 and 1.75 at
N = 1000: the network's calls between the converters' levels are serial (at N = 200 about 17 us
of a 100 us point, the fastest measured: the network FMU evaluates all its equations twice in
each pass, for the grid's current and then for the bus voltages, about 3.5-4 us each).
A run with isolated FMUs pools too: an isolated instance's queued step is never chained
with its reads (`binding.fuse`), so the isolation shim still sends one message per host and point
(a plant of 10 isolated vendor converters: 1.00 per point on 1 and 2 threads; chained it was
10.35); the plants of 50 and 200 isolated vendor converters ran 0.84x and 0.88x the time of one
thread on 2 (load 2.4-3.4). Campaigns give each case cores // local workers (`harness/campaign`). `threads = N` asks
for N (at most the cores this process may run on are useful).

FMI 2.0 says nothing about calling the instances of one FMU from several threads at once, so
GridSync decides per component (`concurrent_calls`):
- an isolated instance is safe to call from any thread (the isolation shim serializes its
  calls under one lock; the hosts of a point step in parallel anyway, `harness/fmu/isolation`),
  but it is only when the component says `thread_safe = true`: a round trip to a host spins on
  both sides, and several at once were slower than one after the other on a busy 2-core machine
  (plants of vendor converters, `benchmarks/isolation_overhead.py`), so by default its calls
  stay on the master's thread;
- an FMU that declares canBeInstantiatedOnlyOncePerProcess keeps its state in globals: its
  calls stay on the master's thread, whatever the component says;
- otherwise the component's `thread_safe` when given (the user's word for a vendor FMU);
- otherwise only FMUs built by the GridSync exporter, whose generated code keeps all its state
  in the instance (no writable globals), are called from several threads.
The calls of every other FMU are made on the master's thread, the one that instantiated them,
so no two of them ever run at once (they may run while safe FMUs run on other threads).
"""
from __future__ import annotations

import os

from harness.errors import UserError
from harness.master.ports import Unit

#: the pool's threads are at most this many (executor.c's GS_MAX_THREADS)
MAX_THREADS = 64


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


#: threads when the scenario names none: every core this process may run on (module doc)
DEFAULT_THREADS = min(available_cores(), MAX_THREADS)


def thread_count(threads: int | None) -> int:
    """The threads to run on: `threads`, or `DEFAULT_THREADS` when None."""
    if threads is None:
        return DEFAULT_THREADS
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= MAX_THREADS:
        raise UserError(f"simulation.threads: expected a whole number from 1 to {MAX_THREADS}, "
                        f"got {threads!r}")
    return threads


def concurrent_calls(unit: Unit) -> tuple[bool, str]:
    """Whether the unit's instance may be called from any thread of the pool, and why."""
    said = unit.component.thread_safe
    if unit.isolated:
        if said:
            return True, "isolated, thread_safe = true"
        return False, "isolated: one host at a time unless thread_safe = true"
    if unit.archive.only_once_per_process:
        return False, "canBeInstantiatedOnlyOncePerProcess"
    if said is not None:
        return bool(said), "thread_safe = " + ("true" if said else "false")
    if unit.archive.built_by_gridsync:
        return True, "built by the GridSync exporter"
    return False, "not known to be thread-safe (thread_safe = true to allow)"
