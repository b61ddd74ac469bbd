"""Virtual experiments on the model (stage 8): the dynamometer of the paper's Section 7, isometric and
isokinetic strength by forward simulation (:mod:`.dynamometer`), and the MTGs' peak torques and
torque-angle / torque-velocity curves (:mod:`.strength`). Results only: :mod:`lbmsk.outputs`
writes them."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "DynamometerReport": "lbmsk.experiments.dynamometer",
    "StrengthCurves": "lbmsk.experiments.strength",
    "isokinetic_trial": "lbmsk.experiments.dynamometer",
    "isometric_trial": "lbmsk.experiments.dynamometer",
    "run_dynamometer": "lbmsk.experiments.dynamometer",
    "strength_curves": "lbmsk.experiments.strength",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
