"""The C number formatter (csvformat.c) writes the bytes of Python's "%.17g", value by value.

Python's "%" formatting rounds with its own correctly rounded dtoa (not the C library's printf),
so it is an independent reference; every comparison is exact (byte-identical), no tolerance.
"""
import math
import sys
from decimal import Decimal

import numpy as np
import pytest

from harness.results import writer

DBL_MIN = sys.float_info.min                 # the smallest normal double, ~2.2e-308


@pytest.fixture(autouse=True)
def native():
    if writer.native_formatter() is None:
        pytest.skip("no C compiler: only the Python formatter exists here")


def assert_formatted_as_python(values) -> None:
    values = [float(v) for v in values]
    rows = np.array(values).reshape(-1, 1)
    lines = writer.format_rows(np.zeros(len(values)), rows, "%.17g,%.17g\n").decode().splitlines()
    written = [line.split(",", 1)[1] for line in lines]
    expected = ["%.17g" % v for v in values]
    wrong = [(v.hex(), w, e) for v, w, e in zip(values, written, expected) if w != e]
    assert not wrong, f"{len(wrong)} of {len(values)} differ (value, C, Python): {wrong[:5]}"


def neighbours(values, steps: int = 1) -> list[float]:
    """Each value and the `steps` doubles either side of it."""
    out = []
    for v in values:
        out.append(v)
        below = above = v
        for _ in range(steps):
            below, above = math.nextafter(below, -math.inf), math.nextafter(above, math.inf)
            out += [below, above]
    return out


def test_zeros_keep_their_sign():
    assert_formatted_as_python([0.0, -0.0])
    lines = writer.format_rows(np.array([0.0]), np.array([[-0.0]]), "%.17g,%.17g\n")
    assert lines == b"0,-0\n"


def test_random_bit_patterns_of_normal_doubles():
    """Every binary exponent, both signs: random 64-bit patterns, zeros, subnormals, inf and nan
    left out."""
    bits = np.random.default_rng(11).integers(0, 2 ** 64, 210_000, dtype=np.uint64,
                                              endpoint=False)
    values = bits.view(np.float64)
    values = values[np.isfinite(values) & (np.abs(values) >= DBL_MIN)][:200_000]
    assert len(values) == 200_000
    assert_formatted_as_python(values)


def test_tiny_numbers_and_powers_of_ten():
    rng = np.random.default_rng(12)
    tiny = 10.0 ** rng.uniform(-30, -11, 100_000) * rng.choice([-1.0, 1.0], 100_000)
    powers = [float(f"1e{k}") for k in range(-307, 17)]      # correctly rounded 10^k
    assert_formatted_as_python([*tiny, *neighbours(powers, steps=2)])


def test_ties_round_half_to_even():
    """m * 2^-k with m odd has the exact decimal digits m * 5^k; when those are 18 digits, the
    17-digit rounding is a tie. (Below 1e-11 there are none: m * 5^k would need m < 1.)"""
    rng = np.random.default_rng(13)
    ties = []
    for k in range(2, 26):
        low, high = -(-10 ** 17 // 5 ** k), min(-(-10 ** 18 // 5 ** k), 2 ** 53)
        for m in rng.integers(low, high, 200):
            m = int(m) | 1
            if m < high:
                ties += [math.ldexp(m, -k), -math.ldexp(m, -k)]
    for x in ties:
        digits = Decimal(x).as_tuple().digits
        assert len(digits) == 18 and digits[-1] == 5, x
    assert len(ties) > 4000
    assert_formatted_as_python(ties)


def test_nearest_doubles_to_ties_at_every_exponent():
    """The double nearest to a 17-digit number plus half a unit of its last digit: its digits
    past the 17th are 4999... or 5000..., so the rounding rests on the bits far below the half."""
    rng = np.random.default_rng(14)
    values = []
    for exponent in range(-307, 17):
        for d in rng.integers(10 ** 16, 10 ** 17, 20):
            values.append(float(f"{d}5e{exponent - 17}"))
    assert_formatted_as_python(neighbours(values))


def test_edges_of_the_exact_paths():
    largest_subnormal = math.nextafter(DBL_MIN, 0.0)
    edges = [*neighbours([DBL_MIN, 1e-11, 1e17, 1e-10, 1e-12], steps=3), largest_subnormal,
             5e-324, 1.7976931348623157e308, math.inf, -math.inf, math.nan]
    assert_formatted_as_python([*edges, *(-v for v in edges)])


def test_rows_of_every_kind_of_double(monkeypatch):
    """Whole rows, C and Python formatting alike."""
    rng = np.random.default_rng(3)
    special = [0.0, -0.0, 0.1, 1 / 3, 1e16, 1e17, 99999999999999999.0, 1e-11, 9.99999999999e-12,
               1e-7, 1e-5, 1e-4, math.pi, -1e-300, 2.0 ** -1074, 1e308, math.inf, -math.inf,
               math.nan, 0.5, 2.5]
    powers = 10.0 ** np.arange(-20, 25)
    values = np.concatenate([rng.standard_normal(50_000) * 10.0 ** rng.integers(-15, 20, 50_000),
                             special, powers, np.nextafter(powers, 0), np.nextafter(powers, np.inf),
                             rng.integers(0, 2 ** 53, 2000).astype(float), np.sin(np.arange(5000.0))])
    rows = values.reshape(-1, 1)
    times = np.arange(len(values)) * 1e-4
    fmt = "%.17g,%.17g\n"
    native = writer.format_rows(times, rows, fmt)
    monkeypatch.setattr(writer, "_formatter", False)
    assert writer.format_rows(times, rows, fmt) == native
