"""The two banded solves of the spline path, in numpy: ``gbsv`` (general band, partial pivoting)
for the B-spline collocation system of :mod:`lbmsk.signal.bspline` and ``gtsv`` (tridiagonal) for
the slopes of :mod:`lbmsk.signal.cubic_spline`.

Each repeats reference LAPACK's algorithm operation for operation: ``dgbsv`` = ``dgbtf2`` (the
unblocked factorisation ``dgbtrf`` runs for kl < 32: pivot by the first largest magnitude, scale by
the reciprocal of the pivot, rank-1 update ``a + l * (-u)``) and ``dgbtrs`` (row interchanges and
rank-1 updates, then the upper band back-substitution with division by the diagonal), ``dgtsv``
(elimination with row interchanges where a sub-diagonal entry exceeds the diagonal). That is what
scipy's ``make_interp_spline`` / ``solve_banded`` call, so on this project's machines the results
are the same floating-point numbers as scipy's (``tests/unit/signal/test_splines.py`` compares
them; a LAPACK built to contract ``a + l * (-u)`` into fused multiply-adds would differ from these
in the last bit, not more: the arithmetic is the same Gaussian elimination).

Why not scipy.linalg: importing it costs about 0.2 s (measured 0.16-0.41 s on top of numpy and
Pinocchio, mostly scipy's array-API layer loading numpy.f2py, numpy.testing and numpy.random),
about 40 % of a whole ``lbmsk id`` run on a short trial, while these loops cost 30-70 us a row (a
73-frame quintic system: under 2 ms). The loops are over rows in Python, so for systems longer than
:data:`SCIPY_MIN_ROWS` rows scipy.linalg.lapack's ``dgbsv``/``dgtsv`` are called instead (imported
there): the choice depends on the size alone, never on what else has been imported.
"""

from __future__ import annotations

import functools

import numpy as np

# Above this many rows the Python loop (measured 30-70 us a row for gbsv with 20 right-hand sides,
# ~20 us for gtsv, on the shared 2-core machine) costs 0.1-0.2 s, about what importing
# scipy.linalg costs once (~0.2 s) before LAPACK runs in microseconds.
SCIPY_MIN_ROWS = {"gbsv": 3000, "gtsv": 5000}


