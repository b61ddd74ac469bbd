"""Signal conditioning of motion and force data (stage 1 of the pipeline): the zero-lag Butterworth
low-pass, resampling and the not-a-knot spline derivatives (:mod:`.filtering`), on small numpy
implementations of the filter (:mod:`.butterworth`), the splines (:mod:`.bspline`,
:mod:`.cubic_spline`) and their banded solves (:mod:`.banded`). Times in s, rates in Hz."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "TimeBase": "lbmsk.signal.filtering",
    "butter_lowpass_sos": "lbmsk.signal.butterworth",
    "is_uniform": "lbmsk.signal.filtering",
    "lowpass": "lbmsk.signal.filtering",
    "resample": "lbmsk.signal.filtering",
    "sample_rate": "lbmsk.signal.filtering",
    "spline_derivatives": "lbmsk.signal.filtering",
    "uniform_time_base": "lbmsk.signal.filtering",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
