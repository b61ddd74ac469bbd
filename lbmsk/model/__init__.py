"""The subject and the model (stage 2): :class:`Subject` (sex, age, height, mass, ...), the scaled
anthropometry (Tables 2-3, Eqs. 1-3), the kinematic tree (:mod:`.skeleton`), the Pinocchio model
(:class:`Model`, :func:`build_model`), the coordinates (:mod:`.coordinates`), an OpenSim source
model's joints and posing (:class:`SourceModel`) and the mapping of its coordinates onto lbmsk's
(:func:`map_source_coordinates`), the lumbar joint's rotations (:mod:`.lumbar`; the Z-X-Y sequence it shares with the pelvis in
:mod:`.rotations`), and the data types the
pipeline passes between stages: :class:`Motion` (q(t), m and rad), :class:`MarkerTrajectories`
(m, ground) and :class:`ExternalForce` (N, m, N·m, ground)."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "COORDINATE_NAMES": "lbmsk.model.coordinates",
    "ExternalForce": "lbmsk.model.loads",
    "JOINT_NAMES": "lbmsk.model.coordinates",
    "LUMBAR_COORDINATE_NAMES": "lbmsk.model.lumbar",
    "MarkerTrajectories": "lbmsk.model.markers",
    "Model": "lbmsk.model.multibody",
    "Motion": "lbmsk.model.motion",
    "Skeleton": "lbmsk.model.skeleton",
    "SourceModel": "lbmsk.model.source_model",
    "Subject": "lbmsk.model.subject",
    "build_model": "lbmsk.model.multibody",
    "build_skeleton": "lbmsk.model.skeleton",
    "lumbar_angles": "lbmsk.model.lumbar",
    "map_source_coordinates": "lbmsk.model.source_mapping",
    "pelvis_R_upper_body": "lbmsk.model.lumbar",
    "upper_body_landmarks": "lbmsk.model.upper_body",
    "model_summary": "lbmsk.model.info",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
