"""The foot-floor contact wrenches as CasADi expressions of (q, q̇), for the tracking NLP (and a
predictive one): the symbolic kinematics of :func:`lbmsk.codegen.symbolic._kinematics` (the RNEA's)
feed :func:`lbmsk.dynamics.contact_force.sphere_floor_forces`, the one formula numpy also uses."""

from __future__ import annotations

from typing import Any

from lbmsk.codegen.symbolic import _elements, _kinematics, require_casadi
from lbmsk.dynamics.contact_force import ArrayOps, sphere_floor_forces, wrenches_about_origin
from lbmsk.model.coordinates import N_COORDINATES


def contact_wrench_expr(skeleton: Any, contact: Any, q: Any, qd: Any):
    """(6 len(contact.bodies), 1) SX: per body (``contact.bodies`` order) the contact force (N) and
    its moment about the ground origin (N·m), in ground -- the layout of the tracking NLP's external
    wrenches (:func:`lbmsk.control.transcription.external_generalized_forces_expr`). ``contact`` a
    :class:`lbmsk.dynamics.foot_contact.ContactModel`; ``q``, ``qd`` SX columns of 20."""
    cs = require_casadi()
    ops = ArrayOps.casadi(cs)
    kin = _kinematics(skeleton, _elements(q, N_COORDINATES, "q"))
    speeds = _elements(qd, N_COORDINATES, "qd")
    joint_of = {j.child: i for i, j in enumerate(skeleton.joints)}
    columns: dict[str, list[Any]] = {"centre": [], "velocity": [], "omega": []}
    for s in range(contact.n_spheres):
        body = contact.bodies[int(contact.body_index[s])]
        i = joint_of[body]
        # the body's spatial velocity (v0, ω) = Σ S_j q̇_j over the joints from ground to it
        v0, w = cs.SX.zeros(3), cs.SX.zeros(3)
        j = i
        while j >= 0:
            linear, angular = kin.S[j]
            v0 += cs.vertcat(*[cs.SX(x) if isinstance(x, float) else x for x in linear]) * speeds[j]
            w += cs.vertcat(*[cs.SX(x) if isinstance(x, float) else x for x in angular]) * speeds[j]
            j = kin.parent[j]
        R = cs.vertcat(*[cs.horzcat(*[cs.SX(x) if isinstance(x, float) else x for x in row]) for row in kin.rot[i]])
        p = cs.vertcat(*[cs.SX(x) if isinstance(x, float) else x for x in kin.pos[i]])
        centre = p + cs.mtimes(R, cs.DM(contact.centres[:, s]))
        columns["centre"].append(centre)
        columns["velocity"].append(v0 + cs.cross(w, centre))
        columns["omega"].append(w)
    centre, velocity, omega = (cs.horzcat(*columns[k]) for k in ("centre", "velocity", "omega"))
    force, point = sphere_floor_forces(ops, centre, velocity, omega, contact.radii, contact.parameters)
    per_sphere = wrenches_about_origin(ops, force, point)  # (6, n)
    per_body = cs.mtimes(per_sphere, cs.DM(contact.membership()))  # (6, bodies)
    return cs.vec(per_body)


def contact_wrench_function(skeleton: Any, contact: Any):
    """CasADi Function ``contact(q, qd) -> w`` (6 per body) of :func:`contact_wrench_expr`."""
    cs = require_casadi()
    q, qd = cs.SX.sym("q", N_COORDINATES), cs.SX.sym("qd", N_COORDINATES)
    return cs.Function("contact", [q, qd], [contact_wrench_expr(skeleton, contact, q, qd)], ["q", "qd"], ["w"])
