"""Digital Butterworth low-pass design and zero-phase second-order-section filtering, without
importing scipy.signal (about 1 s of start-up on the ``id``/``so`` path, for a few hundred flops).

The arithmetic follows scipy 1.17's ``butter(N, Wn, output="sos")`` (``buttap``, ``lp2lp_zpk``,
``bilinear_zpk``, ``zpk2sos`` with "nearest" pairing) and ``sosfiltfilt(..., padtype=None)``
(``sosfilt_zi``, ``lfilter_zi`` and the direct-form II transposed section loop of ``_sosfilt``)
operation for operation, in the same order, so that the results are the same floating-point numbers
(tests/unit/signal/test_scipy_replicas.py compares them with scipy's to the last bit on random signals, orders and
cutoffs). Derived from SciPy (BSD 3-clause licence, Copyright (c) 2001-2002 Enthought, Inc. and
2003-2024 SciPy Developers).
"""

from __future__ import annotations

import functools
import glob
import importlib.util
import os
import sys

import numpy as np


def butter_lowpass_sos(order: int, wn: float) -> np.ndarray:
    """Second-order sections (n_sections, 6) of a digital Butterworth low-pass of ``order`` with
    cutoff ``wn`` as a fraction of the Nyquist frequency (0 < wn < 1); scipy's
    ``butter(order, wn, btype="low", output="sos")``."""
    if not 0.0 < float(wn) < 1.0:
        raise ValueError("Digital filter critical frequencies must be 0 < Wn < 1")
    if int(order) != order or order < 1:
        raise ValueError("Filter order must be a positive integer")
    return _designed(int(order), float(wn)).copy()


@functools.lru_cache(maxsize=64)
def _designed(order: int, wn: float) -> np.ndarray:
    """The design itself, once per (order, cutoff): ~2 ms that inverse dynamics would otherwise
    repeat for the coordinates and for every external force of a trial."""
    wn = np.asarray(wn, dtype=np.float64)
    # buttap: analog prototype poles on the unit circle
    m = np.arange(-order + 1, order, 2, dtype=np.float64)
    p = -np.exp(1j * np.pi * m / (2 * order))
    z = np.asarray([], dtype=np.float64)
    k = 1.0
    # pre-warp (fs = 2) and lp2lp_zpk
    fs = 2.0
    warped = 2 * fs * np.tan(np.pi * wn / fs)
    wo = float(warped)
    degree = p.shape[0] - z.shape[0]
    z, p, k = wo * z, wo * p, k * wo**degree
    # bilinear_zpk
    fs2 = 2.0 * fs
    z_z = (fs2 + z) / (fs2 - z)
    p_z = (fs2 + p) / (fs2 - p)
    z_z = np.concatenate((z_z, -np.ones(degree)))
    k_z = k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))
    return _zpk2sos_nearest(z_z, p_z, k_z)


def _poly(seq_of_zeros) -> np.ndarray:
    seq_of_zeros = np.atleast_1d(np.asarray(seq_of_zeros))
    if seq_of_zeros.shape[0] == 0:
        return np.asarray(1.0, dtype=np.real(seq_of_zeros).dtype)
    a = np.ones((1,), dtype=seq_of_zeros.dtype)
    one = np.ones_like(seq_of_zeros[0])
    for zero in seq_of_zeros:
        a = np.convolve(a, np.stack((one, -zero)), mode="full")
    if np.iscomplexobj(a):
        roots = np.asarray(seq_of_zeros, dtype=np.complex128)
        if np.all(np.sort(np.imag(roots)) == np.sort(np.imag(np.conj(roots)))):
            a = np.array(np.real(a), copy=True)
    return a


def _single_zpksos(z, p, k) -> np.ndarray:
    z, p = np.atleast_1d(np.asarray(z)), np.atleast_1d(np.asarray(p))
    k = np.asarray(k, dtype=np.result_type(np.real(z), np.real(p), k))
    b = np.multiply(k, _poly(z))
    a = np.atleast_1d(np.asarray(_poly(p)))
    sos = np.zeros(6)
    sos[3 - len(b):3] = b
    sos[6 - len(a):6] = a
    return sos


