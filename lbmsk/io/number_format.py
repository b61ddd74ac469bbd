"""Vectorised decimal formatting of float tables: 15 significant digits, ``%g``-like, in bulk.

Python's shortest round-trip ``repr`` costs about 1 µs per number, which made writing half of a
file-in-file-out inverse dynamics run. Here the digits of a whole (n, m) table are computed with
exact float and integer arithmetic, in blocks of rows, and laid out in a fixed 24-byte slot per cell
(32 bytes in a block that has a cell in scientific notation), every byte not written NUL:

    word 0  [NUL ...][lead][sign]["0.000"]   right-aligned, so that it touches word 1
    word 1-2 [16 characters of N]            N: the 15 digits of the mantissa with a 0 inserted
                                             where the point goes (the point is OR-ed there)
    word 3  ["e±XX(X)"][NUL ...]             only in a block with scientific cells

``lead`` is the separator that precedes the cell (the newline before the first cell of a row; none
before the first cell of a block, whose newline is appended), so each positional cell is one run of
text in its slot. Word 0 and the ASCII mask of words 1-2 ("0" where a digit shows, "." at the
point, NUL for dropped trailing zeros) are one row of a small table, chosen by (lead, sign,
exponent class, position of N's last non-zero digit); the digit values come from a table of
four-digit groups; ``bytes.translate`` squeezes the NULs out in one pass (a third of the time:
fewer bytes and runs per cell than a slot for every possible byte). The decimal exponent comes
from the binary one (np.log10 only next to powers of ten). About 0.12 µs a number: a 10,000 x 21
table in 24 ms, 2.0x the previous 48-byte layout (49 ms, same bytes for every finite float) and 8x
Python's ``repr`` (benchmarks/README.md, "Writer A/B (issue 16)").

Precision: :data:`DIGITS` = 15 significant digits (C's ``DBL_DIG``), rounded to nearest, trailing
zeros dropped; positional for decimal exponents -5 <= e < 15, else ``d.ddde±XX``. Every float
reads back within 1e-14 relative of what was written (half a unit of the 15th digit, 5e-15, plus
one float rounding when scaling; tests/unit/io/test_tables.py checks it), and 15 digits is the most that
every decimal survives decimal -> binary -> decimal, so a table read and written again keeps its
text. ``-0.0`` is written ``0``. Values whose exponent is outside [-280, 280] (where the scaling
below could over- or underflow), subnormals, NaN and infinities are formatted by Python one by
one, in its shortest exact form (15 digits could round the largest floats to infinity).
"""

from __future__ import annotations

import numpy as np

DIGITS = 15  # significant digits written (DBL_DIG)
_EXP_LIMIT = 280  # beyond this decimal exponent the scale factors leave the table: slow path
_BLOCK = 65536  # cells formatted at a time (bounded memory; 16k-128k measured: 64k 6 % ahead on 2 cores)
_U = np.uint64

# --- decimal exponent e = floor(log10(x)) from x's binary exponent, without np.log10 (20 ns a value):
# a binade [2**k, 2**(k+1)) holds at most one power of ten, and below it e is one less than above.
# Within _NEAR float steps (~2e-9 relative) of that power np.log10 decides, as it always did: its
# rounding can tip floor() there, and where both M(e) and M(e + 1) have 15 digits it picks the text
# (9.999999999999993e-21, whose log10 rounds to -20, is written 1e-20), so the text stays what it was.
_NEAR = 1 << 24
_FAR = np.iinfo(np.int64).max  # the bit pattern for a binade with no power of ten near it
_SLOW_EXPONENT = 1 << 20  # biased exponent 0 (subnormals) and 2047 (NaN, inf): formatted by Python


