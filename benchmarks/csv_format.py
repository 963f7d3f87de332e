"""CSV number formatting: the C formatter (harness/results/csvformat.c) against Python's "%.17g".

    python benchmarks/csv_format.py [--rows 12001] [--cols 39] [--repeat 5] [--seed 0]
                                    [--fresh-buffer]

Times `harness.results.writer.format_rows` on a chunk of `--rows` rows of a time and `--cols`
values (default: the shape of case B's results, scenarios/case_b_ffc.toml), once with the C
formatter and once with the Python fallback the recorder uses without a compiler. The values
are synthetic, drawn log-uniformly per class:
- "mix": case B's distribution of values: 80 % regular, 13 % zeros, 4 % tiny, 3 % negative,
- "regular": 1e-3 <= x < 10,
- "zero": exact +0.0,
- "tiny": 1e-20 <= x < 1e-12 (residuals),
- "negative": -10 < x <= -1e-3.
The C formatter writes into a buffer kept from call to call, as the recorder's CSV sink does
(`scratch`), so that its column is the formatting, not the allocation and page faults of a new
10 MB buffer per call and the copies out of it (`--fresh-buffer` times those too, as this
benchmark did at first). Prints ns per value (the chunk's time over its number of values, time
column included), best of `--repeat` runs of this process' CPU time, which other processes on a
shared machine do not inflate.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness.results import writer  # noqa: E402

#: case B's values: the share of each class
MIX = {"regular": 0.80, "zero": 0.13, "tiny": 0.04, "negative": 0.03}


def draw(kind: str, size: int, rng: np.random.Generator) -> np.ndarray:
    if kind == "regular":
        return 10.0 ** rng.uniform(-3, 1, size)
    if kind == "zero":
        return np.zeros(size)
    if kind == "tiny":
        return 10.0 ** rng.uniform(-20, -12, size)
    if kind == "negative":
        return -(10.0 ** rng.uniform(-3, 1, size))
    if kind == "mix":
        kinds = rng.choice(list(MIX), size=size, p=list(MIX.values()))
        values = np.empty(size)
        for k in MIX:
            chosen = kinds == k
            values[chosen] = draw(k, int(chosen.sum()), rng)
        return values
    raise ValueError(kind)


def best_seconds(table: np.ndarray, row_format: str, repeat: int,
                 scratch: bytearray | None) -> float:
    times, rows = table[:, 0].copy(), np.ascontiguousarray(table[:, 1:])
    if scratch is not None:
        release(writer.format_rows(times, rows, row_format, scratch))   # grows it: not timed
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        lines = writer.format_rows(times, rows, row_format, scratch)
        best = min(best, time.process_time() - start)
        release(lines)
    return best


def release(lines: bytes | memoryview) -> None:
    if isinstance(lines, memoryview):
        lines.release()             # so that the scratch buffer may be resized


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=12001)
    parser.add_argument("--cols", type=int, default=39)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fresh-buffer", action="store_true",
                        help="a new output buffer per call (no scratch buffer kept)")
    args = parser.parse_args()
    if writer.native_formatter() is None:
        sys.exit("no C compiler here: the C formatter cannot be built")
    rng = np.random.default_rng(args.seed)
    row_format = ",".join(["%.17g"] * (args.cols + 1)) + "\n"
    n = args.rows * (args.cols + 1)
    buffer = "a new buffer per call" if args.fresh_buffer else "a kept buffer"
    print(f"{args.rows} rows x {args.cols + 1} values, best of {args.repeat} (CPU time), "
          f"C into {buffer}")
    print(f"{'values':<10} {'C ns/value':>11} {'Python ns/value':>16} {'speed-up':>9}")
    for kind in ["mix", *MIX]:
        table = draw(kind, n, rng).reshape(args.rows, args.cols + 1)
        scratch = None if args.fresh_buffer else bytearray()
        native = best_seconds(table, row_format, args.repeat, scratch)
        writer._formatter = False                   # the recorder's fallback without a compiler
        try:
            python = best_seconds(table, row_format, args.repeat, None)
        finally:
            writer._formatter = None
        print(f"{kind:<10} {native / n * 1e9:>11.1f} {python / n * 1e9:>16.1f} "
              f"{python / native:>8.1f}x")


if __name__ == "__main__":
    main()
