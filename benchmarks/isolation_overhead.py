"""Cost of running an FMU in its own process: time per FMU-step, isolated minus in-process.

    python benchmarks/isolation_overhead.py [--steps 20000] [--repeat 5] [--no-case-a]
                                            [--plants 50 200] [--plant-stop 0.1] [--profile]
                                            [--spin-modes] [--ssp ARCHIVE [--ssp-stop 1.0]]

- "acme" is the vendor-like converter of the isolation tests (tests/isolation/acme_converter.c,
  hand-written FMI 2.0, built here with the system compiler): one instance whose output y is
  fed back to its input u (u = 1 - y), so each communication point is the usual get y, set u,
  fmi2DoStep; input extrapolation "hold". Isolated, that is one round trip per step (the set
  travels with the step, the step's reply carries y).
- "loop": two acme instances in an algebraic loop (z = k u feeds through), iterated to the
  fixed point at each communication point, like the two FMUs of the crane demo. Both live in
  one host, which iterates the loop itself: one message per point, the queued steps in it
  (harness/fmu/isolation/README.md, *Algebraic loops*). An acme step costs about 0.1 us, so
  this case shows the message's own cost, not a ratio a real model would see.
- "crane-like loop": the same loop between two different binaries, as the crane demo's
  controller and crane are, the second integrating with 1000 substeps per step, so that the
  pair costs per step in-process about what the OSP crane demo does (KnuckleBoomCrane and
  CraneController, 10000 steps of 0.1 ms: 9-27 us per step in-process on the 2-core machine
  this was written on). The loop's members share one host whatever their binaries
  (harness/master/hosting.py), which iterates the loop. Target (issue 26): within 3x of
  in-process.
- `--ssp ARCHIVE` (e.g. the crane demo's demo.ssp from libcosim's test data, not shipped
  here): that system too, in-process against isolated, `--ssp-stop` simulated seconds.
- "Case A" (unless --no-case-a) is scenarios/case_a_ffc.toml with the reference converter vsc1
  isolated or not (grid and network in-process): the reference VSC declares output
  derivatives, so with linear input extrapolation each step costs two round trips (the output
  derivatives are read after the new inputs are set, then the step).
- "plant N" (`--plants`, default 50 and 200; `--plants` alone skips them) is
  benchmarks/plant_scale.py's plant of N turbines whose converter is a vendor-style C FMU
  (tests/isolation/vendor_plant.py: no feedthrough, one fmi2DoStep per step, held inputs),
  initialization "none", on the default threads: in-process, and with the default isolation
  (the vendor converters isolated, grid and network in-process), the instances of the
  converter sharing host processes (up to 256 per host: one for N = 50 and N = 200; one
  message per host and communication point) and, for N <= 50, isolated with a host per
  instance (`host_per_instance = true`, the previous design). `--plant-repeat` runs of each, alternating,
  in this process; the loop after initialization is timed (wall and CPU of this process and
  its hosts, per simulated second). Target (issue 26): isolated within 1.3x of in-process.
How the peers were run: the in-process and isolated runs alternate in this one Python process,
`--repeat` times each, same FMUs, same machine load; only the stepping loop (Master.run after
Master.initialize, up to the recorder's close) is timed. Figures: the median wall time per
step of each, and their difference (the overhead per isolated FMU-step); CPU time per step of
the parent plus the host processes (getrusage of this process and its reaped children), which
other load on a shared machine inflates less than wall time.
Target (issue 12): under 20 us per FMU-step on top of in-process.
`--spin-modes` runs the plants' shared hosts also with spinning forced on and off (the shim
otherwise measures which is faster). `--profile` times every message to the hosts and prints, per message of the last isolated
run: the host's wake-up, its work, the master's own work meanwhile, the master's wait, the
reply's latency, the share of waits that slept, and how often the shim chose to spin.
"""
from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "isolation"))

from harness.master.engine import Master  # noqa: E402
from harness.master.system import Component, Connection, Options, System  # noqa: E402
from vendor_fmu import build_vendor_fmu  # noqa: E402


