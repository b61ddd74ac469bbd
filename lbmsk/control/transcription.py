"""The CasADi pieces of a direct-collocation transcription of Eqs. 10-15 (states q, q̇, a).

Everything here is built from the model's one symbolic description -- the RNEA of
:func:`lbmsk.codegen.symbolic.rnea_expr` and Eq. 12 from :func:`lbmsk.codegen.symbolic.mtg_torque_expr`
(:mod:`lbmsk.muscle.equations` bound to CasADi) -- never a second copy of the MTG equations.

Per node (one column of the decision matrix, :data:`NODE_LAYOUT`): q (20), q̇ (20), a (28), q̈ (20),
ȧ (28), r (6 pelvis residuals).

* **Dynamics, implicit** (Eq. 10 with Eq. 12 on the right, no mass-matrix inverse): at every node
  ``RNEA(q, q̇, q̈) - J(q)ᵀ w_ext = [r; τ_MTG(θ, ω, a)]`` (:func:`implicit_dynamics_function`), w_ext
  the prescribed external wrenches (force and moment about the ground origin, in ground, per loaded
  body) and J(q)ᵀ w_ext their generalized forces from the joints' motion subspaces S_i(q) (the same
  spatial algebra as the RNEA). The residual is scaled by the body weight so that IPOPT sees O(1)
  rows. With foot-floor contact (``contact=``, :func:`contact_generalized_forces_expr`) the feet's
  wrenches are functions of (q, q̇) instead (:mod:`lbmsk.dynamics.contact_force`), and measured
  loads, when given, enter only the cost (:func:`ground_reaction_cost_function`).
* **Controls: the activation rates ȧ** (not the excitations u). Eq. 9 switches branch at u = a (an
  ``if_else``, a kink IPOPT handles badly); because Eq. 9 is monotonic in u, u in [0, 1] is the
  same as f(0, a) <= ȧ <= f(1, a) (:func:`lbmsk.control.bounds.activation_rate_limits`), two smooth
  path constraints, and u follows exactly from Eq. 9's inverse
  (:func:`lbmsk.muscle.activation.excitation_from_activation`, decision 11). This is the dynamic
  static optimisation's formulation (:mod:`lbmsk.optimisation.dynamic`) carried into the full
  dynamics.
* **Collocation: trapezoidal** between nodes k and k+1 for q, q̇ and a
  (x_{k+1} - x_k = h/2 (ẋ_k + ẋ_{k+1}), :func:`trapezoidal_defects`). Chosen over Hermite-Simpson
  because the measured ground reactions and the reference are samples at the nodes (Hermite-Simpson
  needs them at interval midpoints too, where they would be interpolated), because every
  constraint then lives at a node (the excitations of Eq. 9's inverse are exact there), and
  because it halves the variables per interval; its second-order accuracy is ample at the 10-20 ms
  node spacing of gait (the synthetic test recovers a simulated motion to a few hundredths of a
  degree). Moco's ``MocoTrack`` offers the same scheme (``transcription_scheme = "trapezoidal"``),
  which the benchmark uses so that both solve the same discretisation.
* **Cost, Eq. 15** (:func:`cost_integrand_function`, weights and scales in :mod:`lbmsk.control.weights`),
  integrated with the trapezoidal rule over the nodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lbmsk.control.bounds import N_MTG, activation_rate_limits
from lbmsk.errors import ExternalLoadsError
from lbmsk.model.coordinates import N_COORDINATES, N_JOINT_COORDINATES

N_RESIDUALS = 6
# (name, rows) of one node's column of decision variables, in order.
NODE_LAYOUT: tuple[tuple[str, int], ...] = (("q", N_COORDINATES), ("qd", N_COORDINATES), ("a", N_MTG),
                                            ("qdd", N_COORDINATES), ("adot", N_MTG), ("r", N_RESIDUALS))
NODE_SIZE = sum(rows for _, rows in NODE_LAYOUT)  # 122
STATE_SIZE = 2 * N_COORDINATES + N_MTG  # q, q̇, a: 68


def node_slices() -> dict[str, slice]:
    """Name -> rows of one node's column (:data:`NODE_LAYOUT`)."""
    out, start = {}, 0
    for name, rows in NODE_LAYOUT:
        out[name] = slice(start, start + rows)
        start += rows
    return out


