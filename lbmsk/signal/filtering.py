"""Signal conditioning for motion and force data: zero-lag Butterworth low-pass, resampling, and
velocities and accelerations from quintic splines.

Conventions: time in s along axis 0, any number of channels along axis 1.

- ``lowpass`` designs a Butterworth filter of the given order (default 4) at the cutoff and runs it
  forward and backward (scipy's ``butter`` and ``sosfiltfilt``'s arithmetic, in
  :mod:`lbmsk.signal.butterworth`: the same numbers without scipy.signal's 1 s import; very long
  records run scipy's own): zero phase lag, magnitude squared, so the response
  at the cutoff is -6 dB. So that the first and last frames are usable, each end is padded over
  six periods of the cutoff with a quadratic fitted to the end samples (a quarter period, at least
  5) plus the odd reflection of what the quadratic leaves. Plain odd reflection (MATLAB's filtfilt) keeps value and slope but
  flips the curvature, which corrupts accelerations near the ends (measured on the bundled squat:
  acceleration errors at the ends 100 % with odd reflection, 0.3 % with this padding).
- ``spline_derivatives`` interpolates each channel with a quintic (degree-5) B-spline through every
  sample (scipy ``make_interp_spline``'s arithmetic, in :mod:`lbmsk.signal.bspline` and
  :mod:`lbmsk.signal.banded`) and
  differentiates it analytically; for smooth data its
  errors fall as dt^4 for velocities and dt^3 for accelerations (first and last few samples less
  accurate: that is the price of no extrapolation).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lbmsk._validate import filter_order, finite_array, integer, positive
from lbmsk.errors import FilterError
from lbmsk.signal.bspline import derivatives_at, interpolating_coefficients
from lbmsk.signal.butterworth import butter_lowpass_sos, sosfiltfilt_nopad
from lbmsk.signal.cubic_spline import cubic_spline_values

# A time base counts as uniform when no step deviates from the mean by more than this fraction;
# files printed with few decimals (e.g. 600 Hz at 4 decimals) alternate steps by a few percent.
UNIFORM_STEP_TOLERANCE = 0.1
PAD_CUTOFF_PERIODS = 6.0
MIN_FILTER_SAMPLES = 6  # the end fits need a few samples
FIT_CUTOFF_PERIODS = 0.25
# Below this fraction of the Nyquist frequency the design's poles crowd z = 1: at 1e-6 the walk's
# 60 Hz record already drifts by 3 %, at 1e-8 the initial-condition solve is singular (LinAlgError).
MIN_CUTOFF_FRACTION = 1e-5


def sample_rate(time: np.ndarray) -> float:
    """Hz, from the mean step of a strictly increasing time vector."""
    time = finite_array(time, "time", ndim=1, unit="s")
    if time.size < 2:
        raise FilterError("at least two samples are needed for a sample rate")
    if not time[-1] > time[0]:
        raise FilterError(f"time runs from {time[0]:g} to {time[-1]:g} s: no sample rate (time must increase)")
    return (time.size - 1) / (time[-1] - time[0])


def is_uniform(time: np.ndarray, tolerance: float = UNIFORM_STEP_TOLERANCE) -> bool:
    time = finite_array(time, "time", ndim=1, min_rows=2, unit="s")
    tolerance = positive(tolerance, "tolerance")
    steps = np.diff(time)
    mean = steps.mean()
    return bool(np.all(np.abs(steps - mean) <= tolerance * mean))


@dataclasses.dataclass(frozen=True)
class TimeBase:
    """What :func:`uniform_time_base` made of a time column: ``time`` (s, (n,)), uniform unless
    ``kind`` is "irregular"; ``kind`` one of "exact" (used as read), "rounded" (a uniform grid
    printed to ``decimals`` decimals, replaced by the exact grid), "irregular" (steps that vary beyond
    the printing: the data must be resampled onto ``time``, the uniform grid with the same first and
    last time and number of samples); ``note`` says so for output headers (None for "exact")."""

    time: np.ndarray
    kind: str
    decimals: int | None = None
    largest_deviation_s: float = 0.0
    note: str | None = None


# Deviations from the uniform grid below this fraction of a step are floating-point noise: the
# time column is used exactly as read (so exact-time files give bit-identical results).
EXACT_GRID_FRACTION = 1e-9
_MAX_DECIMALS = 12


def printed_decimals(time: np.ndarray) -> int | None:
    """The fewest decimals d (0-12) such that every time is a multiple of 10^-d, or None."""
    for d in range(_MAX_DECIMALS + 1):
        scaled = time * 10.0**d
        if np.all(np.abs(scaled - np.round(scaled)) <= 1e-6):
            return d
    return None


def uniform_time_base(time: np.ndarray) -> TimeBase:
    """Recognise a time column that is a uniform grid rounded to its printed precision.

    OpenSim writes times to a few decimals (its GRF files to 4: 600 Hz becomes steps of 0.0017 and
    0.0016 s); differentiating such a column as written gives accelerations off by orders of
    magnitude. A column whose largest distance from the uniform grid t0 + k (t_end - t0)/(n - 1) is
    within half a unit of its last printed decimal is that grid ("rounded"); a larger distance is
    real jitter ("irregular"); a distance below 1e-9 of a step is used as read ("exact")."""
    time = finite_array(time, "time", ndim=1, unit="s")
    n = time.size
    if n < 3:
        return TimeBase(time, "exact")
    dt = (time[-1] - time[0]) / (n - 1)
    grid = time[0] + dt * np.arange(n)
    grid[-1] = time[-1]
    deviation = float(np.abs(time - grid).max())
    if deviation <= EXACT_GRID_FRACTION * dt:
        return TimeBase(time, "exact", largest_deviation_s=deviation)
    decimals = printed_decimals(time)
    rate = 1.0 / dt
    if decimals is not None and deviation <= 0.5 * 10.0**-decimals * (1.0 + 1e-6):
        return TimeBase(grid, "rounded", decimals, deviation,
                        f"time column read as a uniform {rate:.6g} Hz grid printed to {decimals} decimals "
                        f"(largest rounding {deviation:.3g} s): differentiated on the exact grid")
    return TimeBase(grid, "irregular", decimals, deviation,
                    f"time steps vary by up to {deviation / dt:.1%} of the mean step beyond the file's printed "
                    f"precision: resampled onto a uniform {rate:.6g} Hz grid (cubic spline) before filtering")


def resample(time: np.ndarray, values: np.ndarray, new_time: np.ndarray) -> np.ndarray:
    """Values at ``new_time`` by cubic interpolation (linear when there are fewer than 4 samples)."""
    time = finite_array(time, "time", ndim=1, min_rows=1, unit="s")
    values = np.asarray(values, dtype=float)
    if values.shape[:1] != time.shape:
        raise FilterError(f"resample: {time.size} times and {values.shape[0] if values.ndim else 0} rows of values")
    new_time = finite_array(new_time, "new_time", unit="s")
    if time.size < 4:
        return np.stack([np.interp(new_time, time, col) for col in values.reshape(time.size, -1).T], axis=1).reshape(
            (new_time.size,) + values.shape[1:])
    if np.any(np.diff(time) <= 0):
        from scipy import interpolate  # scipy's own checks and messages for input it would refuse

        return interpolate.CubicSpline(time, values, axis=0)(new_time)
    # scipy's CubicSpline(time, values, axis=0)(new_time), the same numbers without its import
    flat = cubic_spline_values(time, values.reshape(time.size, -1), new_time.ravel())
    return flat.reshape(new_time.shape + values.shape[1:])


def lowpass(values: np.ndarray, rate_hz: float, cutoff_hz: float | None, order: int = 4) -> np.ndarray:
    """Zero-lag Butterworth low-pass along axis 0; ``cutoff_hz`` None or 0 returns a copy."""
    values = np.asarray(values, dtype=float)
    order = filter_order(order, "order")
    if not cutoff_hz:
        return values.copy()
    rate_hz = positive(rate_hz, "rate_hz", "Hz")
    nyquist = 0.5 * rate_hz
    if not 0.0 < cutoff_hz < nyquist:  # also rejects NaN
        raise FilterError(f"low-pass cutoff {cutoff_hz:g} Hz must lie between 0 and the Nyquist frequency "
                          f"{nyquist:g} Hz of data sampled at {rate_hz:g} Hz (or turn the filter off with 0)")
    if cutoff_hz < MIN_CUTOFF_FRACTION * nyquist:
        raise FilterError(f"low-pass cutoff {cutoff_hz:g} Hz is below {MIN_CUTOFF_FRACTION:g} of the Nyquist frequency {nyquist:g} Hz "
                          f"(data sampled at {rate_hz:g} Hz): the filter cannot be designed that narrow (or turn it off with 0)")
    if values.shape[0] < MIN_FILTER_SAMPLES:
        raise FilterError(f"{values.shape[0]} samples are too few to low-pass filter (at least {MIN_FILTER_SAMPLES}; "
                          "or turn the filter off with 0)")
    sos = butter_lowpass_sos(order, cutoff_hz / nyquist)
    n = values.shape[0]
    # Six cutoff periods of padding let the filter's transient die out before the record starts;
    # the end curvature comes from a quadratic over a quarter period (at least 5 samples).
    pad = min(n - 1, int(np.ceil(PAD_CUTOFF_PERIODS * rate_hz / cutoff_hz)))
    window = min(n, max(5, int(np.ceil(FIT_CUTOFF_PERIODS * rate_hz / cutoff_hz))))
    head = _curvature_preserving_pad(values[: pad + 1][::-1], pad, window)[::-1]
    tail = _curvature_preserving_pad(values[-(pad + 1):], pad, window)
    padded = np.concatenate([head, values, tail], axis=0)
    return _sosfiltfilt(sos, padded)[pad: pad + n]


def _sosfiltfilt(sos: np.ndarray, padded: np.ndarray) -> np.ndarray:
    """scipy's ``sosfiltfilt(sos, padded, axis=0, padtype=None)``: the same numbers on every path."""
    return sosfiltfilt_nopad(sos, padded)


