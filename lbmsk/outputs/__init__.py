"""Writers of lbmsk's results, one module per kind of result (inverse dynamics, static optimisation,
inverse kinematics, simulation, tracking, ground reactions, NMPC, strength, dynamometer, URDF) and the provenance
header they share. Computations return result objects; only this package (and the file formats in
:mod:`lbmsk.io` it uses) writes files. Nothing below this layer imports it."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "motion_table": "lbmsk.outputs.motion_table",
    "provenance_header": "lbmsk.outputs.provenance",
    "write_dynamometer_report": "lbmsk.outputs.dynamometer",
    "write_grf": "lbmsk.outputs.grf",
    "write_inverse_dynamics": "lbmsk.outputs.inverse_dynamics",
    "write_inverse_kinematics": "lbmsk.outputs.inverse_kinematics",
    "write_nmpc": "lbmsk.outputs.nmpc",
    "write_simulation": "lbmsk.outputs.simulation",
    "write_static_optimization": "lbmsk.outputs.static_optimisation",
    "write_strength_report": "lbmsk.outputs.strength",
    "write_tracking": "lbmsk.outputs.tracking",
    "write_urdf": "lbmsk.outputs.urdf",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