def loaded_joint_paths(skeleton: Any, bodies: Sequence[str]) -> list[list[int]]:
    """For each body, the indices of the joints between it and ground (the coordinates a wrench on
    it acts on). Raises :class:`~lbmsk.errors.ExternalLoadsError` for a body the skeleton lacks."""

    joint_of_child = {j.child: i for i, j in enumerate(skeleton.joints)}
    parent_of = {j.child: j.parent for j in skeleton.joints}
    paths = []
    for body in bodies:
        if body not in joint_of_child:
            raise ExternalLoadsError(f"external load on unknown body '{body}'")
        path, link = [], body
        while link in joint_of_child:
            path.append(joint_of_child[link])
            link = parent_of[link]
        paths.append(path)
    return paths


def external_generalized_forces_expr(skeleton: Any, q: Any, bodies: Sequence[str], wrench: Any):
    """J(q)ᵀ w (20, 1) SX: the generalized forces (N, N·m) of wrenches on ``bodies``; ``wrench`` a
    (6 len(bodies), 1) column, per body force then moment about the ground origin, in ground.
    Q_i = S_i(q) · (f, n0) summed over the bodies beyond joint i, S_i = (o_i × a_i, a_i) for a
    rotation and (a_i, 0) for a translation (ground frame at the origin, as the RNEA)."""
    # deferred for start-up: lbmsk.codegen.symbolic 33 ms
    from lbmsk.codegen.symbolic import _elements, _kinematics, require_casadi

    cs = require_casadi()
    kin = _kinematics(skeleton, _elements(q, N_COORDINATES, "q"))
    out: list[Any] = [0.0] * N_COORDINATES
    for b, path in enumerate(loaded_joint_paths(skeleton, bodies)):
        f, n0 = wrench[6 * b: 6 * b + 3], wrench[6 * b + 3: 6 * b + 6]
        for i in path:
            linear, angular = kin.S[i]
            term = sum(linear[k] * f[k] + angular[k] * n0[k] for k in range(3) if not (_zero(linear[k]) and _zero(angular[k])))
            out[i] = out[i] + term
    return cs.vertcat(*[cs.SX(x) if isinstance(x, float) else x for x in out])


def _zero(x: Any) -> bool:
    return isinstance(x, float) and x == 0.0


def contact_generalized_forces_expr(skeleton: Any, contact: Any, q: Any, qd: Any):
    """J(q)ᵀ w_contact(q, q̇) (20, 1) SX: the generalized forces of the foot-floor contact wrenches
    (:func:`lbmsk.codegen.contact_expr.contact_wrench_expr`, ``contact`` a
    :class:`lbmsk.dynamics.foot_contact.ContactModel`)."""
    # deferred for start-up: lbmsk.codegen.contact_expr 35 ms
    from lbmsk.codegen.contact_expr import contact_wrench_expr

    return external_generalized_forces_expr(skeleton, q, contact.bodies, contact_wrench_expr(skeleton, contact, q, qd))


def ground_reaction_cost_function(skeleton: Any, contact: Any, weight: float, scale_n: float):
    """CasADi Function ``grf_cost(q, qd, w_measured) -> L``: ``weight`` Σ ((f_contact - f_measured) /
    ``scale_n``)² over the feet's three force components (N), ``w_measured`` (6 per foot, in
    ``contact.bodies`` order: force then moment about the ground origin; the moments are not used)."""
    # deferred for start-up: lbmsk.codegen.contact_expr 35 ms, lbmsk.codegen.symbolic 33 ms
    from lbmsk.codegen.contact_expr import contact_wrench_expr
    from lbmsk.codegen.symbolic import require_casadi

    cs = require_casadi()
    q, qd = cs.SX.sym("q", N_COORDINATES), cs.SX.sym("qd", N_COORDINATES)
    measured = cs.SX.sym("w_measured", 6 * len(contact.bodies))
    error = contact_wrench_expr(skeleton, contact, q, qd) - measured
    forces = [6 * b + k for b in range(len(contact.bodies)) for k in range(3)]
    cost = float(weight) * cs.sumsqr(error[forces] / float(scale_n))
    return cs.Function("grf_cost", [q, qd, measured], [cost], ["q", "qd", "w_measured"], ["L"])


N_LUMBAR_PARAMETERS = 9  # lumbar angles (rad), rates (rad/s), accelerations (rad/s²), 3 each


