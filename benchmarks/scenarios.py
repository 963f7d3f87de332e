"""The master on the real scenarios: the native executor against the Python loop, same run.

    python benchmarks/scenarios.py [--repeat 2] [--converters 50] [--stop 1.2] [--only NAME ...]
                                   [--cosim-runs 5]

Cases: the paper's Case A (`scenarios/case_a_ffc.toml`), Case B (`scenarios/case_b_ffc.toml`)
and a plant of `--converters` 2 MW converters, one per node on a chain of 35 kV nodes (built
with the scenario front end; its CollectorNetwork_N<n>.fmu is exported on first use and cached).
Every case runs 1.2 s simulated at 50 us with rows every 1e-4 s, as the committed scenarios do.

Figures per case and executor, best of `--repeat` (wall time, as `cosim run` reports it):
  run_s       what `cosim run` calls run_s: open the FMUs, initialize (steady state), step,
              write results.csv and results.parquet in chunks (wall time)
  cpu_s       the same run's CPU time (this process): what a shared, loaded machine does
              not inflate
  loop_s      the stepping and writing alone (after `initialize()`)
  per sim s   run_s per simulated second
  us/FMU-step loop_s / (points * FMUs): master, FMUs and writing together
  FMU share   of loop_s, the wall time inside the FMUs' functions (doStep, get, set), from one
              more native run with the executor's timers on (they add ~50 ns per FMU call)
Both executors must give the same rows (checked here on the last run of each).

Then `cosim run` itself, each run a fresh process as a user starts it (`python -m harness.cli run
SCENARIO --quiet`, native executor, CSV and Parquet, figures included), `--cosim-runs` times on
every CPU this process may use and as many times pinned to one CPU (the first of them): the
`run_s` its summary.json reports (instantiation, initialization, stepping, results on disk),
minimum and median. Library imports that start before the run (pyarrow's, on a thread while the
scenario compiles) count in `compile_s`, not here; the table gives `total_s` too.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness.master.engine import Master  # noqa: E402
from harness.results.writer import CsvRecorder  # noqa: E402
from harness.scenario.load import load  # noqa: E402
from harness.scenario.powersystem import compile_scenario  # noqa: E402


def plant_toml(n: int, stop: float) -> str:
    """`n` converters of 2 MW, one per node on a chain of 0.3 km 35 kV sections."""
    lines = [f'[scenario]\nname = "plant of {n} converters"\n',
             f"[system]\ns_base_mva = {2.0 * n}\nf_nom = 50.0\n",
             "[grid]\nvoltage = 1.0\nr_pu = 0.01\nx_pu = 0.1\n",
             "[grid.fault]\nstart = 0.2\nclear = 0.7\nresidual = 0.5\n"]
    for k in range(1, n + 1):
        lines.append(f'[[nodes]]\nname = "n{k}"\nkv = 35.0\n')
    for k in range(1, n + 1):
        lines.append(f'[[branches]]\nfrom = "{"GCP" if k == 1 else f"n{k - 1}"}"\nto = "n{k}"\n'
                     "length_km = 0.3\nr_ohm_per_km = 0.1153\nx_ohm_per_km = 0.3299\n")
    for k in range(1, n + 1):
        lines.append(f'[[converters]]\nname = "vsc{k}"\nnode = "n{k}"\nrating_mw = 2.0\n'
                     "transformer = { r_pu = 0.002, x_pu = 0.05, s_mva = 2.0 }\n"
                     "i_normal = { d = 1.0, q = 0.0 }\ni_fault = { d = 0.0, q = -1.0 }\n"
                     'sync_method = "ffc"\n')
    lines.append(f"[simulation]\nstop = {stop}\nstep = 50e-6\n\n[simulation.output]\n"
                 "interval = 1e-4\n")
    return "\n".join(lines)


def run_once(system, folder: Path, profile: bool = False) -> tuple:
    """(run_s, loop_s, points, csv, seconds inside FMU calls (profile only), cpu_s) of one run."""
    c0, t0 = time.process_time(), time.perf_counter()
    master = Master(system)
    master.initialize()
    native = master._native            # the executor's timers: a benchmark-only switch
    if profile and native is not None:
        native.state.profile = 1
    t1 = time.perf_counter()
    recorder = CsvRecorder(folder)
    master.run(recorder)
    t2, c2 = time.perf_counter(), time.process_time()
    o = system.options
    fmu_s = native.state.fmu_seconds if profile and native is not None else float("nan")
    return t2 - t0, t2 - t1, round((o.stop - o.start) / o.step), recorder.path, fmu_s, c2 - c0


def cosim_runs(scenario: Path, runs: int, folder: Path, cpu: int | None) -> list[dict]:
    """The timings of `runs` fresh `cosim run` processes (pinned to `cpu` unless None)."""
    pin = (lambda: os.sched_setaffinity(0, {cpu})) if cpu is not None else None
    out = []
    for k in range(runs):
        target = folder / f"cosim_{scenario.stem}_{cpu}_{k}"
        subprocess.run([sys.executable, "-m", "harness.cli", "run", str(scenario), "--out",
                        str(target), "--quiet"], check=True, cwd=ROOT, preexec_fn=pin,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
        out.append(json.loads((target / "summary.json").read_text())["timings"])
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--converters", type=int, default=50)
    parser.add_argument("--stop", type=float, default=1.2)
    parser.add_argument("--only", nargs="*", default=None, help="case names (A, B, plant)")
    parser.add_argument("--cosim-runs", type=int, default=5,
                        help="fresh `cosim run` processes per case and CPU setting (0: none)")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        plant = tmp / f"plant_{args.converters}.toml"
        plant.write_text(plant_toml(args.converters, args.stop))
        cases = {"A": ROOT / "scenarios" / "case_a_ffc.toml",
                 "B": ROOT / "scenarios" / "case_b_ffc.toml", "plant": plant}
        rows = []
        for name, path in cases.items():
            if args.only and name not in args.only:
                continue
            compiled = compile_scenario(load(path, [f"simulation.stop={args.stop}"]))
            for note in compiled.notes:
                print(f"{name}: {note}", file=sys.stderr)
            system = compiled.system
            n_fmus = len(system.components)
            sim_s = system.options.stop - system.options.start
            result, frames = {}, {}
            for engine in ("native", "python"):
                sysx = replace(system, options=replace(system.options, engine=engine))
                best = None
                for r in range(args.repeat):
                    run_s, loop_s, points, csv, _, cpu_s = run_once(
                        sysx, tmp / f"{name}_{engine}_{r}")
                    if best is None or run_s < best[0]:
                        best = (run_s, loop_s, points, cpu_s)
                frames[engine] = pd.read_csv(csv)
                result[engine] = best
            _, loop_s, _, _, fmu_s, _ = run_once(system, tmp / f"{name}_profiled", profile=True)
            result["fmu share"] = fmu_s / loop_s
            same = frames["native"].equals(frames["python"])
            rows.append((name, n_fmus, sim_s, result, same))

    print(f"\nScenarios, wall time, best of {args.repeat} (run_s as `cosim run` reports it; "
          "us/FMU-step = loop_s / (points * FMUs))")
    head = (f"{'case':6} {'FMUs':>4} {'engine':7} {'run_s':>8} {'cpu_s':>8} {'per sim s':>10} "
            f"{'loop_s':>8} "
            f"{'us/FMU-step':>12} {'speed-up':>9} {'same rows':>9} {'FMU share':>9}")
    print(head)
    print("-" * len(head))
    for name, n_fmus, sim_s, result, same in rows:
        for engine in ("native", "python"):
            run_s, loop_s, points, cpu_s = result[engine]
            per = 1e6 * loop_s / max(1, points * n_fmus)
            speed = result["python"][0] / result["native"][0] if engine == "native" else 1.0
            print(f"{name:6} {n_fmus:>4} {engine:7} {run_s:8.3f} {cpu_s:8.3f} {run_s / sim_s:10.3f} "
                  f"{loop_s:8.3f} {per:12.3f} {speed:8.1f}x {str(same):>9} "
                  + (f"{result['fmu share']:9.0%}" if engine == "native" else ""))

    if args.cosim_runs > 0:
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        settings = [(f"CPUs {cpus}" if cpus else "all CPUs", None)]
        if len(cpus) > 1:
            settings.append((f"CPU {cpus[0]} only", cpus[0]))
        print(f"\n`cosim run` in a fresh process, {args.cosim_runs} runs each "
              "(seconds from summary.json: run_s min / median, compile_s and total_s median)")
        head = f"{'case':6} {'where':22} {'run_s min':>10} {'run_s med':>10} {'compile_s':>10} {'total_s':>8}"
        print(head)
        print("-" * len(head))
        with tempfile.TemporaryDirectory() as tmp:
            for name, path in (("A", ROOT / "scenarios" / "case_a_ffc.toml"),
                               ("B", ROOT / "scenarios" / "case_b_ffc.toml")):
                if args.only and name not in args.only:
                    continue
                for label, cpu in settings:
                    t = cosim_runs(path, args.cosim_runs, Path(tmp), cpu)
                    run = [x["run_s"] for x in t]
                    print(f"{name:6} {label:22} {min(run):10.3f} {statistics.median(run):10.3f} "
                          f"{statistics.median(x['compile_s'] for x in t):10.3f} "
                          f"{statistics.median(x['total_s'] for x in t):8.3f}", flush=True)
    return 0 if all(same for *_, same in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
