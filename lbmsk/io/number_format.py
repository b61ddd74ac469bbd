"""Vectorised decimal formatting of float tables: 15 significant digits, ``%g``-like, in bulk.

Python's shortest round-trip ``repr`` costs about 1 µs per number, which made writing half of a
file-in-file-out inverse dynamics run. Here the digits of a whole (n, m) table are computed with
exact float arithmetic on integers below 2**53, turned into ASCII through a table of four-digit
groups and squeezed into one byte string, several times faster.

Precision: :data:`DIGITS` = 15 significant digits (C's ``DBL_DIG``), rounded to nearest, trailing
zeros dropped; positional for decimal exponents -5 <= e < 15, else ``d.ddde±XX``. Every float
reads back within 1e-14 relative of what was written (half a unit of the 15th digit, 5e-15, plus
one float rounding when scaling; tests/test_tables.py checks it), and 15 digits is the most that every decimal survives decimal -> binary -> decimal, so a
table read and written again keeps its text. ``-0.0`` is written ``0``. Values whose exponent is
outside [-280, 280] (where the scaling below could over- or underflow) are formatted by Python
one by one, in its shortest exact form (15 digits could round the largest floats to infinity).
"""

from __future__ import annotations

import numpy as np

DIGITS = 15  # significant digits written (DBL_DIG)
_EXP_LIMIT = 280  # beyond this decimal exponent the scale factors 10**s leave _TEN: slow path
_TEN = 10.0 ** np.arange(301)  # powers of ten for scaling (exact up to 10**22)
_BLOCK = 65536  # cells formatted at a time (bounded memory for long tables)
# ASCII of 0000..9999: four digits per gather
_GROUPS = np.frombuffer("".join(f"{i:04d}" for i in range(10000)).encode("ascii"), dtype=np.uint32)
_ZERO, _DOT, _MINUS, _PLUS, _E = 48, 46, 45, 43, 101
# Cell layout: [sign][16 integer digits][.][4 zeros][15 fraction digits][e ± h t u][separator]
_INT, _POINT, _LEAD, _FRAC, _EXP, _SEP = 1, 17, 18, 22, 37, 42
_WIDTH = 43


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


def _ascii16(integers: np.ndarray) -> np.ndarray:
    """(N, 16) ASCII digits of integers below 10**16 held exactly as float64 (leading zeros kept).
    floor(v / 10**k) is exact here: v is an integer below 2**53 and 10**k exact."""
    out = np.empty((integers.size, 4), dtype=np.uint32)  # four ASCII bytes per element
    rest = integers
    for group in range(4):
        scale = 10.0 ** (12 - 4 * group)
        top = np.floor(rest / scale)
        out[:, group] = _GROUPS.take(top.astype(np.intp))
        rest = rest - top * scale
    return out.view(np.uint8)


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
    n = flat.size
    magnitude = np.abs(flat)
    zero = magnitude == 0.0
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        mantissa, exponent = _scaled_digits(np.where(zero, 1.0, magnitude))
    slow = (exponent > _EXP_LIMIT) | (exponent < -_EXP_LIMIT)
    mantissa[zero | slow] = 0.0
    exponent[zero | slow] = 0
    positional = (exponent >= -5) & (exponent < DIGITS)
    small = positional & (exponent < 0)  # 0.000ddd
    point = np.where(positional & ~small, exponent, 0)  # digits before the point: point + 1
    # Integer part and fraction digits (as a 15-digit integer, left-aligned), both exact.
    unit = _TEN[DIGITS - 1 - point]
    integer = np.where(small, 0.0, np.floor(mantissa / unit))
    fraction = np.where(small, mantissa, (mantissa - integer * unit) * _TEN[point + 1])
    buf = np.zeros((n, _WIDTH), dtype=np.uint8)
    buf[:, _INT:_POINT] = _ascii16(integer)
    frac = _ascii16(fraction)[:, 1:]
    buf[:, _FRAC:_EXP] = frac
    # Visible bytes: integer digits (point + 1 of them), fraction digits up to the last non-zero.
    columns16 = np.arange(16)
    keep = np.zeros((n, _WIDTH), dtype=bool)
    keep[:, _INT:_POINT] = columns16[None, :] >= (15 - point)[:, None]
    nonzero = frac != _ZERO
    last = np.where(nonzero.any(axis=1), DIGITS - np.argmax(nonzero[:, ::-1], axis=1), 0)
    keep[:, _FRAC:_EXP] = columns16[None, :DIGITS] < last[:, None]
    keep[:, _POINT] = last > 0
    buf[:, _POINT] = _DOT
    negative = flat < 0.0  # -0.0 is not < 0: written "0"
    buf[:, 0] = _MINUS
    keep[:, 0] = negative
    lead = np.flatnonzero(small)  # zeros after the point: -e-1 of them (few cells: by index)
    if lead.size:
        buf[lead, _LEAD:_FRAC] = _ZERO
        keep[lead, _LEAD:_FRAC] = np.arange(4)[None, :] < (-exponent[lead] - 1)[:, None]
    sci = np.flatnonzero(~positional)
    if sci.size:
        exp_sci = exponent[sci]
        exp_abs = np.abs(exp_sci)
        buf[sci, _EXP] = _E
        buf[sci, _EXP + 1] = np.where(exp_sci < 0, _MINUS, _PLUS)
        buf[sci, _EXP + 2] = _ZERO + exp_abs // 100
        buf[sci, _EXP + 3] = _ZERO + (exp_abs // 10) % 10
        buf[sci, _EXP + 4] = _ZERO + exp_abs % 10
        keep[sci, _EXP:_EXP + 5] = True
        keep[sci, _EXP + 2] = exp_abs >= 100
    grid = buf.reshape(n_rows, n_cols, _WIDTH)
    grid[:, :-1, _SEP] = sep
    grid[:, -1, _SEP] = end
    keep[:, _SEP] = True
    for index in np.flatnonzero(slow):  # rare: |x| beyond 1e280 or below 1e-280
        text = repr(float(flat[index])).encode("ascii")
        keep[index, :_SEP] = False
        keep[index, 1:1 + len(text)] = True
        buf[index, 1:1 + len(text)] = np.frombuffer(text, dtype=np.uint8)
    return buf[keep].tobytes()