def implicit_dynamics_function(skeleton: Any, params: Any, bodies: Sequence[str] = (), scale: float = 1.0,
                               lumbar: bool = False, contact: Any = None):
    """CasADi Function ``implicit_dynamics(q, qd, qdd, a, r, w) -> defect`` (20,): Eq. 10 with
    Eq. 12 as the joint forces, (RNEA(q, q̇, q̈) - J(q)ᵀ w - [r; τ_MTG(θ, ω, a)]) / ``scale``
    (N and N·m over ``scale``, e.g. the body weight in N). ``a`` (28,) as ``a.reshape(2, 14)``;
    ``r`` (6,) pelvis residual forces (N, along ground X, Y, Z) and moments (N·m, about the pelvis
    axes); ``w`` (6 len(bodies),) the prescribed wrenches (zero-length without loads).

    ``lumbar``: the upper body moves on the prescribed lumbar joint instead of being welded to the
    pelvis (``skeleton`` must carry it, :func:`lbmsk.codegen.symbolic.lumbar_branch`); the function
    then takes a seventh input ``lumbar`` (9,): the lumbar angles, rates and accelerations
    (:data:`N_LUMBAR_PARAMETERS`), and the RNEA is the pelvis-only skeleton's with the upper body's
    reaction at the LJC added (:func:`lbmsk.codegen.symbolic.rnea_branch_expr`).

    ``contact`` adds the foot-floor contact wrenches, functions of (q, q̇)
    (:func:`contact_generalized_forces_expr`)."""
    # deferred for start-up: lbmsk.codegen.symbolic 33 ms
    from lbmsk.codegen.symbolic import lumbar_branch, mtg_torque_expr, require_casadi, rnea_branch_expr, rnea_expr

    cs = require_casadi()
    q, qd, qdd = (cs.SX.sym(name, N_COORDINATES) for name in ("q", "qd", "qdd"))
    a = cs.SX.sym("a", N_MTG)
    r = cs.SX.sym("r", N_RESIDUALS)
    w = cs.SX.sym("w", 6 * len(bodies))
    m = N_JOINT_COORDINATES
    inputs, names = [q, qd, qdd, a, r, w], ["q", "qd", "qdd", "a", "r", "w"]
    if lumbar:
        own, branch = lumbar_branch(skeleton)
        p = cs.SX.sym("lumbar", N_LUMBAR_PARAMETERS)
        inverse, _ = rnea_branch_expr(own, branch, q, qd, qdd, p[0:3], p[3:6], p[6:9])
        inputs.append(p)
        names.append("lumbar")
    else:
        inverse = rnea_expr(skeleton, q, qd, qdd)
    if bodies:
        # the loads act on the legs' bodies: the same Jacobian with or without the branch
        inverse = inverse - external_generalized_forces_expr(skeleton, q, bodies, w)
    if contact is not None:
        inverse = inverse - contact_generalized_forces_expr(skeleton, contact, q, qd)
    tau_mtg = mtg_torque_expr(params, q[6:], qd[6:], a[:m], a[m:])
    defect = (inverse - cs.vertcat(r, tau_mtg)) / float(scale)
    return cs.Function("implicit_dynamics", inputs, [defect], names, ["defect"])


def lumbar_moment_function(skeleton: Any):
    """CasADi Function ``lumbar(q, qd, qdd, lumbar) -> (moments (3,), wrench (6,))``: the generalized
    forces of the prescribed lumbar rotations (N·m, extension, bending, rotation: the torque an ideal
    actuator at each gives to move the upper body as prescribed) and the upper body's wrench at the
    LJC (force N, moment N·m about the LJC, pelvis frame; what the pelvis gives it), for ``lumbar``
    (9,) as :func:`implicit_dynamics_function` takes it."""
    # deferred for start-up: lbmsk.codegen.symbolic 33 ms
    from lbmsk.codegen.symbolic import branch_wrench_expr, lumbar_branch, require_casadi, rnea_branch_expr

    cs = require_casadi()
    own, branch = lumbar_branch(skeleton)
    q, qd, qdd = (cs.SX.sym(name, N_COORDINATES) for name in ("q", "qd", "qdd"))
    p = cs.SX.sym("lumbar", N_LUMBAR_PARAMETERS)
    _, moments = rnea_branch_expr(own, branch, q, qd, qdd, p[0:3], p[3:6], p[6:9])
    wrench = branch_wrench_expr(own, branch, q, qd, qdd, p[0:3], p[3:6], p[6:9])
    return cs.Function("lumbar", [q, qd, qdd, p], [moments, wrench], ["q", "qd", "qdd", "lumbar"], ["moments", "wrench"])


