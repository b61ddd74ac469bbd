"""lbmsk.dynamics.derivatives: Pinocchio's analytic ID/FD derivatives and the closed-form MTG derivatives
against central finite differences, to 1e-6 relative: |J - J_fd| <= 1e-6 max(|J|, 1) entry by entry.

Steps: the rigid-body Jacobians use the fourth-order central stencil with h = 1e-3 max(|x|, 1)
(truncation ~h^4, round-off ~1e-16 |q̈| / h: both far below 1e-6 even where M⁻¹ makes q̈ large;
the second-order stencil at h = 1e-5 also passes, with a round-off-limited margin of only ~4x on
∂q̈/∂q̇). The MTG derivatives, whose kinks are close together, use the second-order stencil with
h = 1e-5 max(|x|, 1) at states kept away from the kinks.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lbmsk.dynamics.derivatives import (
    aba_derivatives,
    forward_dynamics_state_jacobian,
    mtg_torque_derivatives,
    passive_torque_derivative,
    rnea_derivatives,
    torque_angle_derivative,
    torque_velocity_derivative,
)
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import capacities, joint_torque, passive_torque, torque_angle, torque_velocity

H = 1e-5  # second-order stencil (MTG)
H4 = 1e-3  # fourth-order stencil (rigid-body dynamics)
RTOL = 1e-6
N_STATES = 6


def central_difference(f, x: np.ndarray, h: float = H4) -> np.ndarray:
    """(len(f(x)), len(x)) Jacobian by the fourth-order central difference
    (f(x-2s) - 8 f(x-s) + 8 f(x+s) - f(x+2s)) / 12s with step s = h max(|x_j|, 1)."""
    columns = []
    for j in range(x.size):
        step = h * max(1.0, abs(x[j]))
        e = np.zeros_like(x)
        e[j] = step
        columns.append((f(x - 2 * e) - 8.0 * f(x - e) + 8.0 * f(x + e) - f(x + 2 * e)) / (12.0 * step))
    return np.array(columns).T


def relative_error(analytic: np.ndarray, numeric: np.ndarray) -> float:
    return float(np.max(np.abs(analytic - numeric) / np.maximum(np.abs(analytic), 1.0)))


@pytest.fixture(scope="module")
def models(male, female):
    return {"male": build_model(male), "female": build_model(female)}


def random_states(seed: int, n: int = N_STATES):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-1.2, 1.2, 17)])
        yield q, rng.uniform(-4.0, 4.0, 20), rng.uniform(-20.0, 20.0, 20)


@pytest.mark.parametrize("sex", ["male", "female"])
def test_rnea_derivatives_match_finite_differences(models, sex):
    model = models[sex]
    worst = 0.0
    for q, v, a in random_states(1 if sex == "male" else 2):
        d = rnea_derivatives(model, q, v, a)
        checks = [(d.dtau_dq, central_difference(lambda x, v=v, a=a: model.rnea(x, v, a), q)),
                  (d.dtau_dv, central_difference(lambda x, q=q, a=a: model.rnea(q, x, a), v)),
                  (d.dtau_da, central_difference(lambda x, q=q, v=v: model.rnea(q, v, x), a))]
        for analytic, numeric in checks:
            assert analytic.shape == (20, 20)
            worst = max(worst, relative_error(analytic, numeric))
        np.testing.assert_allclose(d.dtau_da, model.mass_matrix(q), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(d.dtau_da, d.dtau_da.T)
    assert worst <= RTOL, worst


@pytest.mark.parametrize("sex", ["male", "female"])
def test_aba_derivatives_match_finite_differences(models, sex):
    model = models[sex]
    worst = 0.0
    for q, v, a in random_states(3 if sex == "male" else 4):
        tau = model.rnea(q, v, a)
        d = aba_derivatives(model, q, v, tau)
        checks = [(d.dqdd_dq, central_difference(lambda x, v=v, tau=tau: model.aba(x, v, tau), q)),
                  (d.dqdd_dv, central_difference(lambda x, q=q, tau=tau: model.aba(q, x, tau), v)),
                  (d.dqdd_dtau, central_difference(lambda x, q=q, v=v: model.aba(q, v, x), tau))]
        for analytic, numeric in checks:
            worst = max(worst, relative_error(analytic, numeric))
        np.testing.assert_allclose(d.dqdd_dtau @ model.mass_matrix(q), np.eye(20), atol=1e-9)
    assert worst <= RTOL, worst


def test_derivatives_with_external_forces(models):
    """fext (held fixed in the joint frames) enters both derivative sets."""
    model = models["male"]
    pm = model.pin_model
    fext = [pin.Force.Zero() for _ in range(pm.njoints)]
    fext[model.body_joint["foot_r"]] = pin.Force(np.array([20.0, 400.0, -10.0]), np.array([3.0, -2.0, 5.0]))
    q, v, a = next(random_states(5, 1))
    d = rnea_derivatives(model, q, v, a, fext)
    assert relative_error(d.dtau_dq, central_difference(lambda x: model.rnea(x, v, a, fext), q)) <= RTOL
    tau = model.rnea(q, v, a, fext)
    e = aba_derivatives(model, q, v, tau, fext)
    assert relative_error(e.dqdd_dq, central_difference(lambda x: model.aba(x, v, tau, fext), q)) <= RTOL
    np.testing.assert_allclose(model.aba(q, v, tau, fext), a, atol=1e-8)
    with pytest.raises(ValueError, match="one pin.Force per joint"):
        rnea_derivatives(model, q, v, a, fext[:3])


def test_derivatives_are_copies_and_state_jacobian(models):
    model = models["male"]
    q, v, a = next(random_states(6, 1))
    first = rnea_derivatives(model, q, v, a)
    snapshot = first.dtau_dq.copy()
    rnea_derivatives(model, -q, v, a)  # overwrites Pinocchio's Data, not our arrays
    np.testing.assert_array_equal(first.dtau_dq, snapshot)
    tau = model.rnea(q, v, a)
    jac = forward_dynamics_state_jacobian(model, q, v, tau)

    def xdot(x):
        return np.concatenate([x[20:], model.aba(x[:20], x[20:], tau)])

    assert relative_error(jac, central_difference(xdot, np.concatenate([q, v]))) <= RTOL
    with pytest.raises(ValueError, match="20 values"):
        rnea_derivatives(model, q[:5], v, a)


# -- MTG (Eq. 12), closed form ------------------------------------------------------------------


def mtg_states(params, seed: int, n: int = 400, margin: float = 1e-3):
    """Random (θ, ω, a+, a-) frames within the ROM, with every frame closer than ``margin`` to a
    kink (ramp zero, ω = 0, v = |ωmax|) moved away from it."""
    rng = np.random.default_rng(seed)
    span = params.theta_max - params.theta_min
    theta = params.theta_min - 0.1 * span + 1.2 * span * rng.random((n, 14))
    omega = rng.uniform(-1.3, 1.3, (n, 14)) * params.omega_max.max(axis=0)
    omega = np.where(np.abs(omega) < margin, margin * 10, omega)
    for d, sign in ((0, 1.0), (1, -1.0)):
        near = np.abs(sign * omega - params.omega_max[d]) < margin * params.omega_max[d]
        omega = np.where(near, omega * 0.98, omega)
        p = params.poly[d]
        poly = (p[:, 2] * theta + p[:, 1]) * theta + p[:, 0]
        theta = np.where(np.abs(poly) < margin, theta + 10 * margin, theta)
    return theta, omega, rng.random((n, 14)), rng.random((n, 14))


def diagonal_difference(f, x: np.ndarray, h: float = H) -> np.ndarray:
    """Central differences of an elementwise map (each output depends on its own input only)."""
    step = h * np.maximum(1.0, np.abs(x))
    return (f(x + step) - f(x - step)) / (2.0 * step)


@pytest.mark.parametrize("sex", ["male", "female"])
def test_mtg_derivatives_match_finite_differences(male, female, sex):
    params = mtg_parameters(male if sex == "male" else female)
    theta, omega, a_pos, a_neg = mtg_states(params, 7 if sex == "male" else 8)
    d = mtg_torque_derivatives(params, a_pos, a_neg, theta, omega)
    np.testing.assert_allclose(d.torque, joint_torque(params, a_pos, a_neg, theta, omega), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(d.dtau_da, capacities(params, theta, omega), rtol=1e-13, atol=1e-12)
    checks = [
        (d.dtau_dtheta, diagonal_difference(lambda x: joint_torque(params, a_pos, a_neg, x, omega), theta)),
        (d.dtau_domega, diagonal_difference(lambda x: joint_torque(params, a_pos, a_neg, theta, x), omega)),
        (d.dtau_da[0], diagonal_difference(lambda x: joint_torque(params, x, a_neg, theta, omega), a_pos)),
        (d.dtau_da[1], diagonal_difference(lambda x: joint_torque(params, a_pos, x, theta, omega), a_neg)),
        (d.dtau_theta_dtheta, diagonal_difference(lambda x: torque_angle(params, x), theta)),
        (d.dtau_omega_domega, diagonal_difference(lambda x: torque_velocity(params, x), omega)),
        (d.dpassive_dtheta, diagonal_difference(lambda x: passive_torque(params, x, omega), theta)),
        (d.dpassive_domega, diagonal_difference(lambda x: passive_torque(params, theta, x), omega)),
    ]
    for analytic, numeric in checks:
        assert relative_error(analytic, numeric) <= RTOL
    # the states cover every branch: ramp on and off, concentric, eccentric, too fast
    assert (d.tau_theta == 0).any() and (d.tau_theta > 0).any()
    assert (d.tau_omega == 0).any() and (d.tau_omega > 1).any() and ((d.tau_omega > 0) & (d.tau_omega < 1)).any()


def test_mtg_component_derivatives_values(male):
    params = mtg_parameters(male)
    theta = np.full((1, 14), 0.1)
    t, dt = torque_angle_derivative(params, theta)
    p = params.poly
    np.testing.assert_allclose(dt[:, 0], np.where(t[:, 0] > 0, p[..., 1] + 2 * p[..., 2] * 0.1, 0.0))
    # concentric slope at 0+ is -(1+Γ)/|ωmax|, eccentric slope at 0- is S times it (Eq. 8)
    _, slope_pos = torque_velocity_derivative(params, np.full(14, 1e-9))
    _, slope_neg = torque_velocity_derivative(params, np.full(14, -1e-9))
    conc = -(1 + params.gamma[0]) / params.omega_max[0]
    np.testing.assert_allclose(slope_pos[0], conc, rtol=1e-6)
    np.testing.assert_allclose(slope_neg[0], params.slope_s[0] * conc, rtol=1e-6)
    _, _, dp_dw = passive_torque_derivative(params, theta, np.zeros((1, 14)))
    np.testing.assert_array_equal(dp_dw[0], -params.damping)
    with pytest.raises(ValueError, match="theta: must have shape"):
        torque_angle_derivative(params, np.zeros(3))
