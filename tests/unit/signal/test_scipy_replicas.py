"""The start-up path's replicas of scipy (lbmsk.signal.butterworth, bspline, cubic_spline) give
scipy's own floating-point numbers: compared bit for bit (``assert_array_equal``) with scipy 1.17's
``butter``/``sosfiltfilt``, ``make_interp_spline(...).derivative`` and ``CubicSpline`` on random
signals, orders, cutoffs, lengths and irregular grids, and at the edge cases (shortest records,
degrees 2-4, evaluation at the ends and outside). scipy stays the reference here."""

from __future__ import annotations

import numpy as np
import pytest

signal = pytest.importorskip("scipy.signal")
interpolate = pytest.importorskip("scipy.interpolate")

from lbmsk.signal import bspline, butterworth, cubic_spline, filtering  # noqa: E402

RNG = np.random.default_rng(20261216)


@pytest.mark.parametrize("order", range(1, 9))
def test_butter_lowpass_sos_is_scipys(order):
    for wn in [1e-4, 0.012, 0.5, 0.98, *RNG.uniform(0.001, 0.999, 25)]:
        np.testing.assert_array_equal(butterworth.butter_lowpass_sos(order, wn),
                                      signal.butter(order, wn, btype="low", output="sos"))


def test_butter_rejects_bad_cutoff_and_order():
    for wn in (0.0, 1.0, -0.1, 1.5):
        with pytest.raises(ValueError):
            butterworth.butter_lowpass_sos(4, wn)
    with pytest.raises(ValueError):
        butterworth.butter_lowpass_sos(0, 0.5)


def test_sosfiltfilt_is_scipys():
    for trial in range(40):
        order, wn = int(RNG.integers(1, 9)), RNG.uniform(0.003, 0.95)
        n = int(RNG.integers(2, 600))
        shape = (n,) if trial % 3 == 0 else (n, int(RNG.integers(1, 7))) if trial % 3 == 1 else (n, 2, 3)
        x = RNG.normal(size=shape) * 10.0 ** RNG.uniform(-3, 3)
        sos = signal.butter(order, wn, output="sos")
        reference = signal.sosfiltfilt(sos, x, axis=0, padtype=None)
        np.testing.assert_array_equal(butterworth.sosfiltfilt_nopad(sos, x), reference)
        np.testing.assert_array_equal(butterworth.sosfiltfilt_nopad(sos, x, use_kernel=False), reference)


def test_sosfiltfilt_filters():
    """Not only equal to scipy: a DC level passes unchanged and a tone far above the cutoff is gone."""
    sos = butterworth.butter_lowpass_sos(4, 0.05)
    t = np.arange(2000)
    y = butterworth.sosfiltfilt_nopad(sos, 3.0 + np.sin(0.8 * np.pi * t))
    assert np.abs(y[500:1500] - 3.0).max() < 1e-6


@pytest.mark.parametrize("irregular", [False, True])
def test_spline_derivatives_are_scipys(irregular):
    for n in [3, 4, 5, 6, 7, 11, 73, *RNG.integers(8, 700, 12)]:
        n = int(n)
        k = min(5, n - 1)
        x = np.cumsum(RNG.uniform(0.3, 1.7, n)) * 1e-3 + 0.4 if irregular else 0.4 + np.arange(n) / 60.0
        y = RNG.normal(size=(n, int(RNG.integers(1, 5))))
        reference = interpolate.make_interp_spline(x, y, k=k, axis=0)
        t, c = bspline.interpolating_coefficients(x, y, k)
        np.testing.assert_array_equal(bspline.derivative_at(t, c, k, 0, x), reference(x))
        for nu in (1, 2):
            np.testing.assert_array_equal(bspline.derivative_at(t, c, k, nu, x), reference.derivative(nu)(x))