class NullRecorder:
    """Marks the stepping loop: `Master.run` opens it after initialization (done before, see
    `timed`) and closes it after the last point, before the FMUs are freed."""

    def __init__(self):
        self.t0 = self.t1 = None

    def open(self, names):
        self.t0 = (time.perf_counter(), _cpu(), _messages(), _profile())

    def write(self, t, row):
        pass

    def close(self):
        self.t1 = (time.perf_counter(), _cpu(), _messages(), _profile())


def _messages() -> int:
    """Messages sent to isolation hosts so far (0 before any isolated instance)."""
    from harness.fmu import isolation
    return isolation.messages() if isolation.shim_library.cache_info().currsize else 0


def _profile() -> dict[str, float]:
    """The shim's timings of the messages so far (zeros unless --profile)."""
    from harness.fmu import isolation
    if not isolation.shim_library.cache_info().currsize:
        return dict.fromkeys(isolation.PROFILE_KEYS, 0.0)
    return isolation.profile()


def profile_text(p: dict[str, float]) -> str:
    """Per message: the host's wake-up, its work, the master's work meanwhile, its wait, the
    reply's latency (us), and the share of the waits that ended in a futex sleep."""
    n = p["messages"]
    if not n:
        return ""
    us = {k: p[k] / n * 1e6 for k in ("wake", "host_work", "master_ahead", "master_wait", "reply")}
    return (f"per message: host wake-up {us['wake']:.1f} us, host work {us['host_work']:.1f}, "
            f"master's own work meanwhile {us['master_ahead']:.1f}, master waits "
            f"{us['master_wait']:.1f}, reply seen after {us['reply']:.1f}; host asleep for "
            f"{p['host_slept'] / n:.0%}, master for {p['master_slept'] / n:.0%}; spinning chosen "
            f"{p['spin_decisions']:.0f} of {p['decisions']:.0f} times")


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def timed(system: System) -> tuple[float, float]:
    """(wall s, CPU s) of the stepping loop (recording included), per step; `timed.messages`:
    messages to isolation hosts per step."""
    rec = NullRecorder()
    master = Master(system)
    master.initialize()
    master.run(rec)
    # the hosts' CPU counts once they are reaped (Master.run frees the FMUs after the close):
    # their whole life, initialization included, which is small against the loop
    cpu = _cpu()
    steps = round((system.options.stop - system.options.start) / system.options.step)
    timed.messages = (rec.t1[2] - rec.t0[2]) / steps
    timed.profile = {k: rec.t1[3][k] - rec.t0[3][k] for k in rec.t0[3]}
    return (rec.t1[0] - rec.t0[0]) / steps, (cpu - rec.t0[1]) / steps


def acme_system(fmu: Path, steps: int, isolation: str) -> System:
    h = 1e-4
    return System(
        (Component("acme", fmu, {"u": 0.0}, isolation=isolation),),
        (Connection("acme.y", "acme.u", gain=-1.0, offset=1.0),),
        options=Options(stop=steps * h, step=h, output_interval=steps * h, initialization="none",
                        input_extrapolation="hold"))


#: Euler substeps per step of the crane-like loop's second binary (the docstring says why)
CRANE_SUBSTEPS = 1000


def loop_system(fmu: Path, steps: int, isolation: str, fmu2: Path | None = None) -> System:
    """Two acme instances in an algebraic loop (z = k u is direct feedthrough): u1 = 1 + 0.3 z2,
    u2 = 0.3 z1, iterated to the fixed point at every communication point (the shape of the
    crane demo's two FMUs); acme2 of `fmu2` when given (another binary, like the crane demo's
    controller and crane). `isolation` "each": isolated, a host per instance."""
    h = 1e-4
    own = isolation == "each"
    isolation = "process" if own else isolation
    return System(
        (Component("acme1", fmu, {"u": 0.0}, isolation=isolation),
         Component("acme2", fmu2 or fmu, {"u": 0.0}, isolation=isolation)),
        (Connection("acme2.z", "acme1.u", gain=0.3, offset=1.0),
         Connection("acme1.z", "acme2.u", gain=0.3)),
        options=Options(stop=steps * h, step=h, output_interval=steps * h, initialization="none",
                        input_extrapolation="hold", algebraic_loops="iterate",
                        host_per_instance=own))