def _cplxreal(z) -> tuple[np.ndarray, np.ndarray]:
    z = np.atleast_1d(z)
    if z.size == 0:
        return z, z
    tol = 100 * np.finfo((1.0 * z).dtype).eps
    z = z[np.lexsort((abs(z.imag), z.real))]
    real_indices = abs(z.imag) <= tol * abs(z)
    zr = z[real_indices].real
    if len(zr) == len(z):
        return np.array([]), zr
    z = z[~real_indices]
    zp = z[z.imag > 0]
    zn = z[z.imag < 0]
    if len(zp) != len(zn):
        raise ValueError("Array contains complex value with no matching conjugate.")
    same_real = np.diff(zp.real) <= tol * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    run_starts = np.nonzero(diffs > 0)[0]
    run_stops = np.nonzero(diffs < 0)[0]
    for i in range(len(run_starts)):
        start, stop = run_starts[i], run_stops[i] + 1
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if any(abs(zp - zn.conj()) > tol * abs(zn)):
        raise ValueError("Array contains complex value with no matching conjugate.")
    return (zp + zn.conj()) / 2, zr


def _nearest_real_complex_idx(fro, to, which: str):
    order = np.argsort(np.abs(fro - to))
    if which == "any":
        return order[0]
    mask = np.isreal(fro[order])
    if which == "complex":
        mask = ~mask
    return order[np.nonzero(mask)[0][0]]


def _zpk2sos_nearest(z, p, k) -> np.ndarray:
    """scipy's ``zpk2sos(z, p, k)`` for a digital filter ("nearest" pairing)."""
    z, p, k = np.asarray(z), np.asarray(p), np.asarray(k)
    if len(z) == len(p) == 0:
        return np.asarray([[k, 0.0, 0.0, 1.0, 0.0, 0.0]])
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p = np.concatenate((p, [0.0]))
        z = np.concatenate((z, [0.0]))
    z = np.concatenate(_cplxreal(z))
    p = np.concatenate(_cplxreal(p))
    k = k.real

    def idx_worst(p):
        return np.argmin(np.abs(1 - np.abs(p)))

    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):
        p1_idx = idx_worst(p)
        p1 = p[p1_idx]
        p = np.delete(p, p1_idx)
        if np.isreal(p1) and np.isreal(p).sum() == 0:
            z1_idx = _nearest_real_complex_idx(z, p1, "real")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sos[si] = _single_zpksos([z1, 0], [p1, 0], 1)
        elif len(p) + 1 == len(z) and not np.isreal(p1) and np.isreal(p).sum() == 1 and np.isreal(z).sum() == 1:
            z1_idx = _nearest_real_complex_idx(z, p1, "complex")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sos[si] = _single_zpksos([z1, z1.conj()], [p1, p1.conj()], 1)
        else:
            if np.isreal(p1):
                prealidx = np.flatnonzero(np.isreal(p))
                p2_idx = prealidx[idx_worst(p[prealidx])]
                p2 = p[p2_idx]
                p = np.delete(p, p2_idx)
            else:
                p2 = p1.conj()
            if len(z) > 0:
                z1_idx = _nearest_real_complex_idx(z, p1, "any")
                z1 = z[z1_idx]
                z = np.delete(z, z1_idx)
                if not np.isreal(z1):
                    sos[si] = _single_zpksos([z1, z1.conj()], [p1, p2], 1)
                elif len(z) > 0:
                    z2_idx = _nearest_real_complex_idx(z, p1, "real")
                    z2 = z[z2_idx]
                    z = np.delete(z, z2_idx)
                    sos[si] = _single_zpksos([z1, z2], [p1, p2], 1)
                else:
                    sos[si] = _single_zpksos([z1], [p1, p2], 1)
            else:
                sos[si] = _single_zpksos([], [p1, p2], 1)
    sos[0][:3] *= k  # the gain goes in the first section
    return sos


