"""Plots people read (``lbmsk plot``): gait events (:mod:`lbmsk.report.gait_events`), cycle
normalisation and averaging (:mod:`lbmsk.report.cycles`), the trials' series read from lbmsk's
outputs (:mod:`lbmsk.report.inputs`, :mod:`lbmsk.report.trial_data`), figure specifications
(:mod:`lbmsk.report.panels`) drawn by :mod:`lbmsk.report.figures`, the self-contained HTML page
(:mod:`lbmsk.report.html`), the report as a whole (:mod:`lbmsk.report.build`), the virtual
dynamometer's figure (:mod:`lbmsk.report.dynamometer_figure`), and the 3D view of ``lbmsk view``: what
it draws frame by frame (:mod:`lbmsk.report.scene`), its page on meshcat's viewer
(:mod:`lbmsk.report.viewer_html`), its inputs found from lbmsk's headers (:mod:`lbmsk.report.view_inputs`)
and its place in the report (:mod:`lbmsk.report.embedded_view`). matplotlib is imported only inside
the functions that draw."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "Scene": "lbmsk.report.scene",
    "average_cycles": "lbmsk.report.cycles",
    "build_scene": "lbmsk.report.scene",
    "detect_gait_events": "lbmsk.report.gait_events",
    "dynamometer_figure": "lbmsk.report.dynamometer_figure",
    "gait_events_from_loads": "lbmsk.report.gait_events",
    "load_trial": "lbmsk.report.trial_data",
    "trial_viewer": "lbmsk.report.embedded_view",
    "view_inputs": "lbmsk.report.view_inputs",
    "viewer_page": "lbmsk.report.viewer_html",
    "write_report": "lbmsk.report.build",
    "write_viewer": "lbmsk.report.viewer_html",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