def ssp_system(study, stop: float, isolation: str) -> System:
    """The system of a read SSP archive (`harness.ssp.read.read_ssp`), run to `stop` with every
    FMU isolated or none."""
    o = study.system.options
    return replace(study.system, options=replace(o, stop=stop, output_interval=None,
                                                 isolation=isolation))


def case_a_system(steps: int, isolation: str) -> System:
    from harness.scenario.load import load
    from harness.scenario.powersystem import compile_scenario

    loaded = load(ROOT / "scenarios" / "case_a_ffc.toml")
    system = compile_scenario(loaded).system
    comps = tuple(replace(c, isolation=isolation if c.name == "vsc1" else "none")
                  for c in system.components)
    o = system.options
    return replace(system, components=comps,
                   options=replace(o, stop=o.start + steps * o.step, output_interval=None))


def compare(label: str, make, repeat: int, target: str = "", each: bool = False) -> None:
    """`each`: a third peer, isolated with a host per instance (`make("each")`), where a loop's
    members span two hosts and the executor iterates it call by call, as before the in-host
    iteration."""
    runs = {"none": [], "process": []}
    if each:
        runs["each"] = []
    for _ in range(repeat):
        for mode in runs:
            runs[mode].append(timed(make(mode)))
            if mode == "process":
                prof, sent = timed.profile, timed.messages
            elif mode == "each":
                sent_each = timed.messages
    med = {m: (statistics.median(w for w, _ in r), statistics.median(c for _, c in r))
           for m, r in runs.items()}
    (w0, c0), (w1, c1) = med["none"], med["process"]
    print(f"{label}:")
    print(f"  in-process   {w0 * 1e6:8.2f} us/step wall   {c0 * 1e6:8.2f} us/step CPU")
    print(f"  isolated     {w1 * 1e6:8.2f} us/step wall   {c1 * 1e6:8.2f} us/step CPU "
          f"(parent + host)   {w1 / w0:.2f}x in-process")
    print(f"  overhead     {(w1 - w0) * 1e6:8.2f} us per isolated FMU-step (wall), "
          f"{(c1 - c0) * 1e6:.2f} us (CPU); target < 20 us")
    spread = [w * 1e6 for w, _ in runs["process"]]
    print(f"  isolated wall per run (us/step): {', '.join(f'{s:.1f}' for s in spread)}; "
          f"{sent:.2f} messages per step")
    if each:
        w2, c2 = med["each"]
        print(f"  a host each  {w2 * 1e6:8.2f} us/step wall   {c2 * 1e6:8.2f} us/step CPU "
              f"(iterated call by call)   {w2 / w0:.2f}x in-process, {sent_each:.2f} messages "
              "per step")
    if profile_text(prof):
        print(f"  last isolated run, {profile_text(prof)}")
    if target:
        print(f"  target {target}")


def vendor_plant(folder: Path, n: int, stop: float) -> System:
    """The plant of n vendor-style converters (tests/isolation/vendor_plant.py), as compiled
    and checked for a run."""
    from vendor_plant import plant_scenario

    from harness.scenario.load import load
    from harness.scenario.powersystem import compile_scenario
    from harness.scenario.verify import check_system

    loaded = load(plant_scenario(folder, n, stop), [])
    return check_system(loaded, compile_scenario(loaded)).system


#: --spin-modes: the shared-host peer again with the spin forced on or off (environment of the
#: shim when a host starts: harness/fmu/isolation/README.md, *Waiting: spin or sleep*)
SPIN_MODES = (("shared hosts, always spin", {"GRIDSYNC_ISOLATION_ADAPT": "0"}),
              ("shared hosts, never spin", {"GRIDSYNC_ISOLATION_SPIN_US": "0",
                                            "GRIDSYNC_ISOLATION_WAIT_US": "0"}))


