"""Master overhead per FMU-step: GridSync's master against libcosim and Ecos on the same FMUs.

    python benchmarks/master_overhead.py [--steps 2000] [--repeat 3] [--n 2 50 200 1000]
                                         [--no-peers] [--peer-n-max N] [--python]
                                         [--clock cpu|wall]

For the peers' best case run it pinned to one core: `taskset -c 0 python benchmarks/...`
(libcosim steps FMUs on worker threads; on one core they cost no migrations or wake-ups, and the
CPU clock counts every thread anyway). The output says which CPUs the process may use.

Chains of N FMUs (output of FMU k -> input of FMU k+1), stepped with a fixed step; only the
stepping is timed (set-up and initialization are not), best of `--repeat` runs.
- "Gain" is tests/master/models/Gain.mo (y = a*u + w), exported here: its FMU functions do
  almost nothing, so the time per FMU-step is the master's own overhead (an upper bound).
- "VSC" is the reference converter fmus/VSC.fmu (i_re, i_im of one -> u_re, u_im of the next):
  its doStep does real work. The FMU's own time per FMU-step is estimated as
  bare(VSC) - bare(Gain), where "bare" is a minimal loop of the same raw FMI calls
  (set inputs, doStep, get outputs) with no master around it; the overhead of every tool is its
  total time minus that.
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


def bare(fmu: Path, kind: str, n: int, steps: int) -> float:
    """The same FMI calls as a chain needs, in the plainest loop: no ordering, no checks."""
    store = FmuStore()
    archive = store.open(fmu)
    insts = [Instance(archive, f"m{k}") for k in range(n)]
    try:
        ins = (ctypes.c_uint * len(PORTS[kind]))(*[archive.variables[i].vr for _, i in PORTS[kind]])
        outs = (ctypes.c_uint * len(PORTS[kind]))(*[archive.variables[o].vr for o, _ in PORTS[kind]])
        m = ctypes.c_size_t(len(PORTS[kind]))
        bufs = [(ctypes.c_double * len(PORTS[kind]))() for _ in range(n)]
        for inst in insts:
            for name, value in PARAMS[kind].items():
                inst.set(archive.variables[name], value)
            inst.setup_experiment(0.0)
            inst.enter_initialization_mode()
            inst.exit_initialization_mode()
        calls = [(i.lib.raw_fmi2SetReal, i.lib.raw_fmi2DoStep, i.lib.raw_fmi2GetReal, i.handle,
                  bufs[k - 1] if k else bufs[n - 1], bufs[k]) for k, i in enumerate(insts)]
        h, one = ctypes.c_double(STEP[kind]), ctypes.c_int(1)
        tc = ctypes.c_double(0.0)
        t0 = clock()
        for s in range(steps):
            tc.value = s * STEP[kind]
            for set_real, do_step, get_real, handle, src, dst in calls:
                set_real(handle, ins, m, src)
                do_step(handle, tc, h, one)
                get_real(handle, outs, m, dst)
        return clock() - t0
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
              f"of {args.repeat}; overhead = total - FMU's own time; ratio = overhead / Ecos's)")
        print(f"how they ran: one process, CPUs {cpus or 'unknown'}; GridSync native executor "
              "(gridsync ... py: the Python loop); peers "
              + (", ".join(f"{p} {importlib.metadata.version(PEER_PACKAGE[p])}" for p in peers)
                 or "none") + ", Jacobi, their default settings, same FMUs and steps"
              + (f", only for N <= {args.peer_n_max}" if args.peer_n_max else ""))
        head = f"{'chain':6} {'N':>4} {'FMU own':>8} " + " ".join(f"{t:>24}" for t in tools)
        print(head)
        print("-" * len(head), flush=True)
        for kind, fmu in fmus.items():
            for n in args.n:
                per = 1e6 / (args.steps * n)          # seconds -> us per FMU-step
                fmu_own = 0.0
                if kind != "Gain":
                    fmu_own = max(0.0, timed(lambda: bare(fmu, kind, n, args.steps), args.repeat)
                                  - timed(lambda: bare(fmus["Gain"], "Gain", n, args.steps),
                                          args.repeat)) * per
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
                over = {t: max(v * per - fmu_own, 0.0) for t, v in totals.items()}
                ref = over.get("ecos")
                cells = []
                for t in tools:
                    if t not in over:
                        cells.append("-".rjust(24))
                        continue
                    ratio = f" ({over[t] / ref:4.2f}x)" if ref else ""
                    cells.append(f"{over[t]:8.3f}{ratio:>9}".rjust(24))
                print(f"{kind:6} {n:>4} {fmu_own:8.3f} " + " ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
