"""The 28 muscle torque generators (stage 4): the paper's equations written once, backend-generic
(:mod:`.equations`: Eqs. 5-9 and the Eq. 12 composition ``mtg_joint_torque``), the subject's
parameters with provenance (:mod:`.parameters`, :mod:`.fields`, :mod:`.overrides`), the numpy API
(:mod:`.torques`, :mod:`.activation`), the numba kernels (:mod:`.compiled`, :mod:`.mtg_kernels`) with their on-disk cache keyed on the
equations' source (:mod:`.kernel_cache`) and the per-MTG column names (:mod:`.labels`). Torques in N·m, angles in rad."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "MTGParameters": "lbmsk.muscle.parameters",
    "activation_rate": "lbmsk.muscle.activation",
    "deinterleave": "lbmsk.muscle.labels",
    "excitation_from_activation": "lbmsk.muscle.activation",
    "held_excitations": "lbmsk.muscle.activation",
    "interleave": "lbmsk.muscle.labels",
    "joint_torque": "lbmsk.muscle.torques",
    "load_overrides": "lbmsk.muscle.overrides",
    "mtg_columns": "lbmsk.muscle.labels",
    "mtg_parameters": "lbmsk.muscle.parameters",
    "mtg_terms": "lbmsk.muscle.torques",
    "time_constant_overrides": "lbmsk.muscle.activation",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
