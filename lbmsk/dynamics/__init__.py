"""Inverse and forward dynamics (stage 5): motion and loads to generalized forces frame by frame
(:mod:`.inverse`, RNEA with external wrenches), the paper's four forward levels integrated in time
(:mod:`.forward`, :mod:`.integrators`, inputs in :mod:`.signals`, :mod:`.simulation_inputs`,
:mod:`.prescribed_loads`), analytic derivatives (:mod:`.derivatives`), energy (:mod:`.energy`) and
range-of-motion exits (:mod:`.range_of_motion`), the upper body on a prescribed lumbar joint
(:mod:`.trunk`); the ground reactions checked against the body and the motion before any of it
(:mod:`.load_plausibility`); foot-floor contact (:mod:`.contact_force`, the smooth sphere-floor force
for numpy and CasADi; :mod:`.foot_contact`, the spheres on the feet; :mod:`.ground_reactions`,
OpenSim's GRF columns). Forces in N, moments in N·m, ground frame."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "ContactModel": "lbmsk.dynamics.foot_contact",
    "ContactParameters": "lbmsk.dynamics.contact_force",
    "model_contact": "lbmsk.dynamics.foot_contact",
    "sphere_floor_forces": "lbmsk.dynamics.contact_force",
    "ExternalWrench": "lbmsk.dynamics.inverse",
    "ForwardDynamics": "lbmsk.dynamics.forward",
    "Integrator": "lbmsk.dynamics.integrators",
    "LoadPlausibility": "lbmsk.dynamics.load_plausibility",
    "LumbarDynamics": "lbmsk.dynamics.trunk",
    "InverseDynamicsResult": "lbmsk.dynamics.inverse",
    "PrescribedLoads": "lbmsk.dynamics.prescribed_loads",
    "Signal": "lbmsk.dynamics.signals",
    "SimulationResult": "lbmsk.dynamics.forward",
    "check_load_plausibility": "lbmsk.dynamics.load_plausibility",
    "inverse_dynamics": "lbmsk.dynamics.inverse",
    "lumbar_dynamics": "lbmsk.dynamics.trunk",
    "residual_figures": "lbmsk.dynamics.residual_report",
    "residual_line": "lbmsk.dynamics.residual_report",
    "simulate": "lbmsk.dynamics.forward",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
