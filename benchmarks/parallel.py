"""Threads of the native executor: plants of 50, 200 and 1000 converters (phasor), 50 in EMT
and Case B, each with `threads = 1` and `threads = 2` in the same run.

    python benchmarks/parallel.py                        # 0.1 s simulated per phasor plant
    python benchmarks/parallel.py --quick                # N = 50, EMT 50 and Case B, short
    python benchmarks/parallel.py --sizes 200 1000 --repeat 3 --no-emt --no-case-b --no-vendor

The plants are `benchmarks/plant_scale.py`'s (FFC-PLL turbines on feeders behind a collector
bus, 0.5 p.u. fault 0.04-0.08 s) and `benchmarks/emt_scale.py`'s EMT plant (the same with cable
charging, 5 us steps); the network FMU is exported on demand into the usual cache, so only the
first run of a size pays the export. "vendor N, isolated" (`--vendor`, default 50) is the plant
of N vendor-style C converters of `benchmarks/isolation_overhead.py`, with the default isolation
(the converters in shared host processes, one message per host and point on any thread count;
its CPU figure is this process's only). Each case is compiled once and run by the master with
every thread count in turn, `--repeat` times (threads 1, 2, 1, 2, ...: a change of the
machine's load hits both alike), in one process, rows to results.csv (no Parquet), with the
scenario's recording defaults; the figures are the medians.

Figures per case and thread count: run seconds per simulated second (wall, the loop after
initialization), CPU seconds per simulated second (every thread of the process), the speed-up
against one thread, the share of points run on the pool (and of those wrapped: their first
level ran with the last point's last one, two synchronizations a point) and where one
thread's time goes:
inside the converters' FMI calls (steps, reads, sets), inside the network's (the serial part),
handing rows to the writer (recording), and the rest (the executor itself and the Python
between spans); and the bound the measured costs put on the speed-up (the network's calls
between the converters' levels are serial). The FMU figures are the executor's own cost measurement (8 points timed call
by call on one thread every 4096 points, summed over the run) of the two-thread run. Targets on
a quiet 2-core machine: speed-up >= 1.7 at N = 200 and 1000; Case B and the isolated vendor plant
not slower on 2 threads; N = 1000 at <= 10 s per simulated second.
`--trace` adds, per case run on threads, where the pool's time goes level by level (the
caller's publication of a job, its own calls, its wait; the workers' wake-up delay, work and
sleeps; the levels run on the caller alone), from the executor's opt-in timing.
The machine's load average is printed before and after: on a shared machine the wall times are
not the machine's, and the speed-up is bounded by the cores the others leave.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))

from emt_scale import emt_plant_text  # noqa: E402
from plant_scale import SIZES, scenario_text  # noqa: E402

import numpy as np  # noqa: E402


def compiled_system(path: Path):
    from harness.scenario.load import load
    from harness.scenario.powersystem import compile_scenario

    return compile_scenario(load(path, [])).system


def run_once(system, threads: int, folder: Path) -> dict:
    """One run of `system` on `threads`: wall and CPU of the loop, time in flush, FMU costs."""
    from harness.master.engine import Master
    from harness.master.native import NativeLoop
    from harness.results.writer import CsvRecorder

    spent = {"flush": 0.0}
    flush = NativeLoop.flush

    def timed_flush(self, recorder):
        t0 = time.perf_counter()
        try:
            flush(self, recorder)
        finally:
            spent["flush"] += time.perf_counter() - t0

    master = Master(replace(system, options=replace(system.options, threads=threads)))
    loop = master._run_loop

    def timed_loop(recorder, progress):
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            loop(recorder, progress)
        finally:
            spent["loop"], spent["cpu"] = time.perf_counter() - t0, time.process_time() - c0
    master._run_loop = timed_loop
    NativeLoop.flush = timed_flush
    try:
        master.run(CsvRecorder(folder, parquet=False))
    finally:
        NativeLoop.flush = flush
    costs = {"network": 0.0, "converters": 0.0}
    native = master._native
    stats = native.pool_stats() if native is not None else None
    if stats is not None and stats["calibrated"]:
        # every calibration's per-chain seconds (a chain is calls on one instance), by instance
        program = native.program
        for arrays in program.plist_arrays:
            for pos, task in enumerate(arrays["order"]):
                if not arrays["chain"][pos]:
                    continue
                ident = (program.steppers[-1 - task].id if task < 0
                         else program.actions[task].id)
                which = "network" if program.meta[ident][0].name == "network" else "converters"
                costs[which] += float(arrays["cost_total"][pos]) / stats["calibrated"]
    return {"wall": spent["loop"], "cpu": spent["cpu"], "flush": spent["flush"],
            "costs": costs if stats and stats["calibrated"] else None,
            "bound": bound(native, threads) if stats and stats["calibrated"] else None,
            "threads": native.threads if native else 1,
            "pooled": native.pooled_share() if native is not None else None,
            "wrapped": stats["wrapped"] / stats["points"] if stats and stats["points"] else None,
            "spin_us": 1e6 * stats["spin_s"] if stats else None,
            "trace": stats.get("trace") if stats else None, "points": stats["points"] if stats else None}


def bound(native, threads: int) -> float | None:
    """The speed-up the point's measured costs allow on `threads` (no synchronization cost,
    no recording): each level on the pool takes its largest share (its chains dealt
    costliest first to the least loaded thread: the best balance; the executor keeps the small
    chains in contiguous runs instead, within one small chain of it), the others take their
    sum. With the wrap list (a pooled point's last level runs with the next point's first:
    executor.c's `wrapping`) those two are one level, each instance's chains in them one.
    None without a point list (Jacobi, iterated loops)."""
    program = native.program
    point = program._lists.get("point", -1)
    if point < 0:
        return None
    arrays = program.plist_arrays[point]
    per = arrays["cost_total"] / native.pool_stats()["calibrated"]
    level_costs = [[per[p] for p in range(a, b) if arrays["chain"][p]]
                   for a, b in zip(arrays["level0"][:-1], arrays["level0"][1:])]
    wrap = program._lists.get("wrap", -1)
    if wrap >= 0 and len(level_costs) >= 3:
        heads = np.flatnonzero(program.plist_arrays[wrap]["chain"])
        joined = [sum(per[q] for q in program._wrap_from[2 * h:2 * h + 2] if q >= 0)
                  for h in heads]
        level_costs = [joined] + level_costs[1:-1]
    serial = parallel = 0.0
    for costs in level_costs:
        costs = sorted(costs, reverse=True)
        load = [0.0] * threads
        for c in costs:
            load[load.index(min(load))] += c
        serial += sum(costs)
        parallel += max(load) if len(costs) > 1 else sum(costs)
    return serial / parallel if parallel > 0 else None


def measure(name: str, system, stop: float, thread_counts, repeat: int) -> list[dict]:
    """Medians of `repeat` runs per thread count (interleaved), per simulated second."""
    sim = stop - system.options.start
    runs: dict[int, list[dict]] = {t: [] for t in thread_counts}
    with tempfile.TemporaryDirectory(prefix="parallel-") as tmp:
        for i in range(repeat):
            for t in thread_counts:
                runs[t].append(run_once(system, t, Path(tmp) / f"t{t}-{i}"))
    points_per_s = 1.0 / system.options.step

    def med(t, key):
        return statistics.median(r[key] for r in runs[t])
    # the cost split from a pooled run (its calibrations time every call on one thread)
    split = next((r["costs"] for t in thread_counts for r in runs[t] if r["costs"]), None)
    base = med(thread_counts[0], "wall")
    rows = []
    for t in thread_counts:
        row = {"case": name, "threads": t, "ran_on": runs[t][0]["threads"],
               "pooled": runs[t][-1]["pooled"], "spin_us": runs[t][-1]["spin_us"],
               "wrapped": runs[t][-1]["wrapped"], "trace": runs[t][-1]["trace"],
               "points": runs[t][-1]["points"],
               "wall_per_s": med(t, "wall") / sim, "cpu_per_s": med(t, "cpu") / sim,
               "speedup": base / med(t, "wall"), "recording_per_s": med(t, "flush") / sim,
               "walls": [r["wall"] / sim for r in runs[t]], "bound": runs[t][-1]["bound"]}
        if split is not None:
            row["network_per_s"] = split["network"] * points_per_s
            row["converters_per_s"] = split["converters"] * points_per_s
        rows.append(row)
    return rows


def load_average() -> str:
    return ", ".join(f"{x:.1f}" for x in os.getloadavg())


def table(rows: list[dict], load_before: str) -> str:
    head = ("case", "threads", "points on the pool (wrapped)", "run s per sim s (runs)",
            "CPU s per sim s",
            "speed-up", "bound", "converters s", "network s", "recording s", "rest s (1 thread)")
    lines = [" | ".join(head), " | ".join("---" for _ in head)]

    def f(v):
        return "n/a" if v is None else f"{v:.2f}"
    for r in rows:
        conv, net = r.get("converters_per_s"), r.get("network_per_s")
        rest = (r["wall_per_s"] - conv - net - r["recording_per_s"]
                if conv is not None and r["threads"] == 1 else None)
        pooled = "n/a" if r["pooled"] is None else f"{100 * r['pooled']:.0f} %"
        if r["wrapped"] is not None:
            pooled += f" ({100 * r['wrapped']:.0f} %)"
        walls = " ".join(f"{w:.2f}" for w in r["walls"])
        lines.append(" | ".join((r["case"], f"{r['threads']} (ran on {r['ran_on']})", pooled,
                                 f"{f(r['wall_per_s'])} ({walls})", f(r["cpu_per_s"]),
                                 f(r["speedup"]), f(r["bound"]), f(conv), f(net), f(r["recording_per_s"]),
                                 f(rest))))
    lines.append("")
    lines.append("run s: the median of the runs in brackets; converters / network: seconds inside "
                 "their FMI calls per simulated second, on one thread (the executor's calibration "
                 "timings); recording: handing rows to the writer, on the master's thread; rest: "
                 "the executor and the Python between spans")
    lines.append("bound: the speed-up the measured costs allow on that many threads (each level on "
                 "the pool its largest share, the network's calls between them serial; no "
                 "synchronization, no recording)")
    lines.append("points on the pool: the share of points whose levels ran on several threads "
                 "(every 4096 points the executor times 256, alternately in order and on the "
                 "pool, and keeps the faster); wrapped: the share whose first level ran with the "
                 "last point's last level (two synchronizations a point instead of three)")
    lines.append(f"load average before: {load_before}, after: {load_average()} "
                 f"on {os.cpu_count()} cores")
    return "\n".join(lines)


def trace_table(rows: list[dict]) -> str:
    """`--trace`: where a pooled run's wall time goes per point, level by level (the last run
    of each case and thread count > 1; executor.c's TR_* figures)."""
    head = ("case", "threads", "level", "jobs per point", "caller: publish us", "own us",
            "wait us (asleep %)", "worker: wake-up us", "work us", "slept %", "alone us per point")
    lines = [" | ".join(head), " | ".join("---" for _ in head)]
    for r in rows:
        tr, points = r.get("trace"), r.get("points")
        if not tr or not points:
            continue
        for lv in range(len(tr["pooled"])):
            jobs, alone = tr["pooled"][lv], tr["serials"][lv]
            if not jobs and not alone:
                continue
            name = "wrap" if lv == len(tr["pooled"]) - 1 else str(lv)
            if not jobs:
                lines.append(" | ".join((r["case"], str(r["threads"]), name, "0", "", "", "", "",
                                         "", "", f"{1e6 * tr['serial'][lv] / points:.2f}")))
                continue
            per = {k: 1e6 * tr[k][lv] / jobs for k in ("setup", "own", "spin", "sleep", "wake",
                                                        "work")}
            wait = per["spin"] + per["sleep"]
            lines.append(" | ".join((
                r["case"], str(r["threads"]), name, f"{jobs / points:.2f}", f"{per['setup']:.2f}",
                f"{per['own']:.2f}", f"{wait:.2f} ({100 * tr['sleeps'][lv] / jobs:.0f})",
                f"{per['wake']:.2f}", f"{per['work']:.2f}",
                f"{100 * tr['worker_slept'][lv] / jobs:.0f}", "")))
    lines.append("")
    lines.append("per job of a pooled level: publish (the claims, a futex wake-up when a thread "
                 "sleeps), the caller's own calls, its wait for the others (spinning or asleep); "
                 "a worker's delay from the publication to its first claim, its work, the jobs it "
                 "slept before; alone: a level run on the caller between pooled ones (the "
                 "network's calls), per point; wrap: the level joining a point's last calls to "
                 "the next point's first")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[50, 200, 1000],
                    choices=sorted(SIZES))
    ap.add_argument("--stop", type=float, default=0.1, help="simulated seconds per phasor plant")
    ap.add_argument("--emt-stop", type=float, default=0.02,
                    help="simulated seconds of the EMT plant (4000 steps of 5 us)")
    ap.add_argument("--emt-size", type=int, default=50, choices=sorted(SIZES))
    ap.add_argument("--threads", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1, help="runs per thread count (medians)")
    ap.add_argument("--no-emt", action="store_true", help="skip the EMT plant")
    ap.add_argument("--no-case-b", action="store_true", help="skip Case B")
    ap.add_argument("--vendor", type=int, default=50, choices=[10, 50, 200],
                    help="converters of the isolated vendor plant")
    ap.add_argument("--no-vendor", action="store_true", help="skip the isolated vendor plant")
    ap.add_argument("--trace", action="store_true",
                    help="time the pool's synchronization level by level (GRIDSYNC_POOL_TRACE)")
    ap.add_argument("--quick", action="store_true",
                    help="N = 50 for 0.05 s, the EMT plant for 0.005 s, and Case B")
    args = ap.parse_args(argv)
    if args.quick:
        args.sizes, args.stop, args.emt_stop, args.vendor = [50], 0.05, 0.005, 10
    if args.trace:
        os.environ["GRIDSYNC_POOL_TRACE"] = "1"      # read when a pool starts
    before = load_average()
    rows = []
    with tempfile.TemporaryDirectory(prefix="parallel-plants-") as tmp:
        cases = [(f"plant N = {n}", scenario_text(n, args.stop), args.stop) for n in args.sizes]
        if not args.no_emt:
            cases.append((f"EMT plant N = {args.emt_size}",
                          emt_plant_text(args.emt_size, args.emt_stop), args.emt_stop))
        for i, (name, text, stop) in enumerate(cases):
            path = Path(tmp) / f"case_{i}.toml"
            path.write_text(text)
            rows += measure(name, compiled_system(path), stop, args.threads, args.repeat)
            print(f"{name}: done", file=sys.stderr)
        if not args.no_vendor:
            from isolation_overhead import vendor_plant
            system = vendor_plant(Path(tmp), args.vendor, args.stop)
            rows += measure(f"vendor N = {args.vendor}, isolated", system, args.stop,
                            args.threads, args.repeat)
            print("vendor plant: done", file=sys.stderr)
    if not args.no_case_b:
        system = compiled_system(ROOT / "scenarios/case_b_ffc.toml")
        rows += measure("Case B (FFC)", system, system.options.stop, args.threads, args.repeat)
    print(table(rows, before))
    if args.trace:
        print()
        print(trace_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
