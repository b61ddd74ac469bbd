"""All frames in one sparse QP, solved by OSQP.

Without rate limits: the per-frame problem of :mod:`.osqp_frames` (MTG torques as variables,
reserves the shortfall beyond capacity, saturated DoFs fixed) repeated block-diagonally,
frame-major x_k = [t+ (m), t- (m)].

Both forms are warm-started from the closed-form solution of the problem without co-contraction
term and rate limits (:mod:`.exact`): one ADMM run over all frames has a single step size for
frames of very different scale and needs thousands of iterations from zero (measured: 1,400 for
2,000 gait-like frames). The first form is set up with OSQP directly, so that it can be given the
duals of that solution too (:func:`~.osqp_frames.separable_duals`).

The rate-limited form goes through qpsolvers to Clarabel, an interior-point solver: the limits
chain every frame to the next, and ADMM moves information about one frame per iteration, so OSQP
needed tens of thousands of iterations (measured on the real gait trial at 1 kHz: 52 s and still
inaccurate for 300 frames) where Clarabel takes some tens (2.8 s for all 1,500 frames, limits met
to 1e-11).

With rate limits (:class:`~lbmsk.optimisation.problem.RateLimits`) a torque within capacity may be
out of reach, so the reserves become variables: x_k = [t+ (m), t- (m), r (m)], the torque balance
t+ + t- + r = tau an equality, the cost adds w_r (r / R)^2 with R the DoF's peak capacity over the
trial, and the Eq. 9 limits between consecutive frames are linear inequalities on a = t / C.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import scipy.sparse as sp

from lbmsk.optimisation.exact import solve_exact
from lbmsk.optimisation.osqp_frames import (CAPACITY_FLOOR, SOLVED, fixed_and_free, floored, objective_matrix, objective_values,
                          separable_duals, solution_from_torques)
from lbmsk.optimisation.problem import Problem, RateLimits, Solution, SolverError, quiet_stdout

DEFAULT_SETTINGS = {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True, "max_iter": 50000, "verbose": False}
# When the problem is separable the warm start is its optimum: OSQP's default of checking for
# termination every 25 iterations would run 25 ADMM iterations (half the solve) where one
# suffices; checking every iteration stops after the first with the same polished solution, bit
# for bit (tests/test_qp_batched_speed.py). A speed setting with no effect on the result, so it is
# not recorded in the solution's settings (an explicit check_termination is).
SEPARABLE_CHECK_TERMINATION = 1
RATE_LIMITED_SETTINGS = {"verbose": False}  # Clarabel's defaults (gap and feasibility tolerances 1e-8)


def _separable_start(problem: Problem) -> Solution:
    relaxed = Problem(problem.capacity, problem.target, problem.weights)
    return solve_exact(relaxed)


def solve_qp_batched(problem: Problem, **settings) -> Solution:
    import osqp  # here, not at module level: `import lbmsk` stays light

    if problem.rate_limits is not None and problem.n_frames > 1:
        return _solve_rate_limited(problem, {**RATE_LIMITED_SETTINGS, **settings})
    options = {**DEFAULT_SETTINGS, **settings}
    start = time.perf_counter()
    n, m = problem.n_frames, problem.n_dofs
    p_pp, p_pn, p_nn = objective_values(problem)
    P = objective_matrix(p_pp, p_pn, p_nn)
    # Torque balance: frame k, DoF j -> columns 2mk + j (t+) and 2mk + m + j (t-); then the bounds.
    k, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    row, base = (k * m + j).ravel(), (2 * m * k + j).ravel()
    balance = sp.csc_matrix((np.ones(2 * n * m), (np.tile(row, 2), np.concatenate([base, base + m]))), shape=(n * m, 2 * m * n))
    A = sp.vstack([balance, sp.identity(2 * m * n)], format="csc")
    fixed, reachable, t_lower, t_upper = fixed_and_free(problem)
    lower = np.concatenate([reachable.ravel(), np.concatenate([t_lower[0], t_lower[1]], axis=1).ravel()])
    upper = np.concatenate([reachable.ravel(), np.concatenate([t_upper[0], t_upper[1]], axis=1).ravel()])
    guess = _separable_start(problem).mtg_torques - fixed
    duals = separable_duals(problem, guess, p_pp, p_nn)
    solver = osqp.OSQP()
    with quiet_stdout():
        speed = {"check_termination": SEPARABLE_CHECK_TERMINATION} if problem.separable else {}
        solver.setup(P, np.zeros(2 * m * n), A, lower, upper, **{**speed, **options})
        solver.warm_start(x=np.concatenate([guess[0], guess[1]], axis=1).ravel(),
                          y=np.concatenate([duals[:, :m].ravel(), duals[:, m:].ravel()]))
        result = solver.solve(raise_error=False)
    if result.info.status_val not in SOLVED:
        raise SolverError(f"OSQP did not solve the batched problem ({n} frames): {result.info.status}")
    x = result.x.reshape(n, 2, m)
    return solution_from_torques(problem, np.stack([x[:, 0], x[:, 1]]) + fixed, "qp-batched", start, options)


def _rate_limit_rows(limits: RateLimits, n: int, m: int, stride: int) -> tuple[sp.csr_matrix, np.ndarray]:
    """G x <= h: conservative linear forms of the Eq. 9 limits for every frame pair and MTG (the
    MTG i of frame k is column stride k + i, the + MTGs first, then the - MTGs). Both exact bounds
    are non-convex in a_k (a_{k+1} <= g(a_k) with g convex, a_{k+1} >= h(a_k) with h concave), so
    each is replaced by one of its tangents, which lies inside the feasible set:

    - rise: the tangent of g at a = 1, a_{k+1} <= a_k + dt (1 - a_k) / (2 t_act): the only tangent
      that lets an MTG hold full activation; activation rises up to 4 times slower than Eq. 9
      allows from rest;
    - fall: the tangent of h at a = 0, a_{k+1} >= (1 - 0.5 dt / t_deact) a_k: the only tangent that
      lets a resting MTG stay at rest; deactivation is up to 4 times slower than Eq. 9 allows at
      full activation.
    (Several tangents at once would intersect to something far stricter than either bound.)
    """
    dt = np.asarray(limits.dt, dtype=float)
    k, i = (x.ravel() for x in np.meshgrid(np.arange(n - 1), np.arange(2 * m), indexing="ij"))
    rows = k.size
    r = np.arange(rows)
    now, following = stride * k + i, stride * (k + 1) + i
    rise_rate = limits.rise_tangent(dt[k])  # a_{k+1} - (1 - rise_rate) a_k <= rise_rate
    fall_keep = limits.fall_tangent(dt[k])  # -a_{k+1} + fall_keep a_k <= 0
    data = np.concatenate([np.ones(rows), -(1.0 - rise_rate), -np.ones(rows), fall_keep])
    G = sp.csr_matrix((data, (np.concatenate([r, r, rows + r, rows + r]), np.concatenate([following, now, following, now]))),
                      shape=(2 * rows, stride * n))
    return G, np.concatenate([rise_rate, np.zeros(rows)])


def _solve_rate_limited(problem: Problem, options: dict) -> Solution:
    import qpsolvers  # loads Clarabel: only when rate limits are asked for

    start = time.perf_counter()
    n, m = problem.n_frames, problem.n_dofs
    c_floor = floored(problem.capacity)
    # Reserve cost w_r (r / R)^2 with R the DoF's peak capacity over the trial (see Problem).
    peak = np.maximum(np.abs(problem.capacity).max(axis=(0, 1)), CAPACITY_FLOOR)
    p_pp, p_pn, p_nn = objective_values(problem)
    diagonal = np.concatenate([p_pp, p_nn, np.broadcast_to(2.0 * problem.reserve_weight / peak**2, (n, m))], axis=1)
    P = sp.diags(diagonal.ravel(), format="lil")
    if problem.cocontraction:
        frame_base = (3 * m * np.arange(n))[:, None] + np.arange(m)[None, :]
        P[frame_base.ravel(), (frame_base + m).ravel()] = p_pn.ravel()
    P = P.tocsc()
    P = P + sp.triu(P, 1).T
    k, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    row, base = (k * m + j).ravel(), (3 * m * k + j).ravel()
    A = sp.csc_matrix((np.ones(3 * n * m), (np.tile(row, 3), np.concatenate([base, base + m, base + 2 * m]))),
                      shape=(n * m, 3 * m * n))
    c_pos, c_neg = problem.capacity
    infinite = np.full((n, m), np.inf)
    lower = np.concatenate([np.zeros((n, m)), c_neg, -infinite], axis=1).ravel()
    upper = np.concatenate([c_pos, np.zeros((n, m)), infinite], axis=1).ravel()
    G, h = _rate_limit_rows(problem.rate_limits, n, m, 3 * m)
    # The limits act on activations a = t / C: scale the torque columns.
    G = (G @ sp.diags(np.concatenate([1.0 / c_floor[0], 1.0 / c_floor[1], np.ones((n, m))], axis=1).ravel())).tocsc()
    qp = qpsolvers.Problem(P, np.zeros(3 * m * n), G, h, A, problem.target.ravel(), lower, upper)
    with quiet_stdout():
        solution = qpsolvers.solve_problem(qp, solver="clarabel", **options)
    if solution.x is None or not np.all(np.isfinite(solution.x)):
        raise SolverError(f"Clarabel did not solve the rate-limited problem ({n} frames)")
    status = "solved" if solution.found else "inaccurate"
    if not solution.found:
        warnings.warn("Clarabel stopped before its tolerances on the rate-limited problem: the activations may not "
                      "be optimal", stacklevel=3)
    x = solution.x.reshape(n, 3, m)
    torques = np.stack([x[:, 0], x[:, 1]])
    activations = np.clip(torques / c_floor, 0.0, 1.0)  # the limits hold for t / C (C floored)
    reserves = problem.target - (activations * problem.capacity).sum(axis=0)
    return Solution(problem, activations, reserves, "qp-batched", time.perf_counter() - start, options, status)
