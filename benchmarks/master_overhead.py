"""Master overhead per FMU-step: GridSync's master against libcosim and Ecos on the same FMUs.

    python benchmarks/master_overhead.py [--steps 2000] [--repeat 3] [--n 2 50 200 1000]
                                         [--no-peers] [--peer-n-max N] [--python]
                                         [--clock cpu|wall]

For the peers' best case run it pinned to one core: `taskset -c 0 python benchmarks/...`
(libcosim steps FMUs on worker threads; on one core they cost no migrations or wake-ups, and the
CPU clock counts every thread anyway). The output says which CPUs the process may use.

Chains of N FMUs (output of FMU k -> input of FMU k+1), stepped with a fixed step; only the
stepping is timed (set-up and initialization are not), best of `--repeat` runs.
- "Gain" is tests/master/models/Gain.mo (y = a*u + w), exported here: its model does almost
  nothing, but its FMI functions still cost the exported runtime's bookkeeping.
- "VSC" is the reference converter fmus/VSC.fmu (i_re, i_im of one -> u_re, u_im of the next):
  its doStep does real work.
"bare C" is the FMUs' own time: the calls every master must make (set inputs, doStep, get
outputs, per FMU and step) in a minimal C loop, no master around it. A tool's overhead is its
total time minus that; the table shows overhead (ratio to Ecos's overhead) and [total].
(Until the native executor, "FMU own" was bare(VSC) - bare(Gain) with the bare loop in Python,
which counts the Gain FMU's own calls as overhead: that upper bound is total - FMU own of the
VSC rows, and the total itself on the Gain rows.)
Peers (pip install libcosimpy==0.0.6 ecospy==0.7.2 tbb==2023.2.0): ecospy's library needs
libtbb.so.12 from the tbb wheel, loaded here with RTLD_GLOBAL before ecospy is imported (the
same effect as LD_PRELOAD). Both peers couple in Jacobi fashion; GridSync is timed in both modes
with its default native executor (`--python` adds the Python reference loop), stepping with
`Master.advance(steps)`: the run loop without recording, as the peers are timed.
Clock: `cpu` (default) is the CPU time of this process, all threads included (libcosim steps
FMUs on worker threads), which other processes on a shared machine do not inflate; `wall` is
elapsed time.
"""
from __future__ import annotations

import argparse
import contextlib
import ctypes
import gc
import importlib.metadata
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness.fmu import FmuStore, Instance  # noqa: E402
from harness.master.engine import Master  # noqa: E402
from harness.master.system import Component, Connection, Options, System  # noqa: E402

STEP = {"Gain": 1e-3, "VSC": 50e-6}
PEER_PACKAGE = {"libcosim": "libcosimpy", "ecos": "ecospy"}
clock = time.process_time
PORTS = {"Gain": [("y", "u")], "VSC": [("i_re", "u_re"), ("i_im", "u_im")]}
PARAMS = {"Gain": {"a": 0.5, "w": 1.0}, "VSC": {}}


@contextlib.contextmanager
def quiet_fd(fd: int = 2):
    """Silence a C library's own logging on stderr (libcosim logs every FMU load)."""
    saved = os.dup(fd)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)


