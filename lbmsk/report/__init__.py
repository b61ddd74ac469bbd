"""Plots people read (``lbmsk plot``): gait events (:mod:`lbmsk.report.gait_events`), cycle
normalisation and averaging (:mod:`lbmsk.report.cycles`), the trials' series read from lbmsk's
outputs (:mod:`lbmsk.report.inputs`, :mod:`lbmsk.report.trial_data`), figure specifications
(:mod:`lbmsk.report.panels`) drawn by :mod:`lbmsk.report.figures`, the self-contained HTML page
(:mod:`lbmsk.report.html`), the report as a whole (:mod:`lbmsk.report.build`) and the virtual
dynamometer's figure (:mod:`lbmsk.report.dynamometer_figure`). matplotlib is imported only inside
the functions that draw."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "average_cycles": "lbmsk.report.cycles",
    "detect_gait_events": "lbmsk.report.gait_events",
    "dynamometer_figure": "lbmsk.report.dynamometer_figure",
    "gait_events_from_loads": "lbmsk.report.gait_events",
    "load_trial": "lbmsk.report.trial_data",
    "write_report": "lbmsk.report.build",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
