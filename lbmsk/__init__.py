"""lbmsk: subject-scaled lower-body musculoskeletal dynamics (Nasr & McPhee's 7-segment, 20-DoF,
28-MTG model) on Pinocchio.

Frames are ISB (X anterior, Y superior, Z right), units SI and radians throughout.

    import lbmsk
    model = lbmsk.build_model(lbmsk.Subject("male", 24, 1.80, 78.0))
    result = lbmsk.inverse_dynamics(model, "trial.mot", "loads.xml", lowpass=6.0)

The pipeline's packages: :mod:`lbmsk.model` (subject, skeleton, Pinocchio model, URDF),
:mod:`lbmsk.io` (files), :mod:`lbmsk.muscle` (the MTGs, Eqs. 5-9 and 12), :mod:`lbmsk.dynamics`
(inverse and forward dynamics, symbolic equations), :mod:`lbmsk.optimisation` (static
optimisation), :mod:`lbmsk.batch` and :mod:`lbmsk.cli`.
"""

from lbmsk._version import __version__
from lbmsk.errors import LbmskError, SubjectError, SubjectRangeWarning
from lbmsk.model.multibody import Model, build_model
from lbmsk.model.subject import Subject
from lbmsk.dynamics.inverse import InverseDynamicsResult, inverse_dynamics  # noqa: E402  (rebinds the name to the function)
from lbmsk.optimisation.static import StaticOptimizationResult, static_optimization  # noqa: E402

__all__ = [
    "__version__",
    "InverseDynamicsResult",
    "LbmskError",
    "Model",
    "StaticOptimizationResult",
    "Subject",
    "SubjectError",
    "SubjectRangeWarning",
    "build_model",
    "inverse_dynamics",
    "static_optimization",
]