def _binade_tables() -> tuple[np.ndarray, np.ndarray]:
    """(decimal exponent below the binade's power of ten, bit pattern of that power) for each
    biased binary exponent; a binade without a power near it: its one exponent and _FAR."""
    powers = np.array([float(f"1e{p}") for p in range(-307, 309)]).view(np.int64)  # correctly rounded
    starts = np.arange(2048, dtype=np.int64) << 52
    below = np.searchsorted(powers, starts, side="right") - 1 - 307  # 10**below <= 2**(b - 1023)
    power_bits = np.full(2048, _FAR, dtype=np.int64)
    for edge in (-2 * _NEAR, 2 * _NEAR):  # each power's binade (both, at the edge of one)
        binades = (powers + edge) >> 52
        below[binades], power_bits[binades] = np.arange(-307, 309) - 1, powers
    below[[0, 2047]] = _SLOW_EXPONENT
    return below, power_bits


_BELOW, _POWER_BITS = _binade_tables()

# --- scaling to the 15-digit integer M = rint(x * 10**s / 10**-s), s = DIGITS - 1 - e: one factor
# is 1, the other exact up to 10**22 (the same factors and operations as before: the same M to the
# last bit); s clipped to +-300.
_TEN = 10.0 ** np.arange(301)
_SHIFTS = np.arange(-300, 301)  # s at index s + 300
_UP, _DOWN = _TEN[np.maximum(_SHIFTS, 0)], _TEN[np.maximum(-_SHIFTS, 0)]

# --- layout, by decimal exponent (tables indexed by e + _EXP_LIMIT)
_E = np.arange(-_EXP_LIMIT, _EXP_LIMIT + 1)
_POSITIONAL = (_E >= -5) & (_E < DIGITS)
# N = M + 9 q 10**j (q = M // 10**j) is M with a 0 inserted before its last j digits: after the
# integer part (positional e >= 0), after the first digit (scientific), or in front (e < 0: j = 15).
_J = np.select([_E < -5, _E < 0, _E < DIGITS], [DIGITS - 1, DIGITS, DIGITS - 1 - _E], DIGITS - 1)
_POW_J = 10.0 ** _J
_POW9_J = np.array([9 * 10 ** int(j) for j in _J], dtype=np.int64)
_CLASSES = 22  # decimal exponent -5..14 (positional: class e + 5), scientific with 2 and 3 exponent digits
_LASTS = 17  # position of N's last non-zero character, -1 (the value 0) .. 15
_KIND = 2 * _CLASSES * _LASTS  # rows per lead character (separator, newline, none)
_CLASS = np.where(_POSITIONAL, _E + 5, np.where(np.abs(_E) >= 100, 21, 20))
_CLASS_ROW = (_CLASS * _LASTS).astype(np.intp)
_EXPONENT_WORD = np.array([0 if p else int.from_bytes(f"e{e:+03d}".encode().ljust(8, b"\0"), "little")
                           for e, p in zip(_E.tolist(), _POSITIONAL)], dtype=np.uint64)


def _cell_row(negative: bool, cls: int, last: int) -> bytes:
    """Words 0-3 of one kind of cell, with no lead character: word 0 as written, words 1-2 the mask
    OR-ed on N's digit values ("0" where a digit shows, "." at the point, NUL elsewhere), word 3 NUL."""
    chars = bytearray(16)  # the 16 characters of N
    head = b"-" if negative and last >= 0 else b""  # last -1: the value 0 ("-0.0" is written "0")
    if cls < 5:  # 0.000ddd: "0.000" ends in N's first character (a 0 since q = 0), then the digits
        prefix = b"0." + b"0" * (4 - cls)
        head += prefix[:-1]
        chars[0] = prefix[-1]
        chars[1:last + 1] = b"0" * last
    else:  # point at p (after the integer part, or after the first digit), shown if digits follow
        p = cls - 4 if cls < 20 else 1
        chars[:p] = b"0" * p
        if last > p:
            chars[p:last + 1] = b"." + b"0" * (last - p)
    return head.rjust(8, b"\0") + bytes(chars) + bytes(8)


_BASE_CELLS = np.frombuffer(b"".join(_cell_row(bool(s), c, last) for s in range(2) for c in range(_CLASSES)
                                     for last in range(-1, 16)), dtype=np.uint8).reshape(_KIND, 32)
_LEAD_AT = 7 - np.count_nonzero(_BASE_CELLS[:, :8], axis=1)  # where the lead character goes


