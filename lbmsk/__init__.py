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

The pipeline's packages, in the order data flows (a package imports only from those before it;
``tests/package/test_import_graph.py`` keeps it so): :mod:`lbmsk.signal` (filters and splines),
:mod:`lbmsk.model` (subject, skeleton, Pinocchio model; the Motion, marker and load types),
:mod:`lbmsk.io` (file formats), :mod:`lbmsk.muscle` (the MTGs, Eqs. 5-9 and 12),
:mod:`lbmsk.dynamics` (inverse and forward dynamics), :mod:`lbmsk.codegen` (CasADi, C, URDF),
:mod:`lbmsk.kinematics` (markers to coordinates), :mod:`lbmsk.optimisation` (static optimisation),
:mod:`lbmsk.experiments` (dynamometer, strength), :mod:`lbmsk.control` (tracking, NMPC),
:mod:`lbmsk.outputs` (one writer per kind of result), :mod:`lbmsk.report` (figures and HTML),
:mod:`lbmsk.batch` and :mod:`lbmsk.cli` (the command line and its exit codes).
"""

from lbmsk._lazy import lazy_exports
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


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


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
