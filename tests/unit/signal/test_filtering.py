"""lbmsk.signal.filtering against closed forms and scipy run independently.

Closed form used for the low-pass: a digital Butterworth filter of order n designed by the bilinear
transform with prewarping (scipy ``butter``) has |H(f)|^2 = 1 / (1 + (tan(pi f/fs) / tan(pi fc/fs))^(2n)),
so |H(fc)| = 1/sqrt(2) per pass for any order; run forward and backward (zero lag) the amplitude
gain is |H|^2: exactly 1/2 at the cutoff (-6 dB), e.g. a 2nd-order pass run twice.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from lbmsk.errors import FilterError
from lbmsk.signal.filtering import lowpass, resample, sample_rate, spline_derivatives

RATE = 200.0  # Hz


def _amplitude(time: np.ndarray, values: np.ndarray, frequency: float) -> float:
    """Least-squares amplitude of the sinusoid of ``frequency`` in ``values``."""
    basis = np.stack([np.sin(2 * np.pi * frequency * time), np.cos(2 * np.pi * frequency * time)], axis=1)
    coeffs, *_ = np.linalg.lstsq(basis, values, rcond=None)
    return float(np.hypot(*coeffs))


def _zero_lag_gain(frequency: float, cutoff: float, order: int, rate: float = RATE) -> float:
    ratio = np.tan(np.pi * frequency / rate) / np.tan(np.pi * cutoff / rate)
    return 1.0 / (1.0 + ratio ** (2 * order))  # |H|^2: two passes


@pytest.mark.parametrize("order", [2, 4])
@pytest.mark.parametrize("frequency", [3.0, 6.0, 9.0])  # half the cutoff, the cutoff, 1.5 x the cutoff
def test_sine_attenuation_is_the_butterworth_closed_form(order, frequency):
    cutoff = 6.0
    time = np.arange(0, 10.0, 1.0 / RATE)
    filtered = lowpass(np.sin(2 * np.pi * frequency * time), RATE, cutoff, order=order)
    middle = (time > 3.0) & (time < 7.0)  # far from the ends: the steady-state response
    assert _amplitude(time[middle], filtered[middle], frequency) == pytest.approx(
        _zero_lag_gain(frequency, cutoff, order), rel=1e-4)
    if frequency == cutoff:
        assert _zero_lag_gain(frequency, cutoff, order) == pytest.approx(0.5, rel=1e-12)  # -6 dB
    # zero lag: the filtered sine is in phase with the input
    basis = np.stack([np.sin(2 * np.pi * frequency * time[middle]), np.cos(2 * np.pi * frequency * time[middle])], axis=1)
    (in_phase, quadrature), *_ = np.linalg.lstsq(basis, filtered[middle], rcond=None)
    assert abs(quadrature) < 1e-4 * abs(in_phase)


def test_interior_equals_scipy_sosfiltfilt():
    """Away from the ends (where only the padding differs) the result is scipy's own zero-phase
    Butterworth, designed and run here independently."""
    rng = np.random.default_rng(0)
    time = np.arange(0, 8.0, 1.0 / RATE)
    values = np.cumsum(rng.normal(size=(time.size, 3)), axis=0)  # random walks: broadband, drifting
    sos = signal.butter(4, 6.0 / (0.5 * RATE), btype="low", output="sos")
    reference = signal.sosfiltfilt(sos, values, axis=0)  # scipy's default odd padding
    ours = lowpass(values, RATE, 6.0)
    interior = (time > 2.5) & (time < 5.5)
    scale = np.abs(values).max()
    np.testing.assert_allclose(ours[interior], reference[interior], rtol=0, atol=1e-6 * scale)
    assert np.abs(ours - values).max() > 0.01 * scale  # it does filter


def test_quadratic_passes_unchanged_to_the_last_frame():
    """A maximally flat zero-phase low-pass leaves a quadratic unchanged (|H|^2 = 1 - O(f^2n)); the
    quadratic end padding continues it exactly, so even the first and last frames keep it. Plain odd
    reflection would flip the curvature there."""
    time = np.arange(0, 2.0, 1.0 / RATE)
    values = np.stack([1.0 + 0.5 * time - 0.8 * time**2, -2.0 * time**2], axis=1)
    filtered = lowpass(values, RATE, 6.0)
    np.testing.assert_allclose(filtered, values, rtol=0, atol=1e-6 * np.abs(values).max())
    reflected = signal.sosfiltfilt(signal.butter(4, 6.0 / (0.5 * RATE), output="sos"), values, axis=0)
    assert np.abs(reflected - values)[[0, -1]].max() > 100 * np.abs(filtered - values)[[0, -1]].max()


def test_lowpass_off_and_bad_cutoffs():
    values = np.arange(20.0)
    out = lowpass(values, RATE, None)
    np.testing.assert_array_equal(out, values)
    assert out is not values
    np.testing.assert_array_equal(lowpass(values, RATE, 0), values)
    for cutoff in (100.0, 150.0, -1.0, float("nan")):  # at or beyond Nyquist (100 Hz), negative, NaN
        with pytest.raises(FilterError, match="Nyquist"):
            lowpass(values, RATE, cutoff)
    with pytest.raises(FilterError, match="too few"):
        lowpass(values[:5], RATE, 6.0)


@pytest.mark.parametrize("uniform", [True, False])
def test_spline_derivatives_of_a_quintic_are_exact(uniform):
    """An interpolating quintic spline reproduces a degree-5 polynomial, so its derivatives are
    the polynomial's, at every sample including the ends."""
    rng = np.random.default_rng(1)
    time = np.linspace(0, 1.0, 41) if uniform else np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 39)]))
    c = np.array([0.3, -1.2, 2.0, 0.7, -1.5, 0.9])  # c0 + c1 t + ... + c5 t^5
    poly = np.polynomial.Polynomial(c)
    values = np.stack([poly(time), 2.0 * poly(time) - 1.0], axis=1)
    q, qd, qdd = spline_derivatives(time, values)
    np.testing.assert_array_equal(q, values)
    np.testing.assert_allclose(qd[:, 0], poly.deriv(1)(time), rtol=0, atol=1e-8)
    np.testing.assert_allclose(qdd[:, 0], poly.deriv(2)(time), rtol=0, atol=1e-6)
    np.testing.assert_allclose(qd[:, 1], 2.0 * poly.deriv(1)(time), rtol=0, atol=2e-8)
    # a degree-6 term is not reproduced: the test can tell
    _, qd6, _ = spline_derivatives(time, (time**6)[:, None])
    assert np.abs(qd6[:, 0] - 6 * time**5).max() > 1e-9


def test_spline_derivatives_need_three_frames():
    with pytest.raises(FilterError, match="three frames"):
        spline_derivatives(np.array([0.0, 1.0]), np.zeros((2, 1)))


def test_resample_and_sample_rate():
    time = np.linspace(0, 1.0, 11)
    cubic = 1.0 - 2.0 * time + 0.5 * time**3
    new_time = np.linspace(0, 1.0, 37)
    np.testing.assert_allclose(resample(time, cubic, new_time), 1.0 - 2.0 * new_time + 0.5 * new_time**3, atol=1e-12)
    few = np.array([0.0, 1.0, 2.0])  # fewer than 4 samples: linear
    np.testing.assert_allclose(resample(few, np.array([0.0, 2.0, 0.0]), np.array([0.5, 1.5])), [1.0, 1.0])
    assert sample_rate(np.arange(0, 1.0, 0.005)) == pytest.approx(200.0, rel=1e-12)
    with pytest.raises(FilterError):
        sample_rate(np.array([0.0]))
