"""The previous implementation of lbmsk.io.number_format.format_table (48-byte cells, a point slot
after every digit), verbatim but for this docstring: the reference that tests/unit/io/test_number_format.py
compares the current one with, byte for byte. Not used by lbmsk."""

from __future__ import annotations

import numpy as np

DIGITS = 15  # significant digits written (DBL_DIG)
_EXP_LIMIT = 280  # beyond this decimal exponent the scale factors 10**s leave _TEN: slow path
_TEN = 10.0 ** np.arange(301)  # powers of ten for scaling (exact up to 10**22)
_BLOCK = 65536  # cells formatted at a time (bounded memory for long tables)
# Four decimal digits per table lookup, as the 8 bytes of four digit/point pairs (the digit first,
# the point slot NUL): row g as written ("0120"), row 10000 + g with trailing zeros as NUL ("012",
# for the group that ends a number); the leading group of a 15-digit mantissa (its first digit is
# always the 0 of a 16-digit string) also with that zero as NUL. And each group's trailing zeros.
_DIGITS4 = (np.arange(10000)[:, None] // np.array([1000, 100, 10, 1])) % 10  # (10000, 4), most significant first
_TRAILING_ZEROS = np.cumprod(_DIGITS4[:, ::-1] == 0, axis=1).sum(axis=1).astype(np.int16)  # 0000: 4


def _group_table(null_leading: bool) -> np.ndarray:
    """(20000,) words: rows g and 10000 + g as described above (vectorised: built at import)."""
    chars = np.broadcast_to((48 + _DIGITS4).astype(np.uint8), (2, 10000, 4)).copy()
    chars[1][np.arange(4)[None, :] >= 4 - _TRAILING_ZEROS[:, None]] = 0  # trailing zeros of an ending group
    if null_leading:
        chars[:, :, 0] = 0
    pairs = np.zeros((2, 10000, 8), dtype=np.uint8)
    pairs[:, :, 0::2] = chars
    return pairs.reshape(20000, 8).view(np.uint64).ravel()


_GROUPS, _LEADING_GROUPS = _group_table(False), _group_table(True)
_ZERO, _DOT, _MINUS, _PLUS, _E = 48, 46, 45, 43, 101
# Cell layout, 48 bytes = 6 words of 8: [sign]["0.0000"][NUL] [d0 . d1 . d2 . ... d15 .] [e ± h t u]
# [separator][NUL NUL]; d0 is the leading zero of the 16-digit mantissa string, never shown. Every
# byte a cell may need has its place. The fixed bytes (sign, "0.", point, "e", zeros that fill an
# integer part) depend only on (sign, decimal exponent class, number of significant digits) and come
# from one table lookup, NUL where nothing is written; the digits (trailing zeros NUL) are OR-ed in
# a word (four digits) at a time; the NULs are squeezed out in one pass.
_SIGN, _PREFIX, _DIGIT, _EXP, _SEP = 0, 1, 8, 40, 45
_WIDTH = 48
_CLASSES = 22  # decimal exponent -5..14 (positional: class e + 5), then scientific with 2 and 3 exponent digits
_SCI2, _SCI3 = 20, 21


def _cell_row(negative: bool, cls: int, significant: int) -> np.ndarray:
    """The fixed bytes of one kind of cell (sign, exponent class, significant digits; 0 digits: the
    value 0), NUL elsewhere; the significant digits are not in it."""
    row = np.zeros(_WIDTH, dtype=np.uint8)
    row[_SIGN] = _MINUS if negative else 0
    digit = lambda j: _DIGIT + 2 * j  # noqa: E731 - the j-th significant digit (1-based)
    if cls < _SCI2:
        e = cls - 5
        if e < 0:  # 0.000ddd: "0." and -e-1 zeros, then the digits
            row[_PREFIX:_PREFIX + 2 + (-e - 1)] = np.frombuffer(b"0.0000"[:2 + (-e - 1)], dtype=np.uint8)
        else:  # ddd.ddd: at least e + 1 digits (zeros past the significant ones), the point after the (e+1)-th
            for j in range(significant + 1, e + 2):
                row[digit(j)] = _ZERO
            if significant > e + 1:
                row[digit(e + 1) + 1] = _DOT
    else:  # d.ddde±XX (the exponent's digits go on top)
        if significant > 1:
            row[digit(1) + 1] = _DOT
        row[_EXP] = _E
    return row


# (2 signs x 22 classes x 16 digit counts, 6 words): row (negative * 22 + class) * 16 + significant digits
_CELLS = np.stack([_cell_row(bool(s), c, d) for s in range(2) for c in range(_CLASSES)
                   for d in range(DIGITS + 1)]).view(np.uint64)


def _scaled_digits(magnitude: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M, e): ``magnitude ≈ M * 10**(e - DIGITS + 1)`` with ``10**(DIGITS-1) <= M < 10**DIGITS``
    (M an integer held as float64, rounded to nearest after one scaling step's float rounding)."""
    exponent = np.floor(np.log10(magnitude)).astype(np.int64)
    for _ in range(2):  # log10 may be one off next to a power of ten; rounding may carry to 10**DIGITS
        shift = DIGITS - 1 - exponent
        up = _TEN[np.clip(shift, 0, _TEN.size - 1)]
        down = _TEN[np.clip(-shift, 0, _TEN.size - 1)]  # divide by an exact power: one rounding only
        mantissa = np.rint(magnitude * up / down)  # an integer below 2**53, as float64
        high = mantissa >= 10.0 ** DIGITS
        low = mantissa < 10.0 ** (DIGITS - 1)
        if not (high.any() or low.any()):
            break
        exponent = exponent + high - low
    return mantissa, exponent


def _digit_groups(integers: np.ndarray) -> np.ndarray:
    """(N, 4) groups of four decimal digits (0..9999, most significant first) of integers below
    10**16 held exactly as float64. floor(v / 10**k) is exact: v is an integer below 2**53, 10**k exact."""
    groups = np.empty((integers.size, 4), dtype=np.intp)
    rest = integers
    for group in range(3):
        scale = 10.0 ** (12 - 4 * group)
        top = np.floor(rest / scale)
        groups[:, group] = top
        rest = rest - top * scale
    groups[:, 3] = rest
    return groups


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
    step = max(1, _BLOCK // n_cols)
    return b"".join(_format_block(values[start:start + step], sep[0], end[0]) for start in range(0, n_rows, step))


def _format_block(values: np.ndarray, sep: int, end: int) -> bytes:
    n_rows, n_cols = values.shape
    flat = values.ravel()
    magnitude = np.abs(flat)
    zero = magnitude == 0.0
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        mantissa, exponent = _scaled_digits(np.where(zero, 1.0, magnitude))
    slow = (exponent > _EXP_LIMIT) | (exponent < -_EXP_LIMIT)
    mantissa[zero | slow] = 0.0
    exponent[zero | slow] = 0
    groups = _digit_groups(mantissa)
    # Significant digits without the trailing zeros (M has 15 digits: its 16-digit string starts with 0).
    g0, g1, g2, g3 = groups.T
    tz = _TRAILING_ZEROS[g3] + (g3 == 0) * (
        _TRAILING_ZEROS[g2] + (g2 == 0) * (_TRAILING_ZEROS[g1] + (g1 == 0) * _TRAILING_ZEROS[g0]))
    significant = np.maximum(DIGITS - tz, 0)  # 0: the value zero
    positional = (exponent >= -5) & (exponent < DIGITS)
    cls = np.where(positional, exponent + 5, np.where(np.abs(exponent) >= 100, _SCI3, _SCI2))
    negative = flat < 0.0  # -0.0 is not < 0: written "0"
    words = _CELLS.take((negative * _CLASSES + cls) * (DIGITS + 1) + significant, axis=0)  # (n, 6)
    # Digits four at a time into words 1-4: a group as written unless no non-zero digit follows it.
    ending = g3 == 0
    words[:, 4] |= _GROUPS.take(g3 + 10000)
    words[:, 3] |= _GROUPS.take(g2 + 10000 * ending)
    ending &= g2 == 0
    words[:, 2] |= _GROUPS.take(g1 + 10000 * ending)
    ending &= g1 == 0
    words[:, 1] |= _LEADING_GROUPS.take(g0 + 10000 * ending)
    buf = words.view(np.uint8)  # (n, _WIDTH)
    sci = np.flatnonzero(~positional)
    if sci.size:
        exp_sci = exponent[sci]
        exp_abs = np.abs(exp_sci)
        buf[sci, _EXP + 1] = np.where(exp_sci < 0, _MINUS, _PLUS)
        buf[sci, _EXP + 2] = np.where(exp_abs >= 100, _ZERO + exp_abs // 100, 0)  # NUL: two-digit exponent
        buf[sci, _EXP + 3] = _ZERO + (exp_abs // 10) % 10
        buf[sci, _EXP + 4] = _ZERO + exp_abs % 10
    grid = buf.reshape(n_rows, n_cols, _WIDTH)
    grid[:, :-1, _SEP] = sep
    grid[:, -1, _SEP] = end
    for index in np.flatnonzero(slow):  # rare: |x| beyond 1e280 or below 1e-280
        text = repr(float(flat[index])).encode("ascii")
        buf[index, :_SEP] = 0
        buf[index, 1:1 + len(text)] = np.frombuffer(text, dtype=np.uint8)
    # The bytes not written are NUL and are squeezed out by bytes.translate: a single pass in C,
    # several times faster than numpy's boolean indexing on such an irregular mask.
    return buf.tobytes().translate(None, b"\0")
