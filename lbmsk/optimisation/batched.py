"""The frames in block-diagonal sparse QPs, solved by OSQP.

Without rate limits: the per-frame problem of :mod:`.osqp_frames` (MTG torques as variables,
reserves the shortfall beyond capacity, saturated DoFs fixed) repeated block-diagonally,
frame-major x_k = [t+ (m), t- (m)], in problems of at most :data:`FRAMES_PER_PROBLEM` frames (the
frames are independent: one problem of all frames costs the same factorisations, in worse cache).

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
from typing import Any

import numpy as np
import scipy.sparse as sp

from lbmsk.optimisation.exact import solve_exact
from lbmsk.optimisation.osqp_frames import (
    CAPACITY_FLOOR,
    SOLVED,
    fixed_and_free,
    floored,
    objective_matrix,
    objective_values,
    separable_duals,
    solution_from_torques,
)
from lbmsk.optimisation.problem import Problem, RateLimits, Solution, SolverError, quiet_stdout

DEFAULT_SETTINGS = {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True, "max_iter": 50000, "verbose": False}
# When the problem is separable the warm start is its optimum: OSQP's default of checking for
# termination every 25 iterations would run 25 ADMM iterations (half the solve) where one
# suffices; checking every iteration stops after the first with the same polished solution, bit
# for bit (tests/unit/optimisation/test_qp_batched_speed.py). A speed setting with no effect on the result, so it is
# not recorded in the solution's settings (an explicit check_termination is).
SEPARABLE_CHECK_TERMINATION = 1
# Also when separable: OSQP's Ruiz equilibration (10 passes over P and A, there to speed up ADMM's
# convergence) buys nothing from the optimum; without it OSQP's setup takes half the time and the
# polished solution moves by at most 2.2e-16 (towards the closed form: 2e-23 from it instead of
# 2.2e-16, benchmarks/bench_qp_batched.py). It changes bits, so it is recorded in the settings.
SEPARABLE_SETTINGS = {"scaling": 0}
# Frames per OSQP problem without rate limits. Block-diagonal, so the KKT and polish factorisations
# cost the same per frame at any size, but 1,000 frames (28,000 variables) stay in cache: 1.3x
# faster than one problem of 10,000 frames, with the same bits for a separable problem
# (benchmarks/bench_qp_batched.py); with co-contraction each problem also stops on its own residuals.
# Problems of equal size share one OSQP solver: its update() refactorises the new numbers in the same
# pattern (the same bits as a new setup for a separable problem), skipping the ordering and allocation.
FRAMES_PER_PROBLEM = 1000
RATE_LIMITED_SETTINGS = {"verbose": False}  # Clarabel's defaults (gap and feasibility tolerances 1e-8)


def _separable_start(problem: Problem) -> Solution:
    relaxed = Problem(problem.capacity, problem.target, problem.weights)
    return solve_exact(relaxed)


def constraint_matrix(n: int, m: int) -> sp.csc_matrix:
    """A = [balance; I] of n frames, built as CSC directly: column 2mk + i (frame k; t+ of DoF i for
    i < m, t- of DoF i - m) holds a 1 in the torque-balance row mk + (i mod m) and one in its bound
    row nm + 2mk + i."""
    columns = np.arange(2 * m * n)
    frame, i = np.divmod(columns, 2 * m)
    indices = np.column_stack([frame * m + i % m, n * m + columns]).ravel()
    return sp.csc_matrix((np.ones(4 * m * n), indices, np.arange(0, 4 * m * n + 1, 2)), shape=(3 * m * n, 2 * m * n))


def solve_qp_batched(problem: Problem, **settings) -> Solution:
    import osqp  # here, not at module level: `import lbmsk` stays light

    if problem.rate_limits is not None and problem.n_frames > 1:
        return _solve_rate_limited(problem, {**RATE_LIMITED_SETTINGS, **settings})
    options = {**DEFAULT_SETTINGS, **(SEPARABLE_SETTINGS if problem.separable else {}), **settings}
    speed = {"check_termination": SEPARABLE_CHECK_TERMINATION} if problem.separable else {}
    start = time.perf_counter()
    n, m = problem.n_frames, problem.n_dofs
    p_pp, p_pn, p_nn = objective_values(problem)
    fixed, reachable, t_lower, t_upper = fixed_and_free(problem)
    guess = _separable_start(problem).mtg_torques - fixed
    duals = separable_duals(problem, guess, p_pp, p_nn)
    x = np.empty((n, 2, m))
    solver: Any = None  # an osqp.OSQP once set up
    solver_frames = 0
    for first in range(0, n, FRAMES_PER_PROBLEM):
        f = slice(first, min(n, first + FRAMES_PER_PROBLEM))
        size = f.stop - f.start
        P = objective_matrix(p_pp[f], p_pn[f], p_nn[f])
        lower, upper = (np.concatenate([reachable[f].ravel(), np.concatenate([t[0, f], t[1, f]], axis=1).ravel()])
                        for t in (t_lower, t_upper))
        with quiet_stdout():
            if size == solver_frames:  # same sparsity (explicit zeros kept): refactorise, skip the symbolic setup
                solver.update(Px=P.data, l=lower, u=upper)
            else:
                solver, solver_frames = osqp.OSQP(), size
                solver.setup(P, np.zeros(2 * m * size), constraint_matrix(size, m), lower, upper, **{**speed, **options})
            solver.warm_start(x=np.concatenate([guess[0, f], guess[1, f]], axis=1).ravel(),
                              y=np.concatenate([duals[f, :m].ravel(), duals[f, m:].ravel()]))
            result = solver.solve(raise_error=False)
        if result.info.status_val not in SOLVED:
            raise SolverError(f"OSQP did not solve the batched problem (frames {f.start}-{f.stop - 1} of {n}): "
                              f"{result.info.status}")
        x[f] = result.x.reshape(size, 2, m)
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
    assert problem.rate_limits is not None  # solve_qp_batched comes here only with rate limits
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
