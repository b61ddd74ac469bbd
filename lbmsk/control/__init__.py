"""Optimal control with the MTG-driven model (stage 8): tracking dynamic optimisation (:mod:`.track`,
Eqs. 15-16 by trapezoidal collocation, :mod:`.transcription`, :mod:`.node_nlp`), closed-loop NMPC
(:mod:`.nmpc`, :mod:`.nmpc_ocp`, :mod:`.plant`), their bounds (:mod:`.bounds`) and weights
(:mod:`.weights`). CasADi and IPOPT/HPIPM are needed (``lbmsk[symbolic]``)."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "NMPCProblem": "lbmsk.control.nmpc",
    "NMPCResult": "lbmsk.control.nmpc",
    "Reference": "lbmsk.control.nmpc",
    "TrackingProblem": "lbmsk.control.track",
    "TrackingResult": "lbmsk.control.track",
    "TrackingWeights": "lbmsk.control.weights",
    "lumbar_reference": "lbmsk.control.track",
    "solve_nmpc": "lbmsk.control.nmpc",
    "solve_tracking": "lbmsk.control.track",
    "tracking_problem": "lbmsk.control.track",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
