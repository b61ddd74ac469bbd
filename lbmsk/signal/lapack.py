"""The two banded LAPACK solvers the start-up path needs (``dgbsv``, ``dgtsv``), called in the
LAPACK library that scipy is linked against, without importing scipy (whose import costs 0.3-1 s
before any work). scipy's wheels bundle OpenBLAS as ``scipy.libs/libscipy_openblas*`` (Linux,
Windows) or ``scipy/.dylibs`` (macOS), with the routines exported as ``scipy_dgbsv_``; the library
is located from ``importlib.util.find_spec("scipy")`` (which does not import scipy) and loaded with
ctypes. Where it cannot be located unambiguously (another scipy build), scipy.linalg's own
wrappers are used: the same routines, so the same numbers, only a slower start.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import importlib.util
import os

import numpy as np


@functools.lru_cache(maxsize=1)
def _scipy_lapack() -> ctypes.CDLL | None:
    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.submodule_search_locations:
        return None
    package = list(spec.submodule_search_locations)[0]
    site = os.path.dirname(package)
    found = {*glob.glob(os.path.join(site, "scipy.libs", "libscipy_openblas*")),
             *glob.glob(os.path.join(package, ".dylibs", "libscipy_openblas*"))}
    found = sorted(p for p in found if "64_" not in os.path.basename(p))  # the LP64 (int32) build scipy uses
    if len(found) != 1:
        return None
    try:
        lib = ctypes.CDLL(found[0])
        lib.scipy_dgbsv_, lib.scipy_dgtsv_  # noqa: B018 - both must exist
    except (OSError, AttributeError):
        return None
    return lib


def _int(value: int) -> ctypes.c_int:
    return ctypes.c_int(value)


def _ptr(array: np.ndarray) -> ctypes.c_void_p:
    return array.ctypes.data_as(ctypes.c_void_p)


def gbsv(kl: int, ku: int, ab: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, int]:
    """(solution (n, nrhs), info) of the banded system in LAPACK band storage ``ab``
    ((2 kl + ku + 1, n), Fortran order, overwritten) for ``rhs`` (n, nrhs)."""
    lib = _scipy_lapack()
    if lib is None:  # a scipy without bundled OpenBLAS (tested by monkeypatching)
        from scipy.linalg.lapack import get_lapack_funcs

        routine, = get_lapack_funcs(("gbsv",), (ab, rhs))
        _, _, x, info = routine(kl, ku, ab, rhs, overwrite_ab=True, overwrite_b=True)
        return x, int(info)
    n, nrhs = rhs.shape
    assert ab.dtype == np.float64 and ab.flags.f_contiguous and ab.shape == (2 * kl + ku + 1, n)
    x = np.array(rhs, dtype=np.float64, order="F")
    ipiv = np.zeros(n, dtype=np.int32)
    info = _int(0)
    args = [_int(n), _int(kl), _int(ku), _int(nrhs), _int(ab.shape[0]), _int(max(n, 1))]
    lib.scipy_dgbsv_(*(ctypes.byref(a) for a in args[:4]), _ptr(ab), ctypes.byref(args[4]), _ptr(ipiv),
                     _ptr(x), ctypes.byref(args[5]), ctypes.byref(info))
    return x, info.value


def gtsv(dl: np.ndarray, d: np.ndarray, du: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, int]:
    """(solution (n, nrhs), info) of the tridiagonal system with sub-, main and super-diagonals
    ``dl`` (n-1), ``d`` (n), ``du`` (n-1) for ``rhs`` (n, nrhs); the inputs are not modified."""
    lib = _scipy_lapack()
    if lib is None:  # as in gbsv
        from scipy.linalg.lapack import get_lapack_funcs

        routine, = get_lapack_funcs(("gtsv",), (d, rhs))
        _, _, _, x, info = routine(dl, d, du, rhs)
        return x, int(info)
    n, nrhs = rhs.shape
    dl, d, du = (np.array(v, dtype=np.float64) for v in (dl, d, du))
    x = np.array(rhs, dtype=np.float64, order="F")
    info = _int(0)
    args = [_int(n), _int(nrhs), _int(max(n, 1))]
    lib.scipy_dgtsv_(ctypes.byref(args[0]), ctypes.byref(args[1]), _ptr(dl), _ptr(d), _ptr(du), _ptr(x),
                     ctypes.byref(args[2]), ctypes.byref(info))
    return x, info.value