def mtg_torque_function(params: Any):
    """CasADi Function ``mtg(q, qd, a) -> (tau (14,), per_mtg (28,))``: Eq. 12's joint torques (N·m,
    passive included) and the 28 active MTG torques a C (N·m, "+" MTGs first)."""
    # deferred for start-up: lbmsk.codegen.symbolic 33 ms
    from lbmsk.codegen.symbolic import mtg_torque_expr, require_casadi

    cs = require_casadi()
    m = N_JOINT_COORDINATES
    q, qd, a = cs.SX.sym("q", N_COORDINATES), cs.SX.sym("qd", N_COORDINATES), cs.SX.sym("a", N_MTG)
    zeros = cs.SX.zeros(m)
    tau = mtg_torque_expr(params, q[6:], qd[6:], a[:m], a[m:])
    passive = mtg_torque_expr(params, q[6:], qd[6:], zeros, zeros)
    pos = mtg_torque_expr(params, q[6:], qd[6:], a[:m], zeros) - passive
    neg = mtg_torque_expr(params, q[6:], qd[6:], zeros, a[m:]) - passive
    return cs.Function("mtg", [q, qd, a], [tau, cs.vertcat(pos, neg)], ["q", "qd", "a"], ["tau", "per_mtg"])


def rate_constraints_expr(a: Any, adot: Any, t_act: float, t_deact: float):
    """Eq. 9 as two path constraints >= 0 (56 rows, times t_act so O(1)): ȧ - f(0, a) and
    f(1, a) - ȧ, i.e. an excitation in [0, 1] exists that gives this ȧ (module doc)."""
    # deferred for start-up: lbmsk.codegen.symbolic 33 ms
    from lbmsk.codegen.symbolic import require_casadi

    cs = require_casadi()
    fall, rise = activation_rate_limits(a, t_act, t_deact)
    return cs.vertcat(adot - fall, rise - adot) * float(t_act)


def cost_integrand_function(weights: Any, body_weight_n: float):
    """CasADi Function ``eq15(q, qd, a, adot, r, q_ref, qd_ref) -> L``: Eq. 15's integrand with
    the scales of :mod:`lbmsk.control.weights` (the cost is (1/T) ∫ L dt)."""
    # deferred for start-up: lbmsk.codegen.symbolic 33 ms, lbmsk.control.weights 2 ms
    from lbmsk.codegen.symbolic import require_casadi
    from lbmsk.control.weights import ACTIVATION_RATE_SCALE_S, coordinate_scales, residual_scales, velocity_scales

    cs = require_casadi()
    q, qd, q_ref, qd_ref = (cs.SX.sym(name, N_COORDINATES) for name in ("q", "qd", "q_ref", "qd_ref"))
    a, adot, r = cs.SX.sym("a", N_MTG), cs.SX.sym("adot", N_MTG), cs.SX.sym("r", N_RESIDUALS)
    w_q = cs.DM(np.asarray(weights.tracking) / coordinate_scales() ** 2)
    w_v = cs.DM(np.asarray(weights.velocity) / velocity_scales() ** 2)
    w_r = cs.DM(weights.residual / residual_scales(body_weight_n) ** 2)
    integrand = (cs.dot(w_q, (q - q_ref) ** 2) + cs.dot(w_v, (qd - qd_ref) ** 2)
                 + weights.activation * cs.sumsqr(a) + weights.activation_rate * ACTIVATION_RATE_SCALE_S ** 2 * cs.sumsqr(adot)
                 + cs.dot(w_r, r ** 2))
    return cs.Function("eq15", [q, qd, a, adot, r, q_ref, qd_ref], [integrand],
                       ["q", "qd", "a", "adot", "r", "q_ref", "qd_ref"], ["L"])


def trapezoidal_defects(x: Any, xdot: Any, h: float):
    """x_{k+1} - x_k - h/2 (ẋ_k + ẋ_{k+1}) for columns k = 0..N-1 of (rows, N+1) matrices (CasADi
    or numpy), divided by h so that the rows are rates (O(ẋ))."""
    return (x[:, 1:] - x[:, :-1]) / h - 0.5 * (xdot[:, 1:] + xdot[:, :-1])


def trapezoidal_weights(n_nodes: int, h: float) -> np.ndarray:
    """Quadrature weights (N+1,) of the trapezoidal rule on a uniform mesh of step h (s)."""
    w = np.full(n_nodes, h)
    w[0] = w[-1] = 0.5 * h
    return w
