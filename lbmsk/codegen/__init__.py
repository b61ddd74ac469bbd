"""Code generated from the model (stage 6): the equations of motion and Eq. 12 as CasADi expressions
(:mod:`.symbolic`, :mod:`.symbolic_aba`; the foot-floor contact wrenches, :mod:`.contact_expr`), their export as serialised functions and C code
(:mod:`.export`), the compiled excitation-driven runs (:mod:`.compiled_forward`,
:mod:`.compiled_rosenbrock`, :mod:`.cpu_level`) and the URDF description (:mod:`.urdf`,
:mod:`.urdf_check`). CasADi is needed only for the symbolic parts (``lbmsk[symbolic]``)."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "PrescribedBranch": "lbmsk.codegen.symbolic",
    "SymbolicModel": "lbmsk.codegen.symbolic",
    "branch_wrench_expr": "lbmsk.codegen.symbolic",
    "check_urdf": "lbmsk.codegen.urdf_check",
    "contact_wrench_expr": "lbmsk.codegen.contact_expr",
    "compiled_excitation_rk4": "lbmsk.codegen.compiled_forward",
    "export_equations": "lbmsk.codegen.export",
    "load_functions": "lbmsk.codegen.export",
    "lumbar_branch": "lbmsk.codegen.symbolic",
    "rnea_branch_expr": "lbmsk.codegen.symbolic",
    "symbolic_model": "lbmsk.codegen.symbolic",
    "urdf_string": "lbmsk.codegen.urdf",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
