"""Campaign throughput: per-case overhead beyond the simulation with warm workers, and the
speed-up of 2 workers over 1 on the same cases.

    python benchmarks/campaign_throughput.py [--cases 12] [--stop 0.4]

Cases: the paper's Case A (scenarios/case_a_srf.toml) shortened to `--stop` s, over a grid of
fault residual voltages. Both configurations run in this one process, one after the other, on
a fresh LocalCluster each, after one warm-up case per worker (start-up and first imports are not
counted); the machine's load average is printed before and after, since other work on the
machine changes the ratio.

Figures:
- overhead in the worker: a case's wall time in its worker minus the master's run (`run_s` of
  the summary): compile the scenario, check it, open the FMUs, verdicts, the summary file;
- overhead end to end (1 worker): batch wall time / cases minus the mean master run: adds Dask's
  scheduling, pickling of the case and its record, and the client's bookkeeping;
- speed-up: batch wall time with 1 worker / with 2 workers;
- the peer in the same run: the same speed-up of a plain CPU loop in 1 and 2 processes
  (multiprocessing), measured just before and after the campaign batches. It says how much of
  a second core the machine gave at that time; the campaign's speed-up is also printed
  against it (an idle 2-core machine gives the loop ~2x).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.campaign import CampaignRunner, scenario_case  # noqa: E402
from harness.scenario.load import load  # noqa: E402


def cases(n: int, stop: float, tag: float = 0.0):
    base = load(ROOT / "scenarios" / "case_a_srf.toml")
    # distinct residual voltages so every case is a different scenario (no result reuse)
    return [scenario_case(base, {"simulation.stop": stop,
                                 "grid.fault.residual": round(0.05 + 0.4 * i / max(n - 1, 1) + tag, 6)},
                          index=i) for i in range(n)]


def batch(workers: int, n: int, stop: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp, \
            CampaignRunner(tmp, workers=workers, keep="none") as runner:
        runner.run(cases(workers, stop, tag=0.001))          # warm-up: one case per worker
        todo = cases(n, stop)
        t0 = time.perf_counter()
        records = runner.run(todo)
        wall = time.perf_counter() - t0
    bad = [r for r in records.values() if r["status"] != "ok"]
    if bad:
        raise SystemExit(f"{len(bad)} benchmark cases failed: {bad[0]['error']}")
    sim = [r["sim_s"] for r in records.values()]
    run = [r["run_s"] for r in records.values()]
    return {"wall": wall, "sim": statistics.mean(sim), "in_worker": statistics.mean(
        r - s for r, s in zip(run, sim)), "n": n}


def _spin(_=None) -> float:
    t = time.perf_counter()
    x = 0
    for i in range(4_000_000):
        x += i
    return time.perf_counter() - t


def reference_speedup() -> float:
    """Speed-up of 4 plain CPU loops in 2 processes over 1 (what the cores give right now)."""
    from multiprocessing import get_context

    t = time.perf_counter()
    for _ in range(4):
        _spin()
    one = time.perf_counter() - t
    with get_context("spawn").Pool(2) as pool:
        pool.map(_spin, range(2))                          # start-up outside the timing
        t = time.perf_counter()
        pool.map(_spin, range(4), chunksize=1)
        two = time.perf_counter() - t
    return one / two


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=12)
    ap.add_argument("--stop", type=float, default=0.4)
    args = ap.parse_args()
    load_before = os.getloadavg()
    ref_before = reference_speedup()
    one = batch(1, args.cases, args.stop)
    two = batch(2, args.cases, args.stop)
    ref_after = reference_speedup()
    load_after = os.getloadavg()
    print(f"campaign throughput: {args.cases} cases of Case A (SRF-PLL), stop {args.stop} s, "
          f"step 50 us; {os.cpu_count()} cores")
    print(f"load average (1, 5, 15 min) before {load_before[0]:.2f} {load_before[1]:.2f} "
          f"{load_before[2]:.2f}, after {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f}"
          " (other processes share the cores: ratios are only meaningful on an idle machine)")
    for name, r in (("1 worker", one), ("2 workers", two)):
        print(f"{name:>9}: {r['wall']:.2f} s for {r['n']} cases ({r['wall'] / r['n']:.3f} s/case); "
              f"master run {r['sim']:.3f} s/case; overhead in the worker {r['in_worker']:.3f} s/case")
    end_to_end = one["wall"] / one["n"] - one["sim"]
    print(f"overhead end to end with 1 warm worker: {end_to_end:.3f} s/case (target < 0.2 s)")
    speedup = one["wall"] / two["wall"]
    ref = 0.5 * (ref_before + ref_after)
    print(f"speed-up 2 workers / 1 worker: {speedup:.2f}x (target >= 1.8x on an idle machine)")
    print(f"peer: a plain CPU loop in 2 processes / 1 process: {ref_before:.2f}x before, "
          f"{ref_after:.2f}x after; campaign speed-up / loop speed-up = {speedup / ref:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