def test_filtering_spline_derivatives_is_scipys_and_exact_on_a_polynomial():
    time = np.linspace(0.0, 1.0, 201)
    values = np.stack([time**5 - 2 * time**3, np.sin(3 * time)], axis=1)
    q, qd, qdd = filtering.spline_derivatives(time, values)
    reference = interpolate.make_interp_spline(time, values, k=5, axis=0)
    np.testing.assert_array_equal(qd, reference.derivative(1)(time))
    np.testing.assert_array_equal(qdd, reference.derivative(2)(time))
    # a quintic is reproduced exactly by the quintic spline: its derivatives in closed form
    np.testing.assert_allclose(qd[:, 0], 5 * time**4 - 6 * time**2, atol=1e-9)
    np.testing.assert_allclose(qdd[:, 0], 20 * time**3 - 12 * time, atol=1e-7)
    one_d = filtering.spline_derivatives(time, values[:, 1])
    np.testing.assert_array_equal(one_d[2], qdd[:, 1])


def test_cubic_spline_values_are_scipys():
    for trial in range(30):
        n = int(RNG.integers(4, 800))
        x = np.cumsum(RNG.uniform(0.5, 1.5, n)) / 600 if trial % 2 else np.arange(n) / 600.0
        y = RNG.normal(size=(n, 6)) * 100
        x_new = np.concatenate([x[:3], x[-2:], RNG.uniform(x[0] - 0.01, x[-1] + 0.01, 50)])
        np.testing.assert_array_equal(cubic_spline.cubic_spline_values(x, y, x_new),
                                      interpolate.CubicSpline(x, y, axis=0)(x_new))


def test_filtering_resample_is_scipys_and_exact_on_a_cubic():
    time = np.sort(RNG.uniform(0, 1, 40))
    values = np.stack([2 * time**3 - time + 1, np.cos(time)], axis=1)
    new_time = np.linspace(time[0], time[-1], 77)
    out = filtering.resample(time, values, new_time)
    np.testing.assert_array_equal(out, interpolate.CubicSpline(time, values, axis=0)(new_time))
    np.testing.assert_allclose(out[:, 0], 2 * new_time**3 - new_time + 1, atol=1e-12)


def test_lowpass_same_numbers_on_both_paths(monkeypatch):
    """filtering.lowpass: the replica, the numpy loop and scipy.signal give the same bits."""
    values = np.cumsum(RNG.normal(size=(900, 4)), axis=0)
    own = filtering.lowpass(values, 1000.0, 6.0)
    monkeypatch.setattr(butterworth, "scipy_sosfilt_kernel", lambda: None)
    np.testing.assert_array_equal(filtering.lowpass(values, 1000.0, 6.0), own)
    monkeypatch.setattr(filtering, "OWN_FILTER_MAX_SAMPLES", 0)
    monkeypatch.setattr(filtering, "scipy_sosfilt_kernel", lambda: None)
    np.testing.assert_array_equal(filtering.lowpass(values, 1000.0, 6.0), own)


def test_replicas_do_not_import_scipy():
    """The point of the replicas: id's signal path runs without importing scipy at all."""
    import subprocess
    import sys

    code = ("import sys, numpy as np; from lbmsk.signal import filtering as f; t = np.arange(300) / 100.0; "
            "v = np.sin(np.stack([t, 2 * t], 1)); f.spline_derivatives(t, f.lowpass(v, 100.0, 6.0)); "
            "f.resample(t, v, t[:50] + 0.003); "
            "print(sorted({'scipy.signal', 'scipy.interpolate', 'scipy.linalg', 'scipy.sparse', 'scipy.special', "
            "'scipy._lib._array_api'} & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # at most scipy's package root and the one compiled filter loop, loaded from its file
    assert out.stdout.strip() == "[]", out.stdout


def test_banded_solves_without_the_bundled_library_give_the_same_bits(monkeypatch):
    """lapack.gbsv/gtsv fall back to scipy.linalg's wrappers of the same routines when scipy's
    bundled OpenBLAS cannot be located (another scipy build): the splines must not change."""
    from lbmsk.signal import lapack

    time = np.cumsum(RNG.uniform(0.5, 1.5, 120)) * 1e-2
    values = np.cumsum(RNG.normal(size=(120, 3)), axis=0)
    new_time = np.linspace(time[0], time[-1], 57)
    direct = (filtering.spline_derivatives(time, values), filtering.resample(time, values, new_time))
    monkeypatch.setattr(lapack, "_scipy_lapack", lambda: None)
    fallback = (filtering.spline_derivatives(time, values), filtering.resample(time, values, new_time))
    for a, b in zip(direct, fallback):
        for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
            np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(fallback[1], interpolate.CubicSpline(time, values, axis=0)(new_time))
