"""Values of the not-a-knot cubic interpolating spline at new times, without importing
scipy.interpolate: scipy 1.17's ``CubicSpline(x, y, axis=0)(x_new)`` for n >= 4 samples, operation
for operation (the tridiagonal slope system solved by LAPACK ``dgtsv``'s elimination as in
``solve_banded``, in numpy by :mod:`lbmsk.signal.banded`; the Hermite coefficients of
``CubicHermiteSpline``, ``PPoly``'s interval search and polynomial evaluation), so the results are
the same floating-point numbers (tests/unit/signal/test_splines_and_filter.py).
Derived from SciPy (BSD 3-clause licence, Copyright (c) 2001-2002 Enthought, Inc. and 2003-2024
SciPy Developers).
"""

from __future__ import annotations

import numpy as np

from lbmsk.signal.banded import gtsv


def cubic_spline_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(n, channels) first derivatives at the samples of the not-a-knot cubic spline through
    (x (n,), y (n, channels)), n >= 4."""
    n = x.size
    dx = np.diff(x)
    dxr = dx.reshape(dx.shape[0], 1)
    slope = np.diff(y, axis=0) / dxr
    A = np.zeros((3, n))
    b = np.empty((n,) + y.shape[1:], dtype=y.dtype)
    A[1, 1:-1] = 2 * (dx[:-1] + dx[1:])
    A[0, 2:] = dx[:-1]
    A[-1, :-2] = dx[1:]
    b[1:-1] = 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    A[1, 0] = dx[1]
    A[0, 1] = x[2] - x[0]
    d = x[2] - x[0]
    b[0] = ((dxr[0] + 2 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
    A[1, -1] = dx[-2]
    A[-1, -2] = x[-1] - x[-3]
    d = x[-1] - x[-3]
    b[-1] = (dxr[-1] ** 2 * slope[-2] + (2 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
    s, info = gtsv(A[2, :-1], A[1, :], A[0, 1:], b.reshape(n, -1))
    if info != 0:
        raise np.linalg.LinAlgError(f"singular spline system (dgtsv info {info})")
    return s.reshape(b.shape)


def cubic_spline_values(x: np.ndarray, y: np.ndarray, x_new: np.ndarray) -> np.ndarray:
    """(len(x_new), channels): the spline through (x (n,), y (n, channels)), n >= 4, at x_new
    (extrapolated by the end polynomials outside [x[0], x[-1]], as scipy does)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    dydx = cubic_spline_slopes(x, y)
    dxr = np.diff(x).reshape(-1, 1)
    slope = np.diff(y, axis=0) / dxr
    t = (dydx[:-1] + dydx[1:] - 2 * slope) / dxr
    c = np.stack((t / dxr, (slope - dydx[:-1]) / dxr - t, dydx[:-1], y[:-1]))
    x_new = np.asarray(x_new, dtype=float)
    interval = np.clip(np.searchsorted(x, x_new, side="right") - 1, 0, x.size - 2)
    s = (x_new - x[interval])[:, None]
    res = np.zeros((x_new.size, y.shape[1]))
    z = np.ones_like(s)
    for kp in range(4):
        res = res + c[3 - kp, interval] * z
        if kp < 3:
            z = z * s
    return res