@functools.lru_cache(maxsize=16)
def _band_offsets(kl: int, ku: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets into the Fortran-order flattened band array, relative to the first element of
    column j: the pivot row j at columns j + off (off = 0..kv), the same for the row jp below it
    (add jp), and the (kl, kv) block updated by the rank-1 update (rows j+1.., columns j+1..)."""
    kv = kl + ku
    ldab = 2 * kl + ku + 1
    off = np.arange(kv + 1)
    pivot_row = kv + (ldab - 1) * off
    block = (kv + 1 + np.arange(kl)[:, None]) + (ldab - 1) * off[None, 1:]
    return pivot_row, block


def gbsv(kl: int, ku: int, ab: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, int]:
    """(solution (n, nrhs), info) of the banded system in LAPACK band storage ``ab``
    ((2 kl + ku + 1, n): A[i, j] at ab[kl + ku + i - j, j]; the first kl rows are workspace) for
    ``rhs`` (n, nrhs); the inputs are not modified. info > 0: U[info-1, info-1] is exactly zero."""
    n, nrhs = rhs.shape
    if n > SCIPY_MIN_ROWS["gbsv"]:
        # deferred: importing scipy.linalg costs ~0.2 s, paid only for systems this long
        from scipy.linalg.lapack import dgbsv

        _, _, x, info = dgbsv(kl, ku, np.array(ab, dtype=np.float64, order="F"), np.array(rhs, dtype=np.float64))
        return x, int(info)
    kv = kl + ku
    ldab = 2 * kl + ku + 1
    if ab.shape != (ldab, n):
        raise ValueError(f"band storage must be ({ldab}, {n}), not {ab.shape}")
    work = np.array(ab, dtype=np.float64, order="F")
    work[:kl] = 0.0  # fill-in rows (dgbtf2 zeroes them as the factorisation reaches them)
    flat = work.reshape(-1, order="F")  # a view: element [r, c] at r + ldab * c
    pivot_row, block = _band_offsets(kl, ku)
    ipiv = np.empty(n, dtype=np.intp)
    info = 0
    ju = 0
    for j in range(n):  # dgbtf2
        base = ldab * j
        km = min(kl, n - 1 - j)
        jp = int(np.argmax(np.abs(flat[base + kv:base + kv + km + 1])))  # idamax: the first largest
        ipiv[j] = j + jp
        pivot = flat[base + kv + jp]
        if pivot == 0.0:
            if info == 0:
                info = j + 1
            continue
        ju = max(ju, min(j + ku + jp, n - 1))
        width = ju - j
        if jp != 0:
            upper = base + pivot_row[:width + 1]
            lower = upper + jp
            flat[upper], flat[lower] = flat[lower], flat[upper].copy()
        if km > 0:
            column = flat[base + kv + 1:base + kv + 1 + km]
            column *= 1.0 / flat[base + kv]
            if width > 0:
                u = flat[base + pivot_row[1:width + 1]]
                index = base + block[:km, :width]
                flat[index] = flat[index] + column[:, None] * (-u)[None, :]
    x = np.array(rhs, dtype=np.float64)
    if info:
        return x, info
    for j in range(n - 1):  # dgbtrs: L^-1 P b
        lm = min(kl, n - 1 - j)
        p = ipiv[j]
        if p != j:
            x[[j, p]] = x[[p, j]]
        x[j + 1:j + 1 + lm] += work[kv + 1:kv + 1 + lm, j][:, None] * (-x[j])[None, :]
    for j in range(n - 1, -1, -1):  # dtbsv: U^-1
        x[j] = x[j] / work[kv, j]
        lo = max(0, j - kv)
        if lo < j:
            x[lo:j] += work[kv - (j - lo):kv, j][:, None] * (-x[j])[None, :]
    return x, 0


def gtsv(dl: np.ndarray, d: np.ndarray, du: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, int]:
    """(solution (n, nrhs), info) of the tridiagonal system with sub-, main and super-diagonals
    ``dl`` (n-1), ``d`` (n), ``du`` (n-1) for ``rhs`` (n, nrhs); the inputs are not modified."""
    n, nrhs = rhs.shape
    if n > SCIPY_MIN_ROWS["gtsv"]:
        from scipy.linalg.lapack import dgtsv  # deferred, as in gbsv

        _, _, _, x, info = dgtsv(np.array(dl, dtype=np.float64), np.array(d, dtype=np.float64),
                                 np.array(du, dtype=np.float64), np.array(rhs, dtype=np.float64))
        return x, int(info)
    dl, d, du = (np.asarray(v, dtype=np.float64).tolist() for v in (dl, d, du))  # Python floats: IEEE doubles
    b = np.array(rhs, dtype=np.float64)
    for i in range(n - 1):  # dgtsv's elimination (its NRHS > 1 branch; the same arithmetic for one)
        if abs(d[i]) >= abs(dl[i]):
            if d[i] == 0.0:
                return b, i + 1
            fact = dl[i] / d[i]
            d[i + 1] = d[i + 1] - fact * du[i]
            b[i + 1] = b[i + 1] - fact * b[i]
            dl[i] = 0.0
        else:  # interchange rows i and i+1
            fact = d[i] / dl[i]
            d[i] = dl[i]
            temp = d[i + 1]
            d[i + 1] = du[i] - fact * temp
            if i < n - 2:
                dl[i] = du[i + 1]
                du[i + 1] = -fact * dl[i]
            du[i] = temp
            row = b[i].copy()
            b[i] = b[i + 1]
            b[i + 1] = row - fact * b[i + 1]
    if d[n - 1] == 0.0:
        return b, n
    b[n - 1] = b[n - 1] / d[n - 1]
    if n > 1:
        b[n - 2] = (b[n - 2] - du[n - 2] * b[n - 1]) / d[n - 2]
    for i in range(n - 3, -1, -1):
        b[i] = (b[i] - du[i] * b[i + 1] - dl[i] * b[i + 2]) / d[i]
    return b, 0
