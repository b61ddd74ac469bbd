"""lbmsk: subject-scaled lower-body musculoskeletal dynamics (Nasr & McPhee's 7-segment, 20-DoF,
28-MTG model) on Pinocchio.

Frames are ISB (X anterior, Y superior, Z right), units SI and radians throughout.

    import lbmsk
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.io.motion import read_motion
    from lbmsk.outputs.inverse_dynamics import write_inverse_dynamics

    model = lbmsk.build_model(lbmsk.Subject("male", 24, 1.80, 78.0))
    motion = read_motion("trial.mot", model)          # files are read by lbmsk.io ...
    loads = read_external_loads("loads.xml")
    result = lbmsk.inverse_dynamics(model, motion, loads, lowpass=6.0)   # ... computations take objects
    write_inverse_dynamics(result, "trial_id.sto")    # ... and lbmsk.outputs writes the results

The pipeline's packages: :mod:`lbmsk.model` (subject, skeleton, Pinocchio model, URDF),
:mod:`lbmsk.io` (file formats: reading inputs, the Storage and CSV writers), :mod:`lbmsk.muscle`
(the MTGs, Eqs. 5-9 and 12), :mod:`lbmsk.dynamics` (inverse and forward dynamics),
:mod:`lbmsk.optimisation` (static optimisation), :mod:`lbmsk.outputs` (one writer per kind of
result), :mod:`lbmsk.batch` and :mod:`lbmsk.cli`.
"""

from lbmsk._version import __version__
from lbmsk.errors import LbmskError, SubjectError, SubjectRangeWarning

# The rest of the API loads on first use (PEP 562): `python -m lbmsk --help` and the light
# commands then do not pay for Pinocchio, the optimisers and their scipy imports.
_LAZY = {
    "Model": "lbmsk.model.multibody",
    "build_model": "lbmsk.model.multibody",
    "Subject": "lbmsk.model.subject",
    "InverseDynamicsResult": "lbmsk.dynamics.inverse",
    "inverse_dynamics": "lbmsk.dynamics.inverse",
    "StaticOptimizationResult": "lbmsk.optimisation.static",
    "static_optimization": "lbmsk.optimisation.static",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'lbmsk' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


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