def timed(run, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        gc.collect()
        gc.disable()
        try:
            best = min(best, run())
        finally:
            gc.enable()
    return best


# ----------------------------------------------------------------------------------- GridSync
def gridsync(fmu: Path, kind: str, n: int, steps: int, coupling: str, engine: str) -> float:
    comps = tuple(Component(f"m{k}", fmu, PARAMS[kind]) for k in range(n))
    conns = tuple(Connection(f"m{k}.{o}", f"m{k + 1}.{i}")
                  for k in range(n - 1) for o, i in PORTS[kind])
    master = Master(System(comps, conns, options=Options(
        stop=1e9, step=STEP[kind], coupling=coupling, initialization="none", engine=engine)))
    try:
        master.initialize()
        if master.engine != engine:
            raise RuntimeError(f"GridSync: the {engine} executor did not run: {master.notes[-1]}")
        t0 = clock()
        master.advance(steps)
        return clock() - t0
    finally:
        master.close()


BARE_C = r"""
#include <stddef.h>
typedef int (*set_t)(void *, const unsigned *, size_t, const double *);
typedef int (*get_t)(void *, const unsigned *, size_t, double *);
typedef int (*step_t)(void *, double, double, int);
__attribute__((visibility("default")))
int bare_chain(int n, void **set, void **step, void **get, void **handles, const unsigned *ins,
               const unsigned *outs, size_t m, double *bufs, long steps, double h)
{
    int bad = 0;
    for (long s = 0; s < steps; s++) {
        double tc = (double)s * h;
        for (int k = 0; k < n; k++) {
            const double *src = bufs + (size_t)(k ? k - 1 : n - 1) * m;
            bad |= ((set_t)set[k])(handles[k], ins, m, src) > 1;
            bad |= ((step_t)step[k])(handles[k], tc, h, 1) > 1;
            bad |= ((get_t)get[k])(handles[k], outs, m, bufs + (size_t)k * m) > 1;
        }
    }
    return bad;
}
"""


def bare_c(fmu: Path, kind: str, n: int, steps: int) -> float:
    """`bare`'s loop in C: the FMUs' own time for the calls a chain needs."""
    from harness.cbuild import build
    lib = ctypes.CDLL(str(build("bench_bare_chain", {"bare.c": BARE_C})))
    store = FmuStore()
    archive = store.open(fmu)
    insts = [Instance(archive, f"m{k}") for k in range(n)]
    try:
        ports = PORTS[kind]
        ins = (ctypes.c_uint * len(ports))(*[archive.variables[i].vr for _, i in ports])
        outs = (ctypes.c_uint * len(ports))(*[archive.variables[o].vr for o, _ in ports])
        for inst in insts:
            for name, value in PARAMS[kind].items():
                inst.set(archive.variables[name], value)
            inst.setup_experiment(0.0)
            inst.enter_initialization_mode()
            inst.exit_initialization_mode()

        def fns(name):
            return (ctypes.c_void_p * n)(*[ctypes.cast(getattr(i.lib, name), ctypes.c_void_p).value
                                           for i in insts])
        handles = (ctypes.c_void_p * n)(*[i.handle.value for i in insts])
        bufs = (ctypes.c_double * (n * len(ports)))()
        args = (ctypes.c_int(n), fns("fmi2SetReal"), fns("fmi2DoStep"), fns("fmi2GetReal"),
                handles, ins, outs, ctypes.c_size_t(len(ports)), bufs, ctypes.c_long(steps),
                ctypes.c_double(STEP[kind]))
        t0 = clock()
        bad = lib.bare_chain(*args)
        elapsed = clock() - t0
        if bad:
            raise RuntimeError(f"bare C loop: an FMI call failed ({kind}, N = {n})")
        return elapsed
    finally:
        for inst in insts:
            inst.close()
        store.close()


# --------------------------------------------------------------------------------------- peers
def load_tbb() -> str | None:
    try:
        files = importlib.metadata.files("tbb") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in files:
        if f.name == "libtbb.so.12":
            path = Path(f.locate()).resolve()
            ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
            return str(path)
    return None


def libcosim(fmu: Path, kind: str, n: int, steps: int) -> float:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    with quiet_fd():
        ex = CosimExecution.from_step_size(step_size=round(STEP[kind] * 1e9))
        idx = [ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name=f"m{k}"))
               for k in range(n)]
        vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx[0])}
        for k in range(n - 1):
            for o, i in PORTS[kind]:
                ex.connect_real_variables(idx[k], vr[o], idx[k + 1], vr[i])
        for k in range(n):
            for name, value in PARAMS[kind].items():
                ex.real_initial_value(idx[k], vr[name], value)
        ex.step(1)                              # initialization happens on the first step
        t0 = clock()
        ok = ex.step(steps)
        elapsed = clock() - t0
        del ex
    if not ok:
        raise RuntimeError("libcosim step failed")
    return elapsed


def ecos(fmu: Path, kind: str, n: int, steps: int) -> float:
    from ecospy.EcosSimulation import EcosSimulation
    from ecospy.EcosSimulationStructure import EcosSimulationStructure

    with quiet_fd(), quiet_fd(1):
        ss = EcosSimulationStructure()
        for k in range(n):
            ss.add_model(f"m{k}", str(fmu))
        for k in range(n - 1):
            for o, i in PORTS[kind]:
                ss.make_real_connection(f"m{k}::{o}", f"m{k + 1}::{i}")
        if PARAMS[kind]:
            ss.add_parameter_set("init", {f"m{k}::{p}": v for k in range(n)
                                          for p, v in PARAMS[kind].items()})
        sim = EcosSimulation(structure=ss, step_size=STEP[kind])
        sim.init(parameter_set="init" if PARAMS[kind] else None)
        sim.step(1)
        t0 = clock()
        sim.step(steps)
        elapsed = clock() - t0
        sim.terminate()
        sim.free()
    return elapsed


