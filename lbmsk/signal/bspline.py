"""Derivatives of the interpolating not-a-knot B-spline at its own samples, without importing
scipy.interpolate (about 0.5-1 s of start-up on the ``id``/``so`` path).

The arithmetic is scipy 1.17's ``make_interp_spline(x, y, k, axis=0)`` followed by
``spline.derivative(nu)(x)``, operation for operation: the not-a-knot knot vector, the collocation
matrix from the same Cox-de Boor recursion (``_deBoor_D``) in LAPACK band storage, the banded solve
of LAPACK ``dgbsv`` (the routine scipy calls; repeated in numpy by :mod:`lbmsk.signal.banded`), the
coefficient differences of ``splder`` and the same accumulation order in the evaluation, so the
results are the same floating-point numbers (tests/unit/signal/test_splines_and_filter.py compares
them with scipy's to the last bit). Derived from SciPy (BSD
3-clause licence, Copyright (c) 2001-2002 Enthought, Inc. and 2003-2024 SciPy Developers).
"""

from __future__ import annotations

import numpy as np

from lbmsk.signal.banded import gbsv


def not_a_knot_knots(x: np.ndarray, k: int) -> np.ndarray:
    """scipy's ``_not_a_knot(x, k)``: the knot vector of not-a-knot interpolation."""
    if k % 2 == 1:
        k2 = (k + 1) // 2
        t = x.copy()
    else:
        k2 = k // 2
        t = (x[1:] + x[:-1]) / 2
    t = t[k2:-k2]
    return np.r_[(x[0],) * (k + 1), t, (x[-1],) * (k + 1)]


def find_intervals(t: np.ndarray, k: int, x: np.ndarray) -> np.ndarray:
    """For each x (inside [t[k], t[n]]), the l in [k, n-1] with t[l] <= x < t[l+1] (the last
    interval for x = t[n]); scipy's ``_find_interval``."""
    n = t.size - k - 1
    return np.clip(np.searchsorted(t, x, side="right") - 1, k, n - 1)


def basis_values(t: np.ndarray, x: np.ndarray, k: int, ell: np.ndarray, m: int) -> np.ndarray:
    """(len(x), k+1): the m-th derivatives of the k+1 B-splines that are non-zero at each x on its
    interval ``ell``, by scipy's ``_deBoor_D`` recursion, vectorised over the points."""
    h = np.zeros((k + 1, x.size))
    h[0] = 1.0
    for j in range(1, k - m + 1):
        hh = h[:j].copy()
        h[0] = 0.0
        for n in range(1, j + 1):
            xb, xa = t[ell + n], t[ell + n - j]
            same = xb == xa
            with np.errstate(divide="ignore", invalid="ignore"):
                w = hh[n - 1] / (xb - xa)
                h[n - 1] = np.where(same, h[n - 1], h[n - 1] + w * (xb - x))
                h[n] = np.where(same, 0.0, w * (x - xa))
    for j in range(k - m + 1, k + 1):
        hh = h[:j].copy()
        h[0] = 0.0
        for n in range(1, j + 1):
            xb, xa = t[ell + n], t[ell + n - j]
            same = xb == xa
            with np.errstate(divide="ignore", invalid="ignore"):
                w = j * hh[n - 1] / (xb - xa)
                h[n - 1] = np.where(same, h[n - 1], h[n - 1] - w)
                h[n] = np.where(same, h[n], w)
            if np.any(same):
                h[m] = np.where(same, 0.0, h[m])
    return h.T


def _gbsv(kl: int, ku: int, ab: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    c, info = gbsv(kl, ku, ab, rhs)
    if info != 0:
        raise np.linalg.LinAlgError(f"collocation matrix is singular (dgbsv info {info})")
    return c


def interpolating_coefficients(x: np.ndarray, y: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(knots, coefficients (n, channels)) of the degree-k not-a-knot spline through (x, y)."""
    t = not_a_knot_knots(x, k)
    nt = t.size - k - 1
    kl = ku = k
    ell = find_intervals(t, k, x)
    values = basis_values(t, x, k, ell, 0)
    ab = np.zeros((2 * kl + ku + 1, nt), dtype=np.float64, order="F")
    rows = np.arange(x.size)
    for a in range(k + 1):
        column = ell - k + a
        ab[kl + ku + rows - column, column] = values[:, a]
    c = _gbsv(kl, ku, ab, y.reshape(x.size, -1))
    return t, np.ascontiguousarray(c)


def derivative_at(t: np.ndarray, c: np.ndarray, k: int, nu: int, x: np.ndarray) -> np.ndarray:
    """The nu-th derivative of the spline (t, c, k) at x, as scipy's ``derivative(nu)(x)``."""
    return derivatives_at(t, c, k, (nu,), x)[0]


def derivatives_at(t: np.ndarray, c: np.ndarray, k: int, orders: tuple[int, ...], x: np.ndarray) -> list[np.ndarray]:
    """The derivatives of the given orders (ascending) of the spline (t, c, k) at x, each as scipy's
    ``derivative(nu)(x)``; the coefficient differences (``splder``) of one order are reused for the next."""
    c = np.concatenate([c, np.zeros((t.size - c.shape[0],) + c.shape[1:])]) if t.size > c.shape[0] else c.copy()
    done, out = 0, []
    for nu in orders:
        for _ in range(nu - done):  # splder
            dt = (t[k + 1:-1] - t[1:-k - 1])[:, None]
            m = c.shape[0] - 2 - k
            difference = np.zeros((m + k,) + c.shape[1:])  # (c[1:] - c[:-1]) * k / dt, then k zero rows
            np.subtract(c[1:-1 - k], c[:-2 - k], out=difference[:m])
            difference[:m] *= k
            difference[:m] /= dt
            c = difference
            t = t[1:-1]
            k -= 1
        done = nu
        out.append(_evaluate(t, c, k, x))
    return out


def _evaluate(t: np.ndarray, c: np.ndarray, k: int, x: np.ndarray) -> np.ndarray:
    ell = find_intervals(t, k, x)
    basis = basis_values(t, x, k, ell, 0).T  # (k+1, len(x)), each row contiguous
    # scipy's accumulation order (0 + term_0 + term_1 + ...), into two preallocated buffers: fresh
    # (n, channels) temporaries per term cost more in page faults than the arithmetic.
    # The rows c[ell + a - k] are consecutive between the few points where ell does not step by one
    # (the ends): read them as slices there, not gathered.
    bounds = [0, *(np.flatnonzero(np.diff(ell) != 1) + 1).tolist(), x.size]
    runs = [(r0, r1, int(ell[r0]) - k) for r0, r1 in zip(bounds[:-1], bounds[1:])]
    out = np.zeros((x.size, c.shape[1]))
    term = np.empty_like(out)
    for a in range(k + 1):
        for r0, r1, first in runs:
            np.multiply(c[first + a:first + a + r1 - r0], basis[a][r0:r1, None], out=term[r0:r1])
        out += term
    return out
