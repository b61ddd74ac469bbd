"""Inverse kinematics from markers (stage 7): the marker maps (:mod:`.marker_map`), the static
calibration of the markers on the subject's segments (:mod:`.calibrate`), and the frame-by-frame
fit of the model's coordinates (:mod:`.ik`, :mod:`.solver`, :mod:`.lanes`,
:mod:`.marker_kinematics`), and the lumbar angles from torso markers (:mod:`.trunk`). Positions in m,
ground frame."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "CalibrationResult": "lbmsk.kinematics.calibrate",
    "InverseKinematicsResult": "lbmsk.kinematics.ik",
    "MarkerMap": "lbmsk.kinematics.marker_map",
    "calibrate": "lbmsk.kinematics.calibrate",
    "fit_lumbar": "lbmsk.kinematics.trunk",
    "hold_static_lumbar": "lbmsk.kinematics.trunk",
    "inverse_kinematics": "lbmsk.kinematics.ik",
    "read_marker_map": "lbmsk.kinematics.marker_map",
    "read_static_lumbar": "lbmsk.kinematics.marker_map",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