# ---------------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--n", type=int, nargs="+", default=[2, 50, 200, 1000])
    parser.add_argument("--vsc", type=Path, default=ROOT / "fmus" / "VSC.fmu")
    parser.add_argument("--no-peers", action="store_true")
    parser.add_argument("--peer-n-max", type=int, default=None,
                        help="time the peers only up to this N (they are slow to set up)")
    parser.add_argument("--python", action="store_true",
                        help="also time GridSync's Python reference loop")
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    args = parser.parse_args(argv)
    global clock
    clock = time.process_time if args.clock == "cpu" else time.perf_counter

    peers = {}
    if not args.no_peers:
        tbb = load_tbb()
        try:
            import libcosimpy  # noqa: F401
            peers["libcosim"] = libcosim
        except ImportError:
            print("libcosimpy not installed: skipped", file=sys.stderr)
        try:
            if tbb is None:
                raise ImportError("no libtbb.so.12 (pip install tbb)")
            import ecospy  # noqa: F401
            peers["ecos"] = ecos
        except (ImportError, OSError) as exc:
            print(f"ecospy not usable ({exc}): skipped", file=sys.stderr)

    from harness.export.pipeline import export
    with tempfile.TemporaryDirectory() as tmp:
        fmus = {"Gain": export(ROOT / "tests" / "master" / "models" / "Gain.mo", "Gain",
                               Path(tmp) / "Gain.fmu")}
        if args.vsc.is_file():
            fmus["VSC"] = args.vsc
        else:
            print(f"{args.vsc} not found: VSC chains skipped", file=sys.stderr)

        tools = [f"gridsync {c}{'' if e == 'native' else ' py'}"
                 for e in (("native", "python") if args.python else ("native",))
                 for c in ("gauss-seidel", "jacobi")] + list(peers)
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        print(f"\nMaster overhead, us per FMU-step ({args.clock} time, {args.steps} steps, best "
              f"of {args.repeat}; overhead = total - bare C (the FMUs' own time); "
              "cells: overhead (ratio to Ecos's overhead) [total])")
        print(f"how they ran: one process, CPUs {cpus or 'unknown'}; GridSync native executor "
              "(gridsync ... py: the Python loop); peers "
              + (", ".join(f"{p} {importlib.metadata.version(PEER_PACKAGE[p])}" for p in peers)
                 or "none") + ", Jacobi, their default settings, same FMUs and steps"
              + (f", only for N <= {args.peer_n_max}" if args.peer_n_max else ""))
        head = f"{'chain':6} {'N':>4} {'bare C':>8} " + " ".join(f"{t:>30}" for t in tools)
        print(head)
        print("-" * len(head), flush=True)
        for kind, fmu in fmus.items():
            for n in args.n:
                per = 1e6 / (args.steps * n)          # seconds -> us per FMU-step
                fmu_own = timed(lambda: bare_c(fmu, kind, n, args.steps), args.repeat) * per
                totals = {}
                for engine in ("native", "python") if args.python else ("native",):
                    tag = "" if engine == "native" else " py"
                    for coupling in ("gauss-seidel", "jacobi"):
                        totals[f"gridsync {coupling}{tag}"] = timed(
                            lambda: gridsync(fmu, kind, n, args.steps, coupling, engine),
                            args.repeat)
                if args.peer_n_max is None or n <= args.peer_n_max:
                    for name, peer in peers.items():
                        totals[name] = timed(lambda: peer(fmu, kind, n, args.steps), args.repeat)
                total = {t: v * per for t, v in totals.items()}
                over = {t: max(v - fmu_own, 0.0) for t, v in total.items()}
                ref = over.get("ecos")
                cells = []
                for t in tools:
                    if t not in over:
                        cells.append("-".rjust(30))
                        continue
                    ratio = f" ({over[t] / ref:4.2f}x)" if ref else ""
                    cells.append(f"{over[t]:7.3f}{ratio:>9} [{total[t]:6.3f}]".rjust(30))
                print(f"{kind:6} {n:>4} {fmu_own:8.3f} " + " ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
