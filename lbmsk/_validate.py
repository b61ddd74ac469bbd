"""Checks of the numeric arguments of lbmsk's public functions, shared so that every function
refuses the same bad values with the same words as the command line: an
:class:`~lbmsk.errors.ArgumentError` naming the argument and the value (one line).

Each check returns the value converted (``float``, ``int`` or a float array) so that a caller can
write ``order = filter_order(order)``. Bounds that are not a matter of taste are named here:
``MAX_FILTER_ORDER`` (beyond it the zero-lag Butterworth's padding no longer hides its transient:
a 0.3 Hz sine low-passed at 1 Hz, 1 kHz, comes back 3 % off at order 8 and 150 % at order 32, and
order 400 moved the walk's coordinates by 5748 rad) and ``MAX_WEIGHT`` (a cost weight beyond it
makes the optimisers' Hessians so ill-conditioned that they report nonsense, and 1e300 overflows
to inf when squared).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from lbmsk.errors import ArgumentError

MAX_FILTER_ORDER = 8
MAX_WEIGHT = 1e6


def _described(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else repr(value)


def real(value: Any, argument: str, *, unit: str = "", low: float | None = None, high: float | None = None,
         low_open: bool = False, high_open: bool = False, what: str = "") -> float:
    """``value`` as a finite float within the bounds (``low_open``: strictly above ``low``), or an
    ArgumentError naming ``argument``, the bounds (``unit`` after each) and the value."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or np.ndim(value):
        raise ArgumentError(argument, f"must be {what or 'a number'}{f' ({unit})' if unit else ''}, got {value!r}")
    number = float(value)
    suffix = f" {unit}" if unit else ""
    bounds = []
    if low is not None:
        bounds.append(f"{'>' if low_open else '>='} {low:g}{suffix}")
    if high is not None:
        bounds.append(f"{'<' if high_open else '<='} {high:g}{suffix}")
    wanted = what or ("a finite number" + (f" {' and '.join(bounds)}" if bounds else ""))
    if not math.isfinite(number):
        raise ArgumentError(argument, f"must be {wanted}, got {number:g}")
    if low is not None and (number <= low if low_open else number < low):
        raise ArgumentError(argument, f"must be {wanted}, got {number:g}{suffix}")
    if high is not None and (number >= high if high_open else number > high):
        raise ArgumentError(argument, f"must be {wanted}, got {number:g}{suffix}")
    return number


def positive(value: Any, argument: str, unit: str = "", high: float | None = None) -> float:
    """A finite number > 0 (durations, periods, rates, tolerances), at most ``high``."""
    return real(value, argument, unit=unit, low=0.0, low_open=True, high=high)


def non_negative(value: Any, argument: str, unit: str = "", high: float | None = None) -> float:
    """A finite number >= 0, at most ``high``."""
    return real(value, argument, unit=unit, low=0.0, high=high)


def integer(value: Any, argument: str, low: int | None = None, high: int | None = None) -> int:
    """An int (a float with an integral value is refused too: 2.5 frames or 1e3 nodes are typos)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ArgumentError(argument, f"must be an integer, got {_described(value)}")
    number = int(value)
    if (low is not None and number < low) or (high is not None and number > high):
        span = (f"from {low} to {high}" if low is not None and high is not None
                else f">= {low}" if low is not None else f"<= {high}")
        raise ArgumentError(argument, f"must be an integer {span}, got {number}")
    return number


def filter_order(value: Any, argument: str = "filter_order") -> int:
    """A Butterworth order from 1 to :data:`MAX_FILTER_ORDER`."""
    return integer(value, argument, 1, MAX_FILTER_ORDER)


def weight(value: Any, argument: str, *, zero: bool = True) -> float:
    """A cost weight: finite, >= 0 (> 0 when ``zero`` is False) and at most :data:`MAX_WEIGHT`."""
    return real(value, argument, low=0.0, low_open=not zero, high=MAX_WEIGHT)


def weights(values: Any, argument: str, names: Sequence[str] | None = None, *, zero: bool = True) -> np.ndarray:
    """An array of cost weights (each as :func:`weight`); the first bad one named by ``names``."""
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(argument, f"must be numbers, got {type(values).__name__}") from None
    with np.errstate(invalid="ignore"):
        good = np.isfinite(array) & ((array >= 0.0) if zero else (array > 0.0)) & (array <= MAX_WEIGHT)
    if not array.ndim:  # argwhere finds nothing in a 0-d array
        if not good:
            raise ArgumentError(argument, f"must be a weight, finite, {'>=' if zero else '>'} 0 and at most {MAX_WEIGHT:g}, got {float(array):g}")
        return array
    bad = np.argwhere(~good)
    if bad.size:
        index = tuple(int(i) for i in bad[0])
        where = names[index[-1]] if names is not None and array.ndim and index[-1] < len(names) else ", ".join(map(str, index))
        raise ArgumentError(argument, f"{array[index]:g} for {where or 'the value'} (weights must be finite, "
                            f"{'>=' if zero else '>'} 0 and at most {MAX_WEIGHT:g})")
    return array


def finite_array(values: Any, argument: str, *, ndim: int | None = None, columns: int | None = None,
                 min_rows: int = 0, unit: str = "") -> np.ndarray:
    """A float array of ``ndim`` dimensions (``columns`` along axis 1, at least ``min_rows`` along
    axis 0), every entry finite; the first non-finite one named by its row and column."""
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(argument, f"must be an array of numbers{f' ({unit})' if unit else ''}, "
                            f"got {type(values).__name__}") from None
    if ndim is not None and array.ndim != ndim:
        raise ArgumentError(argument, f"must have {ndim} dimension{'s' * (ndim != 1)}, got shape {array.shape}")
    if columns is not None and (array.ndim < 2 or array.shape[1] != columns):
        raise ArgumentError(argument, f"must have {columns} columns, got shape {array.shape}")
    if array.shape[:1] and array.shape[0] < min_rows or (not array.shape and min_rows):
        raise ArgumentError(argument, f"needs at least {min_rows} rows (frames), got {array.shape[0] if array.shape else 0}")
    bad = np.argwhere(~np.isfinite(np.atleast_1d(array)))
    if bad.size:
        index = tuple(int(i) for i in bad[0])[:array.ndim]
        where = ", ".join(f"{'row' if i == 0 else 'column'} {k}" for i, k in enumerate(index))
        raise ArgumentError(argument, f"{array[index]:g} at {where or 'the value'} (values must be finite)")
    return array


def time_range(value: Any, argument: str = "time_range") -> tuple[float | None, float | None]:
    """(t0, t1) in s, either end None for open; finite ends with t1 >= t0."""
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ArgumentError(argument, f"must be (t0, t1) in s (None for an open end), got {value!r}") from None
    lo = None if lo is None else real(lo, f"{argument} t0", unit="s")
    hi = None if hi is None else real(hi, f"{argument} t1", unit="s")
    if lo is not None and hi is not None and hi < lo:
        raise ArgumentError(argument, f"ends at {hi:g} s, before its start {lo:g} s")
    return lo, hi
