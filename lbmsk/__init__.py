"""lbmsk: subject-scaled lower-body musculoskeletal dynamics (Nasr & McPhee's 7-segment, 20-DoF,
28-MTG model) on Pinocchio.

Frames are ISB (X anterior, Y superior, Z right), units SI and radians throughout.

    import lbmsk
    model = lbmsk.build_model(lbmsk.Subject("male", 24, 1.80, 78.0))
    result = lbmsk.inverse_dynamics(model, "trial.mot", "loads.xml", lowpass=6.0)

``lbmsk.inverse_dynamics`` and ``lbmsk.static_optimization`` are the functions; their modules
stay importable as ``from lbmsk.inverse_dynamics import ...``.
"""

from ._version import __version__
from .errors import LbmskError, SubjectError, SubjectRangeWarning
from .model import Model, build_model
from .subject import Subject
from .inverse_dynamics import InverseDynamicsResult, inverse_dynamics  # noqa: E402  (rebinds the name to the function)
from .static_optimization import StaticOptimizationResult, static_optimization  # noqa: E402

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
