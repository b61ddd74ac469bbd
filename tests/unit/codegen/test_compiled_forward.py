"""The symbolic articulated-body algorithm and the excitation right-hand side built on it
(lbmsk.codegen.symbolic_aba, compiled_forward) against Pinocchio's ``aba`` and lbmsk's own
ForwardDynamics at random states; the compiled RK4 run against simulate()'s RK4 (Pinocchio's ABA
and the numpy/numba MTG kernels); the AD Jacobian against finite differences; the stiff (Radau)
run against lbmsk's LSODA run."""

from __future__ import annotations

import dataclasses
import shutil
import warnings

import numpy as np
import pinocchio as pin
import pytest

cs = pytest.importorskip("casadi")

import _paper_reference as paper  # noqa: E402

from lbmsk.codegen.compiled_forward import StiffExcitationSolver, compiled_excitation_rk4  # noqa: E402
from lbmsk.codegen.symbolic_aba import aba_expr  # noqa: E402
from lbmsk.dynamics.forward import ForwardDynamics, simulate  # noqa: E402
from lbmsk.dynamics.integrators import Integrator, integrate_rk4  # noqa: E402
from lbmsk.model.multibody import build_model  # noqa: E402
from lbmsk.model.subject import Subject  # noqa: E402
from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402

SUBJECT = Subject("female", 22, 1.68, 61.0)
PAPER_SUBJECT = paper.SubjectReference(False, 22, 1.68, 61.0)  # Eq. 12 from the tables, nothing from lbmsk


@pytest.fixture(scope="module")
def setup():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(SUBJECT)
        params = mtg_parameters(SUBJECT)
    return model, params, StiffExcitationSolver(model.skeleton, params)


def _aba_function(skeleton):
    q, v, tau = (cs.SX.sym(name, 20) for name in ("q", "v", "tau"))
    return cs.Function("aba", [q, v, tau], [aba_expr(skeleton, q, v, tau)])


def test_symbolic_aba_is_pinocchios(setup):
    model = setup[0]
    aba = _aba_function(model.skeleton)
    # the same with the right foot 1 % heavier: the comparison must see it
    links = tuple(dataclasses.replace(link, mass=link.mass * 1.01) if link.name == "foot_r" else link
                  for link in model.skeleton.links)
    heavier = _aba_function(dataclasses.replace(model.skeleton, links=links))
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=(3, 20))
        x[0] *= 0.6
        expected = pin.aba(model.pin_model, model.pin_data, x[0], x[1], 50.0 * x[2])
        np.testing.assert_allclose(np.asarray(aba(x[0], x[1], 50.0 * x[2])).ravel(), expected, rtol=1e-9, atol=1e-8)
        assert np.abs(np.asarray(heavier(x[0], x[1], 50.0 * x[2])).ravel() - expected).max() > 1e-4


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")
def test_compiled_rk4_run_is_simulate_rk4(setup, tmp_path):
    model, params, _ = setup
    dt, n = 1e-3, 40
    time = np.linspace(0.0, n * dt, 9)
    rng = np.random.default_rng(4)
    u = rng.uniform(0.0, 0.6, (2, len(time), 14))  # linearly interpolated between the samples by both
    x0 = np.concatenate([rng.normal(size=20) * 0.2, rng.normal(size=20) * 0.5, rng.uniform(0.0, 0.5, 28)])
    run = compiled_excitation_rk4(model.skeleton, params, dt, n, cache_dir=tmp_path, flags=("-O1", "-std=c89"))
    t, x = run.simulate(time, u, x0)
    reference = integrate_rk4(ForwardDynamics(model, "excitation", (time, u), params), 0.0, n * dt, x0, dt)[1]
    assert x.shape == reference.shape == (n + 1, 68)
    np.testing.assert_allclose(x, reference, rtol=0.0, atol=1e-11)
    assert np.abs(x[-1, :20] - x0[:20]).max() > 1e-2  # it moved


