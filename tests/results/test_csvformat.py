"""The C number formatter (csvformat.c) writes the bytes of Python's "%.17g", value by value.

Python's "%" formatting rounds with its own correctly rounded dtoa (not the C library's printf),
so it is an independent reference; every comparison is exact (byte-identical), no tolerance.
"""
import math
import sys
from decimal import Decimal
from fractions import Fraction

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


def test_both_sides_of_every_power_of_ten():
    """The decimal exponent comes from the binary one and a table of the smallest double >= 10^k,
    k = -307 .. 17: the doubles on either side of each 10^k, found with exact rationals."""
    values = []
    for k in range(-307, 18):
        power = Fraction(10) ** k
        above = float(power)
        if Fraction(above) < power:
            above = math.nextafter(above, math.inf)
        below = math.nextafter(above, 0.0)
        assert Fraction(below) < power <= Fraction(above)
        values += [below, above, math.nextafter(above, math.inf)]
    assert_formatted_as_python([*values, *(-v for v in values)])


def test_smallest_and_largest_mantissa_at_every_binary_exponent():
    """2^E and (2^53 - 1) 2^(E-52) for every binary exponent of a normal double below 1e17:
    the ends of the range of shifts each exact path assumes."""
    values = []
    for exponent in range(-1022, 57):
        values += neighbours([math.ldexp(1.0, exponent), math.ldexp(2.0 ** 53 - 1, exponent - 52)])
    values = [v for v in values if DBL_MIN <= v < 1e17]
    assert_formatted_as_python([*values, *(-v for v in values)])


def test_the_128_bit_path_and_its_edges():
    """1e-38 <= |x| < 1e-11 multiplies by 5^q in 128 bits; below, in limbs."""
    rng = np.random.default_rng(15)
    values = 10.0 ** rng.uniform(-40, -10, 100_000) * rng.choice([-1.0, 1.0], 100_000)
    edges = neighbours([1e-38, 1e-39, 1e-11], steps=3)
    assert_formatted_as_python([*values, *edges, *(-v for v in edges)])


def significant_digits_and_exponent(text: str) -> tuple[int, int]:
    mantissa, _, exponent = f"{Decimal(text):e}".partition("e")
    return len(mantissa.replace("-", "").replace(".", "").rstrip("0")), int(exponent)


def test_every_digit_count_at_every_point_position():
    """The point goes after a varying number of digits and the trailing zeros are dropped: short
    decimals (1ddd...d, or one digit d) * 10^k whose nearest double "%.17g" writes short again
    give every count of 1 to 17 digits at every exponent of the fixed-point layouts, -4 to 16,
    and every count in the d.ddde-XX layout down to 1e-38. (Not every count at every exponent
    there: no double is written as 1 digit times 10^-5, for instance.)"""
    rng = np.random.default_rng(16)
    values, seen = [], set()
    for exponent in range(-38, 17):
        for digits in range(1, 18):
            for _ in range(20):
                lead = str(rng.integers(1, 10)) if digits == 1 else "1"
                tail = "".join(str(d) for d in rng.integers(0, 10, digits - 1))
                if digits > 1 and tail[-1] == "0":
                    tail = tail[:-1] + "7"
                x = float(f"{lead}{tail}e{exponent - digits + 1}")
                values += [x, -x]
                seen.add(significant_digits_and_exponent("%.17g" % x))
    fixed = {(d, x) for d in range(1, 18) for x in range(-4, 17)}
    assert fixed <= seen, sorted(fixed - seen)[:10]
    assert {d for d, x in seen if x < -4} == set(range(1, 18))
    assert_formatted_as_python(values)


def test_writes_stay_inside_the_documented_buffer():
    """A number is written by stores of fixed sizes, some past its end: csv_rows still writes
    nothing beyond nrows * (ncols + 1) * 25 bytes, with the longest numbers of each layout."""
    import ctypes

    longest = [-1.2345678901234567e-300, -1.2345678901234567e-30, -0.00012345678901234567,
               -1234567890123456.8, -99999999999999984.0, -2.2250738585072014e-308,
               -5e-324, -1.7976931348623157e308]
    for value in longest:
        rows = np.full((3, 4), value)
        times = np.full(3, value)
        size = rows.shape[0] * (rows.shape[1] + 1) * 25
        guard = 64
        buffer = ctypes.create_string_buffer(b"\xaa" * (size + guard), size + guard)
        written = writer.native_formatter()[0](times.ctypes.data, rows.ctypes.data, 3, 4,
                                               ctypes.addressof(buffer))
        assert written <= size
        assert buffer.raw[size:] == b"\xaa" * guard, value
        expected = ("%.17g," * 4 + "%.17g\n") % ((value,) * 5)
        assert buffer.raw[:written] == (expected * 3).encode()