def _curvature_preserving_pad(end: np.ndarray, pad: int, window: int) -> np.ndarray:
    """``pad`` samples continuing ``end`` (the last pad+1 samples, in time order) past its last one:
    a least-squares quadratic through the last ``window`` samples, extrapolated, plus the odd
    reflection about the last sample of what that quadratic leaves."""
    m = end.shape[0]
    flat = end.reshape(m, -1)
    s = np.arange(m, dtype=float) - (m - 1)  # sample index, 0 at the last sample
    window = min(window, m)
    fit_basis = np.stack([np.ones(window), s[-window:], s[-window:] ** 2], axis=1)
    coeffs, *_ = np.linalg.lstsq(fit_basis, flat[-window:], rcond=None)
    residual = flat - np.stack([np.ones(m), s, s**2], axis=1) @ coeffs
    ahead = np.arange(1, pad + 1, dtype=float)
    trend = np.stack([np.ones(pad), ahead, ahead**2], axis=1) @ coeffs
    reflected = 2.0 * residual[-1] - residual[-2::-1][:pad]
    return (trend + reflected).reshape((pad,) + end.shape[1:])


def spline_derivatives(time: np.ndarray, values: np.ndarray, degree: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(values, first derivative, second derivative) at the samples, from an interpolating spline."""
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    degree = min(integer(degree, "degree", 2, 7), time.size - 1)
    if degree < 2:
        raise FilterError("at least three frames are needed for accelerations")
    if time.ndim != 1 or time.size != values.shape[0] or np.any(np.diff(time) <= 0):
        raise FilterError("spline_derivatives needs a strictly increasing time vector with one time per row of values")
    knots, coefficients = interpolating_coefficients(time, values.reshape(time.size, -1), degree)
    first, second = derivatives_at(knots, coefficients, degree, (1, 2), time)
    return values.copy(), first.reshape(values.shape), second.reshape(values.shape)
