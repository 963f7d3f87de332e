"""The EMT Grid + CollectorNetwork (Case A, prescribed converter currents, an ag fault) against
ngspice at several steps: the convergence table of modelica/README.md (EMT integration).

    python benchmarks/emt_ngspice_steps.py                  # h = 5, 2.5, 1 us
    python benchmarks/emt_ngspice_steps.py --steps 5e-6 2e-6

The circuit, the coupling and the breaker are `tests/emt/test_emt_ngspice.py`'s (ngspice at
h/10); the errors are the largest over the GCP, bus and terminal voltages of the three phases,
p.u., per window after the inception and after the pole's opening at current zero, and
everywhere else. Needs ngspice on PATH (Debian package ngspice).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "emt"))
import test_emt_ngspice as bench  # noqa: E402  (the test's circuit and coupling)


def windows(t: np.ndarray, err: np.ndarray, t0: float, h: float, ends: list[float]) -> list[float]:
    """The largest error over the 1st sample after t0, the 2nd-3rd, then up to each of `ends`."""
    bounds = [t0 + 0.5 * h, t0 + 1.5 * h, t0 + 3.5 * h] + [t0 + e for e in ends]
    return [float(err[(t >= a) & (t < b)].max()) for a, b in zip(bounds, bounds[1:])]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=float, nargs="+", default=[5e-6, 2.5e-6, 1e-6])
    args = ap.parse_args(argv)
    if bench.NGSPICE is None:
        print("ngspice not found on PATH (Debian package ngspice)", file=sys.stderr)
        return 2
    print("| h | after the inception: 1st, 2nd-3rd, to 0.1 ms, to 0.3 ms, to 1 ms "
          "| after the opening: 1st, 2nd-3rd, to 0.1 ms, to 1 ms | elsewhere |")
    print("|---|---|---|---|")
    for h in args.steps:
        with tempfile.TemporaryDirectory() as tmp:
            t, v, ref, t_open = bench.compared(True, h, Path(tmp))
        err = np.abs(v - ref).max(axis=1)
        inc = windows(t, err, bench.T_FAULT, h, [1e-4, 3e-4, 1e-3])
        opn = windows(t, err, t_open, h, [1e-4, 1e-3])
        rest = ~(((t > bench.T_FAULT) & (t < bench.T_FAULT + 1e-3)) | ((t > t_open) & (t < t_open + 1e-3)))
        fmt = lambda xs: ", ".join(f"{x:.2g}" for x in xs)
        print(f"| {h * 1e6:g} us | {fmt(inc)} | {fmt(opn)} | {err[rest].max():.2g} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
