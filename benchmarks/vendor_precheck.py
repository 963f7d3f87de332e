"""Cost of `cosim run`'s pre-run check of one vendor converter (target: well under 1 s).

    python benchmarks/vendor_precheck.py [FMU --ports c=n ... --v-base V --s-base VA
                                          [--phasor rms] [--voltage phase-to-phase]] [--repeat 5]

Without arguments it probes the reference fmus/VSC.fmu as if it were a vendor FMU (p.u. ports).
Times, best of `--repeat` (CPU and wall clock of this process): opening the FMU (extraction,
loading its library) and the probes `harness.probe.conventions.infer` runs (20 ms on 1 p.u.,
60 ms on a source 1 Hz fast, 50 us steps). No peers: no other tool has this check; the figure
to compare with is the 1 s budget per distinct FMU.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from harness.app.vendor import Declaration, target
from harness.probe.bench import Bench
from harness.probe.conventions import Declared, infer

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("fmu", nargs="?", type=Path, default=ROOT / "fmus" / "VSC.fmu")
    ap.add_argument("--ports", nargs="*", default=[])
    ap.add_argument("--v-base", type=float)
    ap.add_argument("--s-base", type=float)
    ap.add_argument("--phasor", default="peak")
    ap.add_argument("--voltage", default="phase-to-neutral")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    units = None
    if args.v_base:
        from harness.scenario.schema import Units
        units = Units(v_base=args.v_base, s_base=args.s_base, phasor=args.phasor,
                      voltage=args.voltage)
    ports = dict(p.split("=", 1) for p in args.ports)
    decl = Declaration(ports, units, s_base_mva=(args.s_base or 1e6) / 1e6)
    tgt = target(args.fmu, decl)
    best = {}
    for _ in range(args.repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        bench = Bench(tgt)
        c1, w1 = time.process_time(), time.perf_counter()
        found = infer(bench, Declared(i_base=units.current_base(args.s_base) if units else None))
        c2, w2 = time.process_time(), time.perf_counter()
        bench.close()
        for k, v in (("open_cpu", c1 - c0), ("open_wall", w1 - w0), ("probe_cpu", c2 - c1),
                     ("probe_wall", w2 - w1), ("total_cpu", c2 - c0), ("total_wall", w2 - w0)):
            best[k] = min(best.get(k, v), v)
    print(f"{args.fmu.name}: {len(found.findings)} findings, "
          f"{sum(1 for f in found.findings if f.mismatch)} mismatch(es)")
    for k, v in best.items():
        print(f"  {k:<10} {v * 1e3:8.1f} ms   (best of {args.repeat})")


if __name__ == "__main__":
    main()