def test_excitation_rhs_is_forward_dynamics(setup):
    model, params, solver = setup
    rng = np.random.default_rng(2)
    u = rng.uniform(0.0, 1.0, (2, 14))
    system = ForwardDynamics(model, "excitation", lambda t: u, params)
    x = np.concatenate([rng.normal(size=20) * 0.4, rng.normal(size=20), rng.uniform(0.0, 1.0, 28)])
    np.testing.assert_allclose(np.asarray(solver.rhs(x, u.reshape(28))).ravel(), system.rhs(0.0, x), rtol=1e-9, atol=1e-7)
    # and against an independent reference: qdd = M(q)^-1 (tau - h(q, qd)), tau the paper's Eq. 12 at
    # the state's activations (a+ then a-, 14 each) on the 14 joints, 0 on the pelvis; M and h by
    # Pinocchio's crba and nonLinearEffects (no lbmsk MTG code)
    q, v, a = x[:20], x[20:40], x[40:].reshape(2, 14)
    tau = np.concatenate([np.zeros(6), PAPER_SUBJECT.joint_torque(a[0], a[1], q[6:], v[6:])])
    pm, pd = model.pin_model, model.pin_model.createData()
    mass = pin.crba(pm, pd, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    expected = np.linalg.solve(mass, tau - pin.nonLinearEffects(pm, pd, q, v))
    qdd = np.asarray(solver.rhs(x, u.reshape(28))).ravel()[20:40]
    np.testing.assert_allclose(qdd, expected, rtol=1e-8, atol=1e-6 * np.abs(expected).max())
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


def test_ros2_block_is_the_rosenbrock_method(setup):
    """The block's Schur-reduced solves against ROS2 written out with the full 68 x 68 W (numpy),
    with J taken at the block's first state; a fresh-J run is closer to Radau than RK4 is."""
    from lbmsk.codegen.compiled_rosenbrock import GAMMA, ros2_block

    model, params, solver = setup
    dt, m = 1e-3, 3
    rng = np.random.default_rng(5)
    x0 = np.concatenate([rng.normal(size=20) * 0.2, rng.normal(size=20) * 0.5, rng.uniform(0.0, 0.5, 28)])
    U = rng.uniform(0.0, 1.0, (56, m))
    x_last, X = (np.asarray(v) for v in ros2_block(solver.rhs, dt, m)(x0, U))
    f = lambda x, u: np.asarray(solver.rhs(x, u)).ravel()  # noqa: E731
    W = np.eye(68) - GAMMA * dt * np.asarray(solver.jacobian(x0, U[:28, 0]))
    x, expected = x0.copy(), []
    for k in range(m):
        k1 = np.linalg.solve(W, f(x, U[:28, k]))
        k2 = np.linalg.solve(W, f(x + dt * k1, U[28:, k]) - 2.0 * k1)
        x = x + dt * (1.5 * k1 + 0.5 * k2)
        expected.append(x)
    np.testing.assert_allclose(X.T, np.array(expected), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(x_last.ravel(), expected[-1], rtol=1e-10, atol=1e-12)
    # strong constant activation, 30 ms: ROS2 (fresh J) near Radau at 1e-10, RK4 further off
    u = np.full((2, 14), 1.0)
    start = np.concatenate([np.zeros(40), np.full(28, 1.0)])
    n = 30
    ros2 = ros2_block(solver.rhs, dt, 1).mapaccum("run", n)
    q_ros2 = np.asarray(ros2(start, np.full((56, n), 1.0))[1]).T[:, :20]
    reference = solver.run(u, n * dt, start, rtol=1e-10, atol=1e-10).x[1:, :20]
    rk4 = integrate_rk4(ForwardDynamics(model, "excitation", lambda t: u, params), 0.0, n * dt, start, dt)[1][1:, :20]
    assert np.abs(q_ros2 - reference).max() < 0.1 * np.abs(rk4 - reference).max()
