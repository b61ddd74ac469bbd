"""lbmsk.optimisation (Problem, solve, the three solvers) on tiny problems solved by hand.

One DoF, capacities C+ = 200 N*m and C- = -50 N*m (D = 50), unless stated. The QP per frame is
    min  w+ a+^2 + w- a-^2 + c a+ a-    s.t.  a+ C+ + a- C- + r = tau,  0 <= a <= 1
with r the torque beyond capacity. With no bound active the minimiser on the line g.a = tau,
g = (C+, C-), is a = tau H^-1 g / (g' H^-1 g), H = [[2 w+, c], [c, 2 w-]] (Lagrange).
"""

from __future__ import annotations

import numpy as np
import pytest

from lbmsk.errors import LbmskError
from lbmsk.optimisation import Problem, RateLimits, SolverError, solve

ALL_SOLVERS = ("exact", "qp", "qp-batched")
QP_SOLVERS = ("qp", "qp-batched")


def _one_dof(capacity_pos: float, capacity_neg: float, targets) -> tuple[np.ndarray, np.ndarray]:
    targets = np.asarray(targets, dtype=float)[:, None]
    capacity = np.stack([np.full_like(targets, capacity_pos), np.full_like(targets, capacity_neg)])
    return capacity, targets


@pytest.mark.parametrize("solver", ALL_SOLVERS)
def test_separable_one_dof_closed_form(solver):
    # C+ = 100, C- = -80; targets within (+, -), beyond (+, -), zero
    capacity, target = _one_dof(100.0, -80.0, [30.0, -40.0, 150.0, -100.0, 0.0])
    solution = solve(Problem(capacity, target), solver)
    np.testing.assert_allclose(solution.activations[0, :, 0], [0.3, 0.0, 1.0, 0.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(solution.activations[1, :, 0], [0.0, 0.5, 0.0, 1.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(solution.reserves[:, 0], [0.0, 0.0, 50.0, -20.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(solution.mtg_torques[:, :, 0].sum(axis=0), [30.0, -40.0, 100.0, -80.0, 0.0], atol=1e-6)
    assert solution.equality_error < 1e-6 and solution.solver == solver and solution.status == "solved"


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_cocontraction_one_dof_closed_form(solver):
    # w = (1, 1), c = -1.5: H^-1 g = (325, 200) / 1.75, g' H^-1 g = 55000 / 1.75, so
    # a = tau (325, 200) / 55000 while a+ <= 1: tau 20 -> (13/110, 4/55), tau 150 -> (39/44, 6/11).
    # tau 180: a+ would be 1.0636 -> a+ = 1 (bound), a- = (200 - 180) / 50 = 0.4 (the convex cost along
    # the line has its minimum beyond the bound). tau -30: a+ would be < 0 -> a+ = 0, a- = 30 / 50 = 0.6.
    capacity, target = _one_dof(200.0, -50.0, [20.0, 150.0, 180.0, -30.0])
    solution = solve(Problem(capacity, target, cocontraction=-1.5), solver)
    expected = np.array([[13 / 110, 39 / 44, 1.0, 0.0], [4 / 55, 6 / 11, 0.4, 0.6]])
    np.testing.assert_allclose(solution.activations[:, :, 0], expected, atol=1e-7)
    np.testing.assert_allclose(solution.reserves, 0.0, atol=1e-6)
    with pytest.raises(SolverError, match="separable"):
        solve(Problem(capacity, target, cocontraction=-1.5), "exact")


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_weights_one_dof_closed_form(solver):
    # w = (4, 1), c = -3 (convex: |c| < 2 sqrt(4)): H = [[8, -3], [-3, 2]], H^-1 g = (250, 200) / 7,
    # g' H^-1 g = 40000 / 7: tau 20 -> a = (0.125, 0.1). The same weights with c = 0: no co-contraction,
    # a = (0.1, 0).
    capacity, target = _one_dof(200.0, -50.0, [20.0])
    weights = np.array([[4.0], [1.0]])
    coupled = solve(Problem(capacity, target, weights=weights, cocontraction=-3.0), solver)
    np.testing.assert_allclose(coupled.activations[:, 0, 0], [0.125, 0.1], atol=1e-7)
    plain = solve(Problem(capacity, target, weights=weights), solver)
    np.testing.assert_allclose(plain.activations[:, 0, 0], [0.1, 0.0], atol=1e-7)


def test_rate_limits_bind_on_three_frames():
    """Frame 0 has no capacity (a = 0 there); the target then jumps to 0.8 C+. The rise limit the
    solver imposes is Eq. 9's tangent at a = 1, a_{k+1} <= a_k + rho (1 - a_k), rho = dt / (2 t_act)
    = 0.025 / 0.1 = 0.25 (lbmsk.optimisation.batched): a+ = 0, 0.25, 0.25 + 0.25 x 0.75 = 0.4375.
    Every cost term falls as a+ rises towards 0.8, so both limits bind; the reserves carry the rest:
    80 - 25 = 55 and 80 - 43.75 = 36.25 N*m. The "-" MTG stays at rest."""
    capacity = np.array([[[0.0], [100.0], [100.0]], [[0.0], [-100.0], [-100.0]]])
    target = np.array([[0.0], [80.0], [80.0]])
    limits = RateLimits(np.array([0.025, 0.025]), t_act=0.05, t_deact=0.2)
    solution = solve(Problem(capacity, target, rate_limits=limits), "qp-batched")
    np.testing.assert_allclose(solution.activations[0, :, 0], [0.0, 0.25, 0.4375], atol=1e-6)
    np.testing.assert_allclose(solution.activations[1, :, 0], [0.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(solution.reserves[:, 0], [0.0, 55.0, 36.25], atol=1e-4)
    # the exact Eq. 9 bound would allow far more (from rest: a1 <= dt / (0.5 t_act) = 1): inner approximation
    a = solution.activations[0, :, 0]
    assert limits.rise_bound(0.0, 0.025) == pytest.approx(1.0)
    assert np.all(a[1:] <= limits.rise_bound(a[:-1], 0.025) + 1e-9)
    # without the limits the same problem is the closed form: a+ = 0.8 from frame 1 on, no reserve
    free = solve(Problem(capacity, target), "qp-batched")
    np.testing.assert_allclose(free.activations[0, :, 0], [0.0, 0.8, 0.8], atol=1e-7)


def test_rate_limits_need_the_batched_solver():
    capacity, target = _one_dof(100.0, -100.0, [0.0, 50.0])
    problem = Problem(capacity, target, rate_limits=RateLimits(np.array([0.01]), 0.05, 0.2))
    for solver in ("exact", "qp"):
        with pytest.raises(SolverError):
            solve(problem, solver)


def test_bad_problems_and_solver_names():
    capacity, target = _one_dof(100.0, -100.0, [10.0, 20.0])
    with pytest.raises(LbmskError, match="non-convex"):
        Problem(capacity, target, cocontraction=-2.0)  # |c| = 2 sqrt(w+ w-)
    with pytest.raises(LbmskError, match="capacities"):
        Problem(-capacity, target)
    with pytest.raises(LbmskError, match="must be"):
        Problem(capacity[:, :1], target)
    with pytest.raises(LbmskError, match="NaN"):
        Problem(capacity, np.array([[np.nan], [1.0]]))
    with pytest.raises(LbmskError, match="time step"):
        Problem(capacity, target, rate_limits=RateLimits(np.array([0.01, 0.01]), 0.05, 0.2))
    with pytest.raises(LbmskError, match="unknown solver 'osqp'"):
        solve(Problem(capacity, target), "osqp")
    with pytest.raises(LbmskError, match="no settings"):
        solve(Problem(capacity, target), "exact", eps_abs=1e-3)
