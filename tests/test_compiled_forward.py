"""The symbolic articulated-body algorithm and the excitation right-hand side built on it
(lbmsk.dynamics.symbolic_aba, compiled_forward) against Pinocchio's ``aba`` and lbmsk's own
ForwardDynamics at random states; the AD Jacobian against finite differences; the stiff (Radau)
run against lbmsk's LSODA run."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

cs = pytest.importorskip("casadi")

from lbmsk.dynamics.compiled_forward import StiffExcitationSolver, excitation_rhs  # noqa: E402
from lbmsk.dynamics.forward import ForwardDynamics, simulate  # noqa: E402
from lbmsk.dynamics.integrators import Integrator  # noqa: E402
from lbmsk.dynamics.symbolic_aba import aba_expr  # noqa: E402
from lbmsk.model.multibody import build_model  # noqa: E402
from lbmsk.model.subject import Subject  # noqa: E402
from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402

SUBJECT = Subject("female", 22, 1.68, 61.0)


@pytest.fixture(scope="module")
def setup():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(SUBJECT)
        params = mtg_parameters(SUBJECT)
    return model, params, StiffExcitationSolver(model.skeleton, params)


def test_symbolic_aba_is_pinocchios(setup):
    model = setup[0]
    q, v, tau = (cs.SX.sym(name, 20) for name in ("q", "v", "tau"))
    aba = cs.Function("aba", [q, v, tau], [aba_expr(model.skeleton, q, v, tau)])
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=(3, 20))
        x[0] *= 0.6
        expected = pin.aba(model.pin_model, model.pin_data, x[0], x[1], 50.0 * x[2])
        np.testing.assert_allclose(np.asarray(aba(x[0], x[1], 50.0 * x[2])).ravel(), expected, rtol=1e-9, atol=1e-8)


def test_excitation_rhs_is_forward_dynamics(setup):
    model, params, solver = setup
    rng = np.random.default_rng(2)
    u = rng.uniform(0.0, 1.0, (2, 14))
    system = ForwardDynamics(model, "excitation", lambda t: u, params)
    x = np.concatenate([rng.normal(size=20) * 0.4, rng.normal(size=20), rng.uniform(0.0, 1.0, 28)])
    np.testing.assert_allclose(np.asarray(solver.rhs(x, u.reshape(28))).ravel(), system.rhs(0.0, x), rtol=1e-9, atol=1e-7)
    # the AD Jacobian is the derivative: central differences agree
    jac = np.asarray(solver.jacobian(x, u.reshape(28)))
    h = 1e-6
    for k in (3, 9, 25, 45, 60):
        e = np.zeros(68)
        e[k] = h
        fd = (np.asarray(solver.rhs(x + e, u.reshape(28))).ravel() - np.asarray(solver.rhs(x - e, u.reshape(28))).ravel()) / (2 * h)
        np.testing.assert_allclose(jac[:, k], fd, rtol=1e-5, atol=1e-4 * max(1.0, np.abs(fd).max()))


def test_stiff_run_matches_lsoda(setup):
    model, params, solver = setup
    u = np.full((2, 14), 0.8)
    x0 = np.zeros(68)
    x0[40:] = 0.8
    run = solver.run(u, 0.05, x0, rtol=1e-8, atol=1e-9)
    reference = simulate(model, "excitation", lambda t: u, 0.05, params=params, a0=u,
                         integrator=Integrator(method="LSODA", rtol=1e-10, atol=1e-10, output_dt=1e-3))
    np.testing.assert_allclose(run.x[:, :20], reference.q, atol=1e-6)
    assert np.abs(reference.q[-1] - reference.q[0]).max() > 1e-3  # it moved
