"""Analytic derivatives of the equations of motion and of the MTG joint torque (Eq. 12).

Rigid-body dynamics, through Pinocchio's analytic derivatives (Carpentier & Mansard 2018):

* :func:`rnea_derivatives` -- inverse dynamics τ = ID(q, q̇, q̈) = M(q) q̈ + C(q, q̇) q̇ + g(q)
  (``computeRNEADerivatives``): ∂τ/∂q, ∂τ/∂q̇, ∂τ/∂q̈ (= M, returned full and symmetric).
* :func:`aba_derivatives` -- forward dynamics q̈ = FD(q, q̇, τ) (``computeABADerivatives``):
  ∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂τ (= M⁻¹, full and symmetric).

Every array is in lbmsk's coordinate order (:data:`lbmsk.model.coordinates.COORDINATE_NAMES`), rows the
output and columns the input: ``J[i, j] = ∂out_i / ∂in_j``. All 20 joints are 1-DoF revolute or
prismatic, so q and q̇ have the same size and the tangent-space derivative Pinocchio returns for
q is the ordinary partial derivative. Units: N or N·m per m, rad, m/s, rad/s, ... as the
coordinates; q̈ in m/s² or rad/s². The arrays returned are fresh copies (Pinocchio's own live in
its Data and are overwritten by the next call).

The MTG torque of Eq. 12 (:func:`lbmsk.muscle.torques.joint_torque`), τ = a+ C+ + a- C- + τp with
C± = τω±(ω) τθ±(θ) τ0±, couples no joints: each of the 14 joint torques depends only on its own
θ, ω and a±, so its Jacobians are diagonal and :func:`mtg_torque_derivatives` returns their
diagonals, shape (..., 14), in closed form: the derivative of each equation is written once,
next to it, in :mod:`lbmsk.muscle.equations` (one-sided at the kinks, as documented there), and
Eq. 12, linear in a± and in each factor of C±, combines them::

    ∂τ/∂θ = Σ± a± τ0± τω± ∂τθ±/∂θ + ∂τp/∂θ,   ∂τ/∂ω = Σ± a± τ0± τθ± ∂τω±/∂ω - c,   ∂τ/∂a± = C±
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from lbmsk.model.coordinates import COORDINATE_NAMES, N_COORDINATES
from lbmsk.muscle import equations as E
from lbmsk.muscle.parameters import MTGParameters
from lbmsk.muscle.torques import eq12_terms, joint_array, per_mtg


class RNEADerivatives(NamedTuple):
    """Partial derivatives of inverse dynamics τ(q, q̇, q̈), each (20, 20), lbmsk coordinate order."""

    dtau_dq: np.ndarray
    dtau_dv: np.ndarray
    dtau_da: np.ndarray  # = M(q), full and symmetric


class ABADerivatives(NamedTuple):
    """Partial derivatives of forward dynamics q̈(q, q̇, τ), each (20, 20), lbmsk coordinate order."""

    dqdd_dq: np.ndarray
    dqdd_dv: np.ndarray
    dqdd_dtau: np.ndarray  # = M(q)⁻¹, full and symmetric


def _permutation(pin_model: pin.Model) -> np.ndarray:
    """perm[i] = Pinocchio's q/v index of lbmsk coordinate i (the identity for lbmsk's own models)."""
    perm = np.empty(N_COORDINATES, dtype=int)
    for i, name in enumerate(COORDINATE_NAMES):
        if not pin_model.existJointName(name):
            raise ValueError(f"the Pinocchio model has no joint '{name}'")
        joint = pin_model.joints[pin_model.getJointId(name)]
        if joint.nq != 1 or joint.nv != 1:
            raise ValueError(f"joint '{name}' is not 1-DoF")
        perm[i] = joint.idx_v
    if pin_model.nv != N_COORDINATES or sorted(perm) != list(range(N_COORDINATES)):
        raise ValueError(f"the Pinocchio model must have exactly the {N_COORDINATES} lbmsk coordinates")
    return perm


class _Ordering:
    """Maps between lbmsk's coordinate order and a Pinocchio model's q/v order."""

    def __init__(self, pin_model: pin.Model):
        self.perm = _permutation(pin_model)
        self.identity = bool(np.all(self.perm == np.arange(N_COORDINATES)))

    def to_pin(self, x: Any) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (N_COORDINATES,):
            raise ValueError(f"expected a vector of {N_COORDINATES} values in coordinate order, got shape {x.shape}")
        if self.identity:
            return x
        out = np.empty(N_COORDINATES)
        out[self.perm] = x
        return out

    def from_pin(self, x: np.ndarray) -> np.ndarray:
        return np.array(x, dtype=float) if self.identity else np.asarray(x)[self.perm]

    def matrix(self, m: np.ndarray) -> np.ndarray:
        return np.array(m, dtype=float) if self.identity else np.asarray(m)[np.ix_(self.perm, self.perm)]


def _symmetric(m: np.ndarray) -> np.ndarray:
    """The full symmetric matrix from its upper triangle (Pinocchio fills at least that)."""
    return np.triu(m) + np.triu(m, 1).T


def _pin_of(model: Any) -> tuple[pin.Model, pin.Data]:
    """(pin.Model, pin.Data) from an :class:`lbmsk.model.multibody.Model` or a (model, data) pair."""
    if hasattr(model, "pin_model"):
        return model.pin_model, model.pin_data
    pin_model, pin_data = model
    return pin_model, pin_data


_ORDERINGS: dict[int, tuple[pin.Model, _Ordering]] = {}


def _ordering(pin_model: pin.Model) -> _Ordering:
    key = id(pin_model)
    cached = _ORDERINGS.get(key)
    if cached is None or cached[0] is not pin_model:
        if len(_ORDERINGS) >= 16:  # a small cache: it keeps its models alive
            _ORDERINGS.clear()
        cached = (pin_model, _Ordering(pin_model))
        _ORDERINGS[key] = cached
    return cached[1]


def _fext(fext: Sequence[pin.Force] | None, pin_model: pin.Model):
    if fext is None:
        return None
    if len(fext) != pin_model.njoints:
        raise ValueError(f"fext must hold one pin.Force per joint ({pin_model.njoints}), got {len(fext)}")
    vec = pin.StdVec_Force()
    for force in fext:
        vec.append(force)
    return vec


def rnea_derivatives(model: Any, q: Any, v: Any, a: Any, fext: Sequence[pin.Force] | None = None) -> RNEADerivatives:
    """∂τ/∂q, ∂τ/∂q̇, ∂τ/∂q̈ of inverse dynamics at one state (Pinocchio ``computeRNEADerivatives``).

    ``model`` is an :class:`lbmsk.model.multibody.Model` (or a ``(pin.Model, pin.Data)`` pair with joints
    named after the coordinates); q, v, a are (20,) in coordinate order; ``fext`` as for
    :meth:`lbmsk.model.multibody.Model.rnea` (one ``pin.Force`` per Pinocchio joint, in the joint frames,
    held fixed in those frames while q varies)."""
    pin_model, pin_data = _pin_of(model)
    order = _ordering(pin_model)
    args = [order.to_pin(q), order.to_pin(v), order.to_pin(a)]
    forces = _fext(fext, pin_model)
    if forces is not None:
        args.append(forces)
    dq, dv, da = pin.computeRNEADerivatives(pin_model, pin_data, *args)
    return RNEADerivatives(order.matrix(dq), order.matrix(dv), order.matrix(_symmetric(da)))


def aba_derivatives(model: Any, q: Any, v: Any, tau: Any, fext: Sequence[pin.Force] | None = None) -> ABADerivatives:
    """∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂τ of forward dynamics at one state (Pinocchio ``computeABADerivatives``).

    Arguments as for :func:`rnea_derivatives`, with the generalized forces ``tau`` (N, N·m)
    instead of the accelerations."""
    pin_model, pin_data = _pin_of(model)
    order = _ordering(pin_model)
    args = [order.to_pin(q), order.to_pin(v), order.to_pin(tau)]
    forces = _fext(fext, pin_model)
    if forces is not None:
        args.append(forces)
    dq, dv, dtau = pin.computeABADerivatives(pin_model, pin_data, *args)
    return ABADerivatives(order.matrix(dq), order.matrix(dv), order.matrix(_symmetric(dtau)))


def forward_dynamics_state_jacobian(model: Any, q: Any, v: Any, tau: Any) -> np.ndarray:
    """The (40, 40) Jacobian of ẋ = (q̇, q̈(q, q̇, τ)) with respect to x = (q, q̇), for
    linearisation or implicit integrators: [[0, I], [∂q̈/∂q, ∂q̈/∂q̇]]."""
    d = aba_derivatives(model, q, v, tau)
    n = N_COORDINATES
    out = np.zeros((2 * n, 2 * n))
    out[:n, n:] = np.eye(n)
    out[n:, :n] = d.dqdd_dq
    out[n:, n:] = d.dqdd_dv
    return out


# --------------------------------------------------------------------------------------------
# MTG torque (Eq. 12), closed form
# --------------------------------------------------------------------------------------------


class MTGDerivatives(NamedTuple):
    """Eq. 12 joint torque and its derivatives at frames (...): joint arrays (..., 14), per-MTG
    arrays (2, ..., 14) (index 0 the "+" MTG). The Jacobians of τ are diagonal; these are their
    diagonals: ∂τ_j/∂θ_j etc."""

    torque: np.ndarray  # τ, N·m
    dtau_dtheta: np.ndarray  # N·m/rad
    dtau_domega: np.ndarray  # N·m·s/rad
    dtau_da: np.ndarray  # (2, ..., 14) = C± (N·m): ∂τ/∂a+ and ∂τ/∂a-
    tau_theta: np.ndarray  # (2, ..., 14) τθ±
    dtau_theta_dtheta: np.ndarray  # (2, ..., 14) 1/rad
    tau_omega: np.ndarray  # (2, ..., 14) τω±
    dtau_omega_domega: np.ndarray  # (2, ..., 14) s/rad
    passive: np.ndarray  # τp, N·m
    dpassive_dtheta: np.ndarray  # N·m/rad
    dpassive_domega: np.ndarray  # N·m·s/rad (= -c)


def torque_angle_derivative(params: MTGParameters, theta: Any) -> tuple[np.ndarray, np.ndarray]:
    """(τθ±, ∂τθ±/∂θ) of Eq. 7, each (2, ..., 14)."""
    theta = joint_array(theta, "theta")
    p = [per_mtg(c, theta.ndim) for c in params.coefficients.angle]
    return E.torque_angle(theta, *p), E.torque_angle_derivative(theta, *p)


def torque_velocity_derivative(params: MTGParameters, omega: Any) -> tuple[np.ndarray, np.ndarray]:
    """(τω±, ∂τω±/∂ω) of Eq. 8 (intended form, branch-free evaluation), each (2, ..., 14)."""
    omega = joint_array(omega, "omega")
    c = [per_mtg(v, omega.ndim) for v in params.coefficients.velocity]
    return E.torque_velocity(omega, *c), E.torque_velocity_derivative(omega, *c)


def passive_torque_derivative(params: MTGParameters, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(τp, ∂τp/∂θ, ∂τp/∂ω) of Eq. 5, each (..., 14)."""
    theta = joint_array(theta, "theta")
    omega = joint_array(omega, "omega")
    low_gain, low_offset, high_gain, high_offset, damping = params.coefficients.passive
    tau = E.passive_torque(theta, omega, low_gain, low_offset, high_gain, high_offset, damping)
    dtheta = np.broadcast_to(E.passive_torque_dtheta(theta, low_gain, low_offset, high_gain, high_offset), tau.shape)
    domega = np.broadcast_to(-damping, tau.shape).copy()
    return tau, dtheta, domega