def _lfilter_zi(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Steady-state initial conditions of one section for a unit step (scipy's ``lfilter_zi``)."""
    if a[0] != 1.0:
        b = b / a[0]
        a = a / a[0]
    n = max(a.shape[0], b.shape[0])
    companion = np.zeros((n - 1, n - 1), dtype=(1.0 * a[0]).dtype)
    companion[0] = -a[1:] / (1.0 * a[0])
    companion[list(range(1, n - 1)), list(range(0, n - 2))] = 1
    i_minus_a = np.eye(n - 1) - companion.T
    rhs = b[1:] - a[1:] * b[0]
    return np.linalg.solve(i_minus_a, rhs)


def sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """(n_sections, 2) initial states for a unit step; scipy's ``sosfilt_zi``."""
    zi = np.empty((sos.shape[0], 2), dtype=sos.dtype)
    scale = 1.0
    for section in range(sos.shape[0]):
        b, a = sos[section, :3], sos[section, 3:]
        zi[section, ...] = scale * _lfilter_zi(b, a)
        scale *= np.sum(b) / np.sum(a)
    return zi


def _sosfilt_columns(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """Direct-form II transposed sections along axis 0 of ``x`` (samples, signals), all signals at
    once; ``zi`` (n_sections, 2, signals) is updated in place. The same operations per sample as
    scipy's ``_sosfilt`` kernel."""
    out = np.empty_like(x)
    coef = [tuple(float(v) for v in row) for row in sos]
    z0 = [zi[s, 0].copy() for s in range(len(coef))]
    z1 = [zi[s, 1].copy() for s in range(len(coef))]
    for n in range(x.shape[0]):
        x_cur = x[n]
        for s, (b0, b1, b2, _a0, a1, a2) in enumerate(coef):
            x_new = b0 * x_cur + z0[s]
            z0[s] = b1 * x_cur - a1 * x_new + z1[s]
            z1[s] = b2 * x_cur - a2 * x_new
            x_cur = x_new
        out[n] = x_cur
    return out


@functools.lru_cache(maxsize=1)
def scipy_sosfilt_kernel():
    """scipy's compiled section loop ``scipy.signal._sosfilt._sosfilt(sos, x, zi)`` (in place on
    x (signals, samples) and zi (signals, sections, 2)), loaded from its file without running
    ``scipy/signal/__init__`` (0.07 s instead of 1 s), or None. It registers itself as
    ``scipy.signal._sosfilt``, the module a later ``import scipy.signal`` then reuses."""
    loaded = sys.modules.get("scipy.signal._sosfilt")
    if loaded is not None:
        return getattr(loaded, "_sosfilt", None)
    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.submodule_search_locations:
        return None
    found = glob.glob(os.path.join(list(spec.submodule_search_locations)[0], "signal", "_sosfilt.*"))
    found = [f for f in found if f.endswith((".so", ".pyd"))]
    if len(found) != 1:
        return None
    try:
        module_spec = importlib.util.spec_from_file_location("scipy.signal._sosfilt", found[0])
        module = importlib.util.module_from_spec(module_spec)
        module_spec.loader.exec_module(module)
        sys.modules.setdefault("scipy.signal._sosfilt", module)
        return module._sosfilt
    except Exception:  # noqa: BLE001 - any failure: the numpy loop gives the same numbers
        return None


def _sosfilt_kernel(kernel, sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """scipy's kernel on x (samples, signals) with zi (n_sections, 2, signals), as sosfilt calls it."""
    signals = np.array(x.T, dtype=np.float64, order="C")
    state = np.ascontiguousarray(np.moveaxis(zi, (0, 1), (1, 2)))  # (signals, sections, 2)
    kernel(np.ascontiguousarray(sos, dtype=np.float64), signals, state)
    return signals.T


def sosfiltfilt_nopad(sos: np.ndarray, x: np.ndarray, use_kernel: bool = True) -> np.ndarray:
    """Forward-backward filtering along axis 0 with scipy's initial conditions and no padding
    (scipy's ``sosfiltfilt(sos, x, axis=0, padtype=None)``); ``x`` (samples, ...) float. Runs
    scipy's compiled section loop when it can be loaded alone, else the same loop in numpy
    (``use_kernel=False`` forces that; ~25 us a sample)."""
    x = np.asarray(x, dtype=np.float64)
    shape = x.shape
    flat = x.reshape(shape[0], -1)
    kernel = scipy_sosfilt_kernel() if use_kernel else None
    zi = sosfilt_zi(sos)[:, :, None]  # (n_sections, 2, 1): broadcast over signals
    if kernel is not None:
        y = _sosfilt_kernel(kernel, sos, flat, zi * flat[:1][None])
        y = _sosfilt_kernel(kernel, sos, y[::-1], zi * y[-1:][None])
    else:
        y = _sosfilt_columns(sos, flat, zi * flat[:1][None])
        y = _sosfilt_columns(sos, y[::-1], zi * y[-1:][None])
    return y[::-1].reshape(shape)