def _with_env(env: dict[str, str], run):
    import os
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        return run()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def compare_plant(folder: Path, n: int, stop: float, repeat: int, spin_modes: bool = False) -> None:
    system = vendor_plant(folder, n, stop)
    sim = stop - system.options.start
    steps = round(sim / system.options.step)
    print(f"plant of {n} vendor-style converters, {sim:g} s simulated, median of {repeat}:")
    # "auto": the default, the vendor converters isolated, grid and network in-process
    peers = (("in-process", "none", False, {}), ("isolated, shared hosts", "auto", False, {}))
    if spin_modes:
        peers += tuple((label, "auto", False, env) for label, env in SPIN_MODES)
    if n <= 50:                              # the previous design, slow: only the small plant
        peers += (("isolated, a host each", "auto", True, {}),)
    runs: dict[str, list[tuple[float, float]]] = {label: [] for label, _, _, _ in peers}
    sent: dict[str, int] = {}
    profiles: dict[str, str] = {}
    for _ in range(repeat):                  # alternating: the same load for every peer
        for label, mode, own, env in peers:
            o = replace(system.options, isolation=mode, host_per_instance=own)
            runs[label].append(_with_env(env, lambda: timed(replace(system, options=o))))
            if mode != "none":
                sent[label] = timed.messages
                profiles[label] = profile_text(timed.profile)
    base = statistics.median(w for w, _ in runs["in-process"])
    for label, _, _, _ in peers:
        wall = statistics.median(w for w, _ in runs[label])
        cpu = statistics.median(c for _, c in runs[label])
        per = f"   {sent[label]:6.2f} messages per step" if label in sent else ""
        print(f"  {label:26s} {wall * steps / sim:8.2f} s per simulated s wall   "
              f"{cpu * steps / sim:8.2f} CPU   {wall / base:5.2f}x in-process{per}")
        if profiles.get(label):
            print(f"    last run, {profiles[label]}")
    print("  target (issue 26): isolated, shared hosts within 1.3x of in-process")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-case-a", action="store_true")
    ap.add_argument("--no-acme", action="store_true")
    ap.add_argument("--plants", type=int, nargs="*", default=[50, 200], choices=[10, 50, 200])
    ap.add_argument("--plant-stop", type=float, default=0.1)
    ap.add_argument("--plant-repeat", type=int, default=3)
    ap.add_argument("--spin-modes", action="store_true",
                    help="the plants' shared hosts also with spinning forced on and off")
    ap.add_argument("--profile", action="store_true",
                    help="time each message to the hosts (wake-up, work, waits) and print it")
    ap.add_argument("--ssp", type=Path, help="also time this SSP archive in-process and isolated")
    ap.add_argument("--ssp-stop", type=float, default=1.0)
    args = ap.parse_args()
    if args.profile:
        import os
        os.environ["GRIDSYNC_ISOLATION_PROFILE"] = "1"
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.plants:
            compare_plant(Path(tmp), n, args.plant_stop, args.plant_repeat, args.spin_modes)
    if not args.no_acme:
        with tempfile.TemporaryDirectory() as tmp:
            fmu = build_vendor_fmu(Path(tmp) / "acme.fmu")
            timed(acme_system(fmu, 200, "process"))          # build the shim and host first
            compare(f"acme (vendor-like, hold), {args.steps} steps, median of {args.repeat}",
                    lambda mode: acme_system(fmu, args.steps, mode), args.repeat)
            steps = min(args.steps, 4000)
            compare(f"loop of two acme (iterated each step), {steps} steps, median of {args.repeat}",
                    lambda mode: loop_system(fmu, steps, mode), args.repeat, each=True)
            crane = build_vendor_fmu(Path(tmp) / "acme_crane.fmu", substeps=CRANE_SUBSTEPS)
            compare(f"crane-like loop (two binaries, {CRANE_SUBSTEPS} substeps in the second), "
                    f"{steps} steps, median of {args.repeat}",
                    lambda mode: loop_system(fmu, steps, mode, crane), args.repeat,
                    "(issue 26): isolated within 3x of in-process", each=True)
    if args.ssp is not None:
        from harness.ssp.read import read_ssp

        study = read_ssp(args.ssp)          # unpacked once, removed after its runs
        try:
            compare(f"{args.ssp.name}, {args.ssp_stop:g} s, median of {args.repeat}",
                    lambda mode: ssp_system(study, args.ssp_stop, mode), args.repeat)
        finally:
            study.close()
    if not args.no_case_a:
        steps = min(args.steps, 4000)
        compare(f"Case A, vsc1 isolated or not (linear extrapolation), {steps} steps, "
                f"median of {args.repeat}", lambda mode: case_a_system(steps, mode), args.repeat)


if __name__ == "__main__":
    main()
