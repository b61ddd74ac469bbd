"""Time normalisation to % gait cycle and averaging: mean and standard deviation across cycles
(of one trial) and across trials (of a batch).

A cycle [t0, t1] (s) is resampled at ``n_points`` equally spaced percentages 0..100 by linear
interpolation; the SD is the sample standard deviation (ddof = 1; 0 for a single curve).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from lbmsk import _validate
from lbmsk.errors import ArgumentError

N_POINTS = 101  # 0, 1, ..., 100 % of the cycle


@dataclasses.dataclass(frozen=True)
class CycleAverage:
    """Mean and SD over ``n`` curves at ``percent`` (0..100); arrays (n_points, k) for k signals."""

    percent: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    n: int


def percent_axis(n_points: int = N_POINTS) -> np.ndarray:
    return np.linspace(0.0, 100.0, n_points)


def covers(time: np.ndarray, t0: float, t1: float) -> bool:
    """True if samples at ``time`` (s) span [t0, t1] (to half a sample: files print times rounded)."""
    slack = 0.5 * float(np.min(np.diff(time))) if time.size > 1 else 0.0
    return time[0] - slack <= t0 and t1 <= time[-1] + slack


def normalise_cycle(time: np.ndarray, values: np.ndarray, t0: float, t1: float, n_points: int = N_POINTS) -> np.ndarray:
    """``values`` ((n,) or (n, k) at ``time``, s) resampled over the cycle [t0, t1] at ``n_points``
    percentages: shape (n_points,) or (n_points, k). The samples must cover the cycle."""
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.shape[0] != time.size:
        raise ArgumentError("values", f"has {values.shape[0]} rows for {time.size} times")
    if not t1 > t0:
        raise ArgumentError("t1", f"the cycle must end after it starts (t0 = {t0}, t1 = {t1})")
    if not covers(time, t0, t1):
        raise ArgumentError("time", f"samples {time[0]:g} to {time[-1]:g} s do not cover the cycle {t0:g} to {t1:g} s")
    at = t0 + percent_axis(n_points) / 100.0 * (t1 - t0)
    if values.ndim == 1:
        return np.interp(at, time, values)
    return np.stack([np.interp(at, time, values[:, j]) for j in range(values.shape[1])], axis=1)


def mean_sd(curves: Sequence[np.ndarray]) -> CycleAverage:
    """Mean and sample SD (ddof = 1; zeros for one curve) of equally shaped curves (n_points[, k])."""
    if not curves:
        raise ArgumentError("curves", "no curve to average")
    stack = np.stack([np.asarray(c, dtype=float) for c in curves])
    sd = stack.std(axis=0, ddof=1) if len(curves) > 1 else np.zeros(stack.shape[1:])
    return CycleAverage(percent_axis(stack.shape[1]), stack.mean(axis=0), sd, len(curves))


def average_cycles(time: np.ndarray, values: np.ndarray, cycles: Sequence[tuple[float, float]],
                   n_points: int = N_POINTS) -> CycleAverage | None:
    """Mean and SD across the cycles (t0, t1) that the samples cover; None if none is covered."""
    _validate.integer(n_points, "n_points", 2)
    time = _validate.finite_array(time, "time", ndim=1, unit="s")
    inside = [(t0, t1) for t0, t1 in cycles if covers(time, t0, t1)]
    if not inside:
        return None
    return mean_sd([normalise_cycle(time, values, t0, t1, n_points) for t0, t1 in inside])


__all__ = ["CycleAverage", "N_POINTS", "average_cycles", "covers", "mean_sd", "normalise_cycle", "percent_axis"]
