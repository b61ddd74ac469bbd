"""Plots people read (``lbmsk plot``): gait events (:mod:`lbmsk.report.gait_events`), cycle
normalisation and averaging (:mod:`lbmsk.report.cycles`), the trials' series read from lbmsk's
outputs (:mod:`lbmsk.report.inputs`, :mod:`lbmsk.report.trial_data`), figure specifications
(:mod:`lbmsk.report.panels`) drawn by :mod:`lbmsk.report.figures`, the self-contained HTML page
(:mod:`lbmsk.report.html`), the report as a whole (:mod:`lbmsk.report.build`) and the virtual
dynamometer's figure (:mod:`lbmsk.report.dynamometer_figure`). matplotlib is imported only inside
the functions that draw."""