def mtg_torque_derivatives(params: MTGParameters, a_pos: Any, a_neg: Any, theta: Any, omega: Any) -> MTGDerivatives:
    """Eq. 12 joint torque (:func:`lbmsk.muscle.equations.mtg_joint_torque`, the one composition) and
    the derivative of Eq. 12 with respect to θ, ω and a± at frames (...): a_pos, a_neg, θ (rad),
    ω (rad/s) are (..., 14)."""
    theta = joint_array(theta, "theta")
    omega = joint_array(omega, "omega")
    shape = np.broadcast_shapes(theta.shape, omega.shape, np.shape(a_pos), np.shape(a_neg))
    theta, omega = np.broadcast_to(theta, shape), np.broadcast_to(omega, shape)
    a_pos, a_neg = np.broadcast_to(np.asarray(a_pos, float), shape), np.broadcast_to(np.asarray(a_neg, float), shape)
    # Eq. 12 itself: τ, C±, τθ±, τω±, τp from the composition.
    pos, neg, passive, torque = eq12_terms(params.coefficients, theta, omega, (a_pos, a_neg))
    t_th, t_om, capacity = (np.stack([pos[i], neg[i]]) for i in range(3))
    # The derivative of Eq. 12: each equation's own derivative (lbmsk.muscle.equations), combined
    # by the product rule. Eq. 12 is linear in a± and in each factor of C±, so
    # ∂τ/∂θ = Σ± a± (τω± ∂τθ±/∂θ τ0±) + ∂τp/∂θ, ∂τ/∂ω = Σ± a± (τθ± ∂τω±/∂ω τ0±) + ∂τp/∂ω, ∂τ/∂a± = C±.
    tau0 = per_mtg(params.coefficients.tau0, len(shape))
    dt_th = E.torque_angle_derivative(theta, *(per_mtg(c, theta.ndim) for c in params.coefficients.angle))
    dt_om = E.torque_velocity_derivative(omega, *(per_mtg(v, omega.ndim) for v in params.coefficients.velocity))
    low_gain, low_offset, high_gain, high_offset, damping = params.coefficients.passive
    dp_dth = np.broadcast_to(E.passive_torque_dtheta(theta, low_gain, low_offset, high_gain, high_offset), shape)
    dp_dom = np.broadcast_to(-damping, shape).copy()
    dcap_dtheta = E.capacity(dt_th, t_om, tau0)
    dcap_domega = E.capacity(t_th, dt_om, tau0)
    dtau_dtheta = a_pos * dcap_dtheta[0] + a_neg * dcap_dtheta[1] + dp_dth
    dtau_domega = a_pos * dcap_domega[0] + a_neg * dcap_domega[1] + dp_dom
    return MTGDerivatives(torque, dtau_dtheta, dtau_domega, capacity, t_th, dt_th, t_om, dt_om, passive, dp_dth, dp_dom)