def _cells(sep: bytes, end: bytes) -> np.ndarray:
    """(3 * _KIND, 4) words: row ((lead * 2 + negative) * _CLASSES + class) * _LASTS + last + 1,
    lead 0: the separator, 1: the newline, 2: none."""
    cells = np.tile(_BASE_CELLS, (3, 1))
    cells[np.arange(_KIND), _LEAD_AT] = sep[0]
    cells[np.arange(_KIND, 2 * _KIND), _LEAD_AT] = end[0]
    return cells.view(np.uint64)


_CELL_TABLES: dict[tuple[bytes, bytes], tuple[np.ndarray, np.ndarray]] = {}
# Digit values (0-9, not yet ASCII) of a four-digit group in the low or the high half of a word.
_GROUP = ((np.arange(10000)[:, None] // np.array([1000, 100, 10, 1])) % 10).astype(np.uint64)
_GROUP_LOW = (_GROUP << (_U(8) * np.arange(4, dtype=np.uint64))).sum(axis=1, dtype=np.uint64)
_GROUP_HIGH = _GROUP_LOW << _U(32)
# 1 + index of the last non-zero byte of a word of digit values, from its float64 exponent field
# (no rounding can reach the next power of two: every byte is at most 9), 0 for a zero word.
_biased = np.arange(2048)
_LAST_LOW = np.where(_biased >= 1023, ((_biased - 1023) >> 3) + 1, 0).astype(np.intp)
_LAST_HIGH = np.where(_biased >= 1023, ((_biased - 1023) >> 3) + 9, 0).astype(np.intp)
# the same from N's last four digits alone when they are not all 0 (nearly always, in computed data)
_LAST_GROUP = np.where(_GROUP.any(axis=1), 16 - (_GROUP[:, ::-1] != 0).argmax(axis=1), 0).astype(np.intp)


def _digit_values(eight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(digits, low group): the 8 digits of uint64 values below 10**8 as byte values, the most
    significant first (in the lowest byte), and their last four as an integer."""
    high = (eight * _U(109951163)) >> _U(40)  # // 10**4, exact below 10**8 (and no overflow)
    low = (eight - high * _U(10000)).view(np.int64)
    return _GROUP_LOW.take(high.view(np.int64)) | _GROUP_HIGH.take(low), low


def format_table(table: np.ndarray, separator: str = "\t", newline: str = "\n") -> bytes:
    """ASCII text of a finite 2-D float table: one line per row, cells joined by ``separator``."""
    values = np.ascontiguousarray(table, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError(f"format_table needs a 2-D table, got shape {values.shape}")
    sep, end = separator.encode("ascii"), newline.encode("ascii")
    if len(sep) != 1 or len(end) != 1:
        raise ValueError("separator and newline must be one ASCII character each")
    n_rows, n_cols = values.shape
    if values.size == 0:
        return end * n_rows
    if (sep, end) not in _CELL_TABLES:
        cells = _cells(sep, end)
        _CELL_TABLES[sep, end] = (np.ascontiguousarray(cells[:, :3]), cells)
    tables = _CELL_TABLES[sep, end]
    step = max(1, _BLOCK // n_cols)
    return b"".join(_format_block(values[start:start + step], tables, sep, end) for start in range(0, n_rows, step))


def _format_block(values: np.ndarray, tables: tuple[np.ndarray, np.ndarray], sep: bytes, end: bytes) -> bytearray:
    n_rows, n_cols = values.shape
    flat = values.ravel()
    magnitude = np.abs(flat)
    zero = magnitude == 0.0
    magnitude[zero] = 2.0  # any value far from a power of ten; its digits are replaced below
    bits = magnitude.view(np.int64)
    binade = bits >> 52
    exponent = _BELOW.take(binade)
    power = _POWER_BITS.take(binade)
    exponent += bits >= power
    power -= bits
    power += _NEAR  # near: |bits - power| < _NEAR, as one unsigned comparison (_FAR wraps: far)
    near = power.view(np.uint64) < _U(2 * _NEAR)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if near.any():
            index = np.flatnonzero(near)
            exponent[index] = np.floor(np.log10(magnitude[index]))
        mantissa = _scaled(magnitude, exponent)
        wrong = mantissa >= 10.0 ** DIGITS
        wrong |= mantissa < 10.0 ** (DIGITS - 1)
        if wrong.any():  # log10 was one off next to a power of ten, or rounding carried to 10**15
            index = np.flatnonzero(wrong)
            m = mantissa[index]
            exponent[index] += (m >= 10.0 ** DIGITS).astype(np.int64) - (m < 10.0 ** (DIGITS - 1))
            mantissa[index] = _scaled(magnitude[index], exponent[index])  # now in range (unless slow)
    slow = exponent > _EXP_LIMIT
    slow |= exponent < -_EXP_LIMIT
    off = zero | slow
    mantissa[off] = 0.0
    exponent[off] = 0
    e_index = exponent + _EXP_LIMIT
    # N = M + 9 q 10**j (< 10**16: int64), then its digit values in two words of 8
    q = mantissa / _POW_J.take(e_index)
    np.floor(q, out=q)  # exact: M < 2**53, 10**j exact
    n_digits = q.astype(np.int64)
    n_digits *= _POW9_J.take(e_index)
    n_digits += mantissa.astype(np.int64)
    n_digits = n_digits.view(np.uint64)
    high = n_digits // _U(10 ** 8)
    n_digits -= high * _U(10 ** 8)
    first, _ = _digit_values(high)
    second, group = _digit_values(n_digits)
    last = _LAST_GROUP.take(group)  # 1 + position of N's last non-zero character; 0: not in the last 4
    if not last.all():
        unknown: np.ndarray | slice = np.flatnonzero(last == 0) if 4 * np.count_nonzero(last) > 3 * last.size else slice(None)
        last[unknown] = np.maximum(_LAST_LOW.take(first[unknown].astype(np.float64).view(np.int64) >> 52),
                                  _LAST_HIGH.take(second[unknown].astype(np.float64).view(np.int64) >> 52))
    row = _CLASS_ROW.take(e_index)
    row += last
    sign = flat.view(np.int64) >> 63  # -1 where the sign bit is set (-0.0: its row has no "-")
    sign &= _CLASSES * _LASTS
    row += sign
    grid = row.reshape(n_rows, n_cols)
    grid[:, 0] += _KIND  # a newline leads the first cell of a row
    grid[0, 0] += _KIND  # nothing the first of the block
    # the exponent word only where needed (and for Python's text of a slow cell: up to 25 bytes)
    scientific = bool(exponent.min() < -5 or exponent.max() >= DIGITS or slow.any())
    width = 4 if scientific else 3
    buf = bytearray(flat.size * 8 * width)
    words = np.frombuffer(buf, dtype=np.uint64).reshape(flat.size, width)
    np.take(tables[scientific], row, axis=0, out=words, mode="clip")
    words[:, 1] |= first
    words[:, 2] |= second
    if scientific:
        words[:, 3] = _EXPONENT_WORD.take(e_index)
    for k in np.flatnonzero(slow):  # rare: beyond 1e+-280, subnormal, NaN, inf
        cell = words[k].view(np.uint8)
        cell[:] = 0
        cell_text = (b"" if k == 0 else end if k % n_cols == 0 else sep) + repr(float(flat[k])).encode("ascii")
        cell[:len(cell_text)] = np.frombuffer(cell_text, dtype=np.uint8)
    # bytes.translate squeezes out the NULs in one pass in C (numpy's boolean indexing is slower);
    # a bytearray buffer lets numpy write into it directly (no tobytes copy)
    text = buf.translate(None, b"\0")
    text += end
    return text


def _scaled(magnitude: np.ndarray, exponent: np.ndarray) -> np.ndarray:
    """M = rint(x * 10**s / 10**-s), s = DIGITS - 1 - e (one of the factors 1): an integer held
    as float64, after one float rounding of the scaling."""
    index = DIGITS - 1 + 300 - exponent
    mantissa = magnitude * _UP.take(index, mode="clip")
    if exponent.max() >= DIGITS:  # else every divisor is 1
        mantissa /= _DOWN.take(index, mode="clip")
    return np.rint(mantissa, out=mantissa)
