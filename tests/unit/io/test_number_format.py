"""lbmsk.io.number_format (issue 16, the faster writer): byte for byte the text of the previous
implementation (tests/_number_format_reference.py, kept verbatim as the reference) for millions of
finite floats of every kind: random bit patterns (every binary exponent, both signs, subnormals),
the positional range, few significant digits, integers, zeros and -0.0, powers of ten and the floats
next to them, values whose 15-digit rounding carries to the next power of ten (9.999999999999995e-5),
exact and near halves of the 15th digit, the +-1e280 edge of the fast path; in tables of several
widths, block boundaries and separators. The layout itself is checked against a formatter written
from the rules in tests/unit/io/test_tables.py."""

from __future__ import annotations

import _number_format_reference as reference
import numpy as np
import pytest

from lbmsk.io.number_format import format_table

_RNG_SEED = 1616


def _assert_same(values: np.ndarray, n_cols: int, separator: str = "\t", newline: str = "\n") -> None:
    table = values[: values.size // n_cols * n_cols].reshape(-1, n_cols)
    new = format_table(table, separator, newline)
    old = reference.format_table(table, separator, newline)
    if new != old:
        new_lines, old_lines = new.split(newline.encode()), old.split(newline.encode())
        row = next(i for i, (a, b) in enumerate(zip(new_lines, old_lines)) if a != b)
        raise AssertionError(f"row {row} of {table.shape}: {table[row].tolist()!r}\n"
                             f"  new {new_lines[row]!r}\n  old {old_lines[row]!r}")


def _neighbours(values: np.ndarray, steps: int) -> np.ndarray:
    """values and the floats up to `steps` steps below and above each (finite ones)."""
    out, down, up = [values], values.copy(), values.copy()
    for _ in range(steps):
        down, up = np.nextafter(down, -np.inf), np.nextafter(up, np.inf)
        out += [down, up]
    both = np.concatenate(out)
    return both[np.isfinite(both)]


def _signed(rng: np.random.Generator, values: np.ndarray) -> np.ndarray:
    return values * rng.choice([-1.0, 1.0], values.size)


def test_random_bit_patterns_every_exponent_sign_and_subnormals() -> None:
    rng = np.random.default_rng(_RNG_SEED)
    values = rng.integers(0, 2**64, 3_000_000, dtype=np.uint64).view(np.float64)
    values = values[np.isfinite(values)]
    subnormal = _signed(rng, rng.integers(0, 2**52, 20_000, dtype=np.uint64).view(np.float64))
    smallest_normal = 2.2250738585072014e-308
    extremes = [5e-324, -5e-324, smallest_normal, np.nextafter(smallest_normal, 0), 1.7976931348623157e308]
    values = np.concatenate([values, subnormal, extremes])
    assert np.ptp(np.frexp(values)[1]) > 2000  # every binary exponent
    _assert_same(values, 7)


def test_positional_range_few_digits_integers_and_zeros() -> None:
    rng = np.random.default_rng(_RNG_SEED + 1)
    n = 600_000
    positional = rng.standard_normal(n) * 10.0 ** rng.integers(-6, 16, n)  # decimal exponents -6..15
    rounded = np.round(positional * 10.0 ** rng.integers(0, 10, n)) / 10.0 ** rng.integers(0, 10, n)  # few digits
    integers = _signed(rng, rng.integers(0, 10 ** rng.integers(1, 18, n), dtype=np.int64).astype(np.float64))
    small = np.concatenate([np.arange(-2000, 2001) / d for d in (1.0, 2.0, 4.0, 8.0, 10.0, 100.0, 1000.0)])
    values = np.concatenate([positional, rounded, integers, small, 2.0 ** np.arange(-60, 60)])
    values[rng.integers(0, values.size, 50_000)] = 0.0
    values[rng.integers(0, values.size, 50_000)] = -0.0
    for n_cols in (1, 3, 21):  # blocks of positional cells only (narrow slots) and mixed ones
        _assert_same(values, n_cols)
    _assert_same(positional[:200_000] % 1000.0, 21)  # no exponent in the whole table
    _assert_same(rounded[:200_000], 9, ",", "\n")


def test_powers_of_ten_and_their_neighbours() -> None:
    rng = np.random.default_rng(_RNG_SEED + 2)
    powers = np.array([float(f"1e{k}") for k in range(-323, 309)])  # correctly rounded
    near = _neighbours(powers, 64)
    # up to 2**26 float steps away: across the band where np.log10 decides the decimal exponent
    bits = np.repeat(powers.view(np.int64), 400) + rng.integers(-2**26, 2**26, powers.size * 400)
    spread = bits.view(np.float64)  # (a few beyond the largest float: NaN)
    with np.errstate(over="ignore"):  # 1e308 * 2: inf, dropped
        values = np.concatenate([near, -near, _signed(rng, spread), powers * 2, powers / 2, powers * 5])
    values = values[np.isfinite(values)]
    _assert_same(values, 5)
    _assert_same(near, 1)


def test_rounding_carries_to_the_next_power_and_halves_of_the_15th_digit() -> None:
    rng = np.random.default_rng(_RNG_SEED + 3)
    exponents = np.arange(-300, 301)
    # 15 nines and a half: rounds up to 10**(e+1) (9.999999999999995e-5), and its neighbours
    carry = _neighbours(np.array([float(f"9.999999999999995e{e}") for e in exponents]), 40)
    nines = _neighbours(np.array([float(f"9.99999999999999e{e}") for e in exponents]), 8)
    # d.dddddddddddddd5 x 10**e (the nearest floats to a half of the 15th digit), random mantissas
    m = rng.integers(10**14, 10**15, 40_000)
    e = rng.integers(-290, 291, m.size)
    halves = _neighbours(np.array([float(f"{a}5e{b - 14 - 1}") for a, b in zip(m.tolist(), e.tolist())]), 3)
    # exact halves in binary: 15-digit integers + 0.5 (round half to even), and m / 2**k
    exact = np.concatenate([rng.integers(10**14, 10**15, 100_000) + 0.5,
                            rng.integers(1, 2**53, 100_000) / 2.0 ** rng.integers(1, 60, 100_000)])
    values = np.concatenate([carry, nines, halves, exact])
    _assert_same(_signed(rng, values), 11)


def test_edges_of_the_fast_path_and_table_shapes() -> None:
    rng = np.random.default_rng(_RNG_SEED + 4)
    edges = _neighbours(np.array([1e280, 9.99999999999999e280, 9.999999999999995e280, 1e281, 1e-280, 9.999999999999995e-281,
                                  1e-281, 1e-5, 9.999999999999995e-6, 1e15, 999999999999999.5, 1e-6, 1e100, 1e-100]), 30)
    values = np.concatenate([edges, -edges, rng.standard_normal(150_000) * 10.0 ** rng.integers(-290, 290, 150_000)])
    for n_cols in (1, 2, 13, 70_000):  # rows wider than a block (65,536 cells); block and row boundaries everywhere
        _assert_same(values, n_cols)
    _assert_same(values, 4, ";", "\r")
    for shape in ((0, 3), (4, 0), (1, 1)):
        table = np.full(shape, 0.1)
        assert format_table(table) == reference.format_table(table)


def test_non_finite_values_are_written_as_python_does() -> None:
    # (not compared with the reference: it formats NaN through a platform-dependent integer cast)
    table = np.array([[np.nan, np.inf, -np.inf, 1.0], [0.5, -np.nan, 1e300, -0.0]])
    assert format_table(table) == b"nan\tinf\t-inf\t1\n0.5\tnan\t1e+300\t0\n"


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="2-D"):
        format_table(np.zeros(3))
    with pytest.raises(ValueError, match="one ASCII character"):
        format_table(np.zeros((2, 2)), separator=", ")
