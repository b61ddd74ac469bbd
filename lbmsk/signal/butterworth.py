"""Digital Butterworth low-pass design and zero-phase second-order-section filtering in numpy and
plain Python, without scipy (importing scipy.signal costs 0.84-1.2 s, more than a whole ``lbmsk
id`` run on a short trial).

The arithmetic follows scipy 1.17's ``butter(N, Wn, output="sos")`` (``buttap``, ``lp2lp_zpk``,
``bilinear_zpk``, ``zpk2sos`` with "nearest" pairing) and ``sosfiltfilt(..., padtype=None)``
(``sosfilt_zi``, ``lfilter_zi`` and the direct-form II transposed section loop of its compiled
kernel) operation for operation, in the same order, so that the results are the same
floating-point numbers (tests/unit/signal/test_splines_and_filter.py compares them with scipy's
public functions to the last bit on random signals, orders and cutoffs). The section loop runs in
Python floats one signal at a time (few signals), in numpy over the signals (many), or, for records
long enough that the loops would cost more than 30 ms, as ``scipy.signal.sosfiltfilt`` itself,
imported there (:func:`filter_method`: by size alone; the walk's 2,701 x 6 force samples run in
Python, ~11 ms, the force and motion records of a 10,000-frame 1 kHz trial in scipy). Derived from
SciPy (BSD 3-clause licence, Copyright (c) 2001-2002 Enthought, Inc. and 2003-2024 SciPy
Developers).
"""

from __future__ import annotations

import functools

import numpy as np

from lbmsk._validate import filter_order, real


def butter_lowpass_sos(order: int, wn: float) -> np.ndarray:
    """Second-order sections (n_sections, 6) of a digital Butterworth low-pass of ``order`` with
    cutoff ``wn`` as a fraction of the Nyquist frequency (0 < wn < 1); scipy's
    ``butter(order, wn, btype="low", output="sos")``."""
    order = filter_order(order, "order")
    wn = real(wn, "wn", low=0.0, high=1.0, low_open=True, high_open=True,
              what="a cutoff between 0 and 1 (a fraction of the Nyquist frequency)")
    return _designed(order, wn).copy()


@functools.lru_cache(maxsize=64)
def _designed(order: int, wn: float) -> np.ndarray:
    """The design itself, once per (order, cutoff): ~2 ms that inverse dynamics would otherwise
    repeat for the coordinates and for every external force of a trial."""
    wn_f64 = np.asarray(wn, dtype=np.float64)
    # buttap: analog prototype poles on the unit circle
    m = np.arange(-order + 1, order, 2, dtype=np.float64)
    p = -np.exp(1j * np.pi * m / (2 * order))
    z = np.asarray([], dtype=np.float64)
    k = 1.0
    # pre-warp (fs = 2) and lp2lp_zpk
    fs = 2.0
    warped = 2 * fs * np.tan(np.pi * wn_f64 / fs)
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
    """Direct-form II transposed sections along axis 0 of ``x`` (samples, signals): a Python loop
    over the samples, numpy over the signals; ``zi`` (n_sections, 2, signals). The same operations
    per sample as scipy's ``_sosfilt`` kernel. About 10 us a sample and section whatever the number
    of signals: the quicker loop for more than about 40 signals."""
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


def _sosfilt_python(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """The same sections in plain Python floats (IEEE doubles: the same roundings as scipy's C),
    one signal and one section at a time: a section's whole output only needs the previous
    section's, so section by section gives the same numbers as sample by sample. About 0.2-0.3 us
    a sample, section and signal: the quicker loop for up to about 40 signals."""
    coef = [(float(r[0]), float(r[1]), float(r[2]), float(r[4]), float(r[5])) for r in sos]
    state = zi.tolist()  # [section][0 or 1][signal]
    out = []
    for signal, seq in enumerate(x.T.tolist()):
        for section, (b0, b1, b2, a1, a2) in enumerate(coef):
            z0, z1 = state[section][0][signal], state[section][1][signal]
            filtered: list[float] = []
            append = filtered.append
            for v in seq:
                y = b0 * v + z0
                z0 = b1 * v - a1 * y + z1
                z1 = b2 * v - a2 * y
                append(y)
            seq = filtered
        out.append(seq)
    return np.array(out, dtype=np.float64).reshape(x.shape[::-1]).T


# Estimated cost (s) of one pass of each loop, from the per-element figures above. Above
# SCIPY_ABOVE_S for the two passes, scipy.signal.sosfiltfilt runs instead (~0.05 us a sample,
# section and signal): importing scipy.signal costs 0.84-1.2 s (measured on top of numpy), paid
# once by a process that then filters long records quickly, where the loops would add up
# (bench_id.py's 10,000-frame trial at 1 kHz: 50 ms a force filter in Python, 2 ms in scipy).
# The walk's force plates (2,701 x 6 samples, ~19 ms estimated) stay below it and never import it.
_PYTHON_S_PER_ELEMENT = 0.3e-6
_NUMPY_S_PER_SAMPLE_SECTION = 10e-6
SCIPY_ABOVE_S = 0.03


def filter_method(n_samples: int, n_signals: int, n_sections: int) -> str:
    """"python", "numpy" or "scipy": how sosfiltfilt runs on such an input, by size alone (never
    by what else has been imported)."""
    python = _PYTHON_S_PER_ELEMENT * n_samples * n_signals * n_sections
    numpy = _NUMPY_S_PER_SAMPLE_SECTION * n_samples * n_sections
    if 2 * min(python, numpy) > SCIPY_ABOVE_S:
        return "scipy"
    return "python" if python <= numpy else "numpy"


def sosfiltfilt_nopad(sos: np.ndarray, x: np.ndarray, method: str | None = None) -> np.ndarray:
    """Forward-backward filtering along axis 0 with scipy's initial conditions and no padding
    (scipy's ``sosfiltfilt(sos, x, axis=0, padtype=None)``, the same numbers); ``x`` (samples, ...)
    float. ``method`` "python", "numpy" or "scipy" (``scipy.signal.sosfiltfilt``, imported here:
    about 1 s the first time), default :func:`filter_method`'s choice."""
    x = np.asarray(x, dtype=np.float64)
    shape = x.shape
    flat = x.reshape(shape[0], -1)
    method = method or filter_method(flat.shape[0], flat.shape[1], sos.shape[0])
    if method == "scipy":
        from scipy import signal  # deferred: ~1 s of import, paid only for long records

        return signal.sosfiltfilt(sos, x, axis=0, padtype=None)
    run = {"python": _sosfilt_python, "numpy": _sosfilt_columns}[method]
    zi = sosfilt_zi(sos)[:, :, None]  # (n_sections, 2, 1): broadcast over signals
    y = run(sos, flat, zi * flat[:1][None])
    y = run(sos, y[::-1], zi * y[-1:][None])
    return y[::-1].reshape(shape)
