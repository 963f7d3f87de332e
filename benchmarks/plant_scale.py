"""Plant-scale benchmark: N = 10, 50, 200, 1000 converters on feeders behind a collector bus.

    python benchmarks/plant_scale.py                     # 0.1 s simulated per plant
    python benchmarks/plant_scale.py --stop 1.0 --sizes 50 200

Each plant: grid-connection point -> substation transformer -> 35 kV collector bus (no
converter) -> feeders of 2 MW turbines, one bus per turbine, 1 km apart (20 feeders of 50 at
N = 1000; fewer and shorter feeders below). A grid fault (residual 0.5 p.u.) from 0.04 s to
0.08 s. Each size runs in its own process (so its peak RSS is its own), one after the other.

Figures per plant: network FMU export (a fresh export, cache bypassed: wall and CPU of the
front end plus the C compiler), schedule build, initialization (instantiation and the
steady-state solve through the FMUs), run time per simulated second, post-processing, peak RSS
of the process, results size on disk; and the exponent of a least-squares fit of
log(run time) against log(N) from 50 to 1000. Targets: export at N = 1000 < 20 s, exponent
<= 1.1, post-processing at N = 200 < 10 s.

The plants are built through the generic `harness.master.System` API (components, connections),
recorded with `harness.results.writer.CsvRecorder` (CSV + parquet), every converter's `f_pll`
and `u_q` and the bus voltages every 1 ms. The machine is shared: wall times move with its
load, so the table gives the CPU seconds of the export as well and the load average at the end.
"""
from __future__ import annotations

import argparse
import cmath
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZES = {10: (2, 5), 50: (5, 10), 200: (4, 50), 1000: (20, 50)}     # N: (feeders, per feeder)

S_UNIT_MVA = 2.0
KV = 35.0
LINE_OHM_PER_KM = complex(0.1153, 0.3299)
FIRST_KM, SPACING_KM = 2.0, 1.0
Z_SUBSTATION = complex(0.002, 0.08)       # on the plant base
Z_UNIT_TRAFO = complex(0.002, 0.05)       # on the unit rating
ZG = complex(0.05, 0.25)                  # grid, on the plant base


def plant(feeders: int, per: int):
    """(bus_parent, conv_bus, zb, zt, s_base_mva) of a plant."""
    n = feeders * per
    s_base = S_UNIT_MVA * n
    z_base = KV ** 2 / s_base
    parent, zb, conv = [0], [Z_SUBSTATION], []
    for _ in range(feeders):
        prev = 1
        for k in range(per):
            parent.append(prev)
            zb.append(LINE_OHM_PER_KM * (FIRST_KM if k == 0 else SPACING_KM) / z_base)
            prev = len(parent)
            conv.append(prev)
    zt = [Z_UNIT_TRAFO * s_base / S_UNIT_MVA] * n
    return parent, conv, zb, zt, s_base


def initial_angles(parent, conv, zb, zt, i_dq, e=1.0, zg=ZG, sweeps=50):
    """Steady-state PLL angles (u_q = 0) by a fixed-point sweep of the tree: a first guess for
    the master's solve, as the scenario front end gives one."""
    m, n = len(parent), len(conv)
    delta = np.zeros(n)
    for _ in range(sweeps):
        i = i_dq * np.exp(1j * delta)
        ib = np.zeros(m, dtype=complex)
        np.add.at(ib, np.array(conv) - 1, i)
        for b in range(m, 0, -1):
            if parent[b - 1]:
                ib[parent[b - 1] - 1] += ib[b - 1]
        u0 = e + zg * i.sum()
        ub = np.zeros(m, dtype=complex)
        for b in range(1, m + 1):
            up = u0 if parent[b - 1] == 0 else ub[parent[b - 1] - 1]
            ub[b - 1] = up + zb[b - 1] * ib[b - 1]
        u = ub[np.array(conv) - 1] + np.array(zt) * i
        new = np.angle(u)
        if np.max(np.abs(new - delta)) < 1e-12:
            return new
        delta = new
    return delta


def export_network(parent, conv, out: Path) -> tuple[float, float]:
    """Fresh export of the plant's network FMU: (wall s, CPU s of this process and gcc)."""
    from harness.export.pipeline import export
    from harness.scenario.network_fmu import MODEL, overrides, topology

    cpu0 = _cpu()
    t0 = time.perf_counter()
    export(ROOT / "modelica" / "GridSync", MODEL, out, overrides(topology(parent, conv)))
    return time.perf_counter() - t0, _cpu() - cpu0


def _cpu() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def system_of(parent, conv, zb, zt, network: Path, stop: float):
    from harness.master.system import Component, Connection, Options, System

    fmus = ROOT / "fmus"
    n = len(conv)
    i_normal, i_fault = 1.0 / n, -1j / n                     # 1 p.u. of each unit, plant base
    delta = initial_angles(parent, conv, zb, zt, i_normal)
    comps = [Component("grid", fmus / "Grid.fmu", {"R": ZG.real, "X": ZG.imag, "t_fault": 0.04,
                                                     "t_clear": 0.08, "U_fault": 0.5}),
             Component("network", network, {
                 **{f"Rb[{b}]": z.real for b, z in enumerate(zb, 1)},
                 **{f"Xb[{b}]": z.imag for b, z in enumerate(zb, 1)},
                 **{f"Rt[{k}]": z.real for k, z in enumerate(zt, 1)},
                 **{f"Xt[{k}]": z.imag for k, z in enumerate(zt, 1)}})]
    conns = [Connection("network.i0_re", "grid.i_re"), Connection("network.i0_im", "grid.i_im"),
             Connection("grid.u_re", "network.u0_re"), Connection("grid.u_im", "network.u0_im")]
    outputs = ["grid.u_re", "grid.u_im"]
    for k in range(1, n + 1):
        name = f"wt{k}"
        comps.append(Component(name, fmus / "VSC.fmu", {
            "id_normal": i_normal.real, "iq_normal": 0.0, "id_fault": 0.0, "iq_fault": i_fault.imag,
            "I_max": 1.2 / n, "sync_method": 5, "delta0": float(delta[k - 1])},
            steady_state=("delta0", "u_q")))
        for p in ("re", "im"):
            conns += [Connection(f"{name}.i_{p}", f"network.i_{p}[{k}]"),
                      Connection(f"network.u_{p}[{k}]", f"{name}.u_{p}")]
        outputs += [f"{name}.f_pll", f"{name}.u_q"]
    outputs += [f"network.ub_{p}[{b}]" for b in range(1, len(parent) + 1) for p in ("re", "im")]
    return System(tuple(comps), tuple(conns), options=Options(
        stop=stop, step=50e-6, output_interval=1e-3, outputs=tuple(outputs)))


def one(n: int, stop: float) -> dict:
    from harness.master.engine import Master
    from harness.master.schedule import Schedule
    from harness.results.writer import CsvRecorder

    feeders, per = SIZES[n]
    parent, conv, zb, zt, _ = plant(feeders, per)
    with tempfile.TemporaryDirectory(prefix="plant-scale-") as tmp:
        tmp = Path(tmp)
        export_wall, export_cpu = export_network(parent, conv, tmp / "net.fmu")
        system = system_of(parent, conv, zb, zt, tmp / "net.fmu", stop)
        t0 = time.perf_counter()
        master = Master(system)
        t_master = time.perf_counter() - t0
        t0 = time.perf_counter()
        Schedule(master._units, master._links, "iterate")     # the build alone, once more
        t_schedule = time.perf_counter() - t0
        recorder = CsvRecorder(tmp / "out")
        try:
            t0 = time.perf_counter()
            master.initialize()
            t_init = time.perf_counter() - t0
            recorder.open(list(master.names))
            t0, c0 = time.perf_counter(), time.process_time()
            master._run_loop(recorder, None)
            t_run, c_run = time.perf_counter() - t0, time.process_time() - c0
        finally:
            recorder.close()
            master.close()
        size = sum(p.stat().st_size for p in (tmp / "out").iterdir() if p.is_file())
    return {"n": n, "m": len(parent), "feeders": feeders, "export_wall": export_wall,
            "export_cpu": export_cpu, "master": t_master, "schedule": t_schedule, "init": t_init,
            "run_per_s": t_run / stop, "run_cpu_per_s": c_run / stop, "post": None,
            "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "results_mb": size / 1e6}


def exponent(rows: list[dict], key: str = "run_per_s") -> float | None:
    pts = [(r["n"], r[key]) for r in rows if 50 <= r["n"] <= 1000]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def table(rows: list[dict], stop: float) -> str:
    def f(v, fmt):
        return "n/a" if v is None else format(v, fmt)

    head = ("N", "M", "export s (CPU s)", "schedule s", "init s", "run s per sim s (CPU s)",
            "post s", "peak RSS MB", "results MB")
    lines = [" | ".join(head), " | ".join("---" for _ in head)]
    for r in rows:
        lines.append(" | ".join((
            str(r["n"]), str(r["m"]), f"{r['export_wall']:.1f} ({r['export_cpu']:.1f})",
            f(r["schedule"], ".3f"), f(r["init"], ".2f"),
            f"{r['run_per_s']:.1f} ({r['run_cpu_per_s']:.1f})",
            f(r["post"], ".2f"), f"{r['rss_mb']:.0f}", f"{r['results_mb']:.1f}")))
    e, ec = exponent(rows), exponent(rows, "run_cpu_per_s")
    lines.append("")
    lines.append(f"run-time exponent (least squares of log run time on log N, N = 50..1000): "
                 f"{'n/a' if e is None else format(e, '.2f')} wall, "
                 f"{'n/a' if ec is None else format(ec, '.2f')} CPU (target <= 1.1)")
    lines.append(f"simulated {stop:g} s per plant at 50 us; load average at the end: "
                 f"{', '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=list(SIZES), choices=list(SIZES))
    ap.add_argument("--stop", type=float, default=0.1, help="simulated seconds per plant")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one is not None:
        print(json.dumps(one(args.one, args.stop)))
        return 0
    rows = []
    for n in args.sizes:
        proc = subprocess.run([sys.executable, __file__, "--one", str(n), "--stop", str(args.stop)],
                              capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            print(f"N = {n} failed:\n{proc.stderr}", file=sys.stderr)
            return 1
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        print(f"N = {n}: done", file=sys.stderr)
    print(table(rows, args.stop))
    return 0


if __name__ == "__main__":
    sys.exit(main())
