"""Per-frame QPs with OSQP: one problem set up once, then updated frame by frame (new objective
values and bounds, same sparsity) and warm-started from the closed-form solution of the frame's
problem without co-contraction term (:mod:`.exact`), which is its solution when there is none.

Variables per frame are the MTG torques t = [t+ (m), t- (m)] in N*m (t = a C), which keeps every
constraint coefficient 1 and the problem well scaled whatever the capacities:

    minimise    sum_j w+ (t+/C+)^2 + w- (t-/C-)^2 + c (t+/C+)(t-/C-)
    subject to  t+ + t- = tau - r,   0 <= t+ <= C+,   C- <= t- <= 0

with r the shortfall beyond capacity (:meth:`Problem.shortfall`). Where there is a shortfall the
answer is known (the MTG on that side at full activation, the other at rest: any opposing torque
would need a larger reserve), so those DoFs are fixed and left out of the QP's freedom; otherwise
their torque balance would sit on a vertex of the bounds, where OSQP can wrongly report primal
infeasibility. Capacities below :data:`CAPACITY_FLOOR` (1e-6 N*m) enter the weights as that floor.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from lbmsk.optimisation.exact import solve_exact
from lbmsk.optimisation.problem import Problem, Solution, SolverError, activations_from_torques, quiet_stdout

CAPACITY_FLOOR = 1e-6  # N*m
DEFAULT_SETTINGS = {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True, "max_iter": 20000, "verbose": False}
SOLVED = (1, 2)  # OSQP status values: solved, solved inaccurate


def floored(capacity: np.ndarray) -> np.ndarray:
    """Capacities with magnitudes below the floor raised to it (sign kept: + >= 0, - <= 0)."""
    sign = np.array([1.0, -1.0]).reshape((2,) + (1,) * (capacity.ndim - 1))
    return sign * np.maximum(np.abs(capacity), CAPACITY_FLOOR)


def objective_values(problem: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P entries per frame and DoF (n, m): (t+, t+), (t+, t-), (t-, t-); OSQP minimises 1/2 t'Pt."""
    c_pos, c_neg = floored(problem.capacity)
    w_pos, w_neg = np.asarray(problem.weights)  # (2, m): Problem.__post_init__ made it an array
    return 2.0 * w_pos / c_pos**2, problem.cocontraction / (c_pos * c_neg), 2.0 * w_neg / c_neg**2


def objective_matrix(p_pp: np.ndarray, p_pn: np.ndarray, p_nn: np.ndarray) -> sp.csc_matrix:
    """Upper-triangular, block-diagonal P of n frames ((n, m) entries; one frame: (m,)), variables
    frame-major [t+ (m), t- (m)], explicit zeros kept so the pattern never changes. ``data`` order
    per frame: the m (t+, t+) entries, then per DoF (t+, t-), (t-, t-)."""
    p_pp, p_pn, p_nn = (np.atleast_2d(x) for x in (p_pp, p_pn, p_nn))
    n, m = p_pp.shape
    data = np.concatenate([p_pp, np.stack([p_pn, p_nn], axis=2).reshape(n, 2 * m)], axis=1).ravel()
    frame_indices = np.concatenate([np.arange(m), np.column_stack([np.arange(m), m + np.arange(m)]).ravel()])
    indices = (frame_indices[None, :] + 2 * m * np.arange(n)[:, None]).ravel()
    frame_counts = np.concatenate([np.ones(m, int), np.full(m, 2)])
    indptr = np.concatenate([[0], np.cumsum(np.tile(frame_counts, n))])
    return sp.csc_matrix((data, indices, indptr), shape=(2 * m * n, 2 * m * n))


def frame_constraint_matrix(m: int) -> sp.csc_matrix:
    """[I I] (the torque balance) over the identity (the torque bounds)."""
    eye = sp.identity(m, format="csc")
    return sp.vstack([sp.hstack([eye, eye]), sp.identity(2 * m)], format="csc")


def fixed_and_free(problem: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(fixed torques (2, n, m), QP torque-balance target (n, m), lower and upper torque bounds
    (2, n, m)): saturated DoFs get their known torques and bounds [0, 0]."""
    capacity = problem.capacity
    shortfall = problem.shortfall()
    saturated_pos, saturated_neg = shortfall > 0, shortfall < 0
    fixed = np.zeros_like(capacity)
    fixed[0] = np.where(saturated_pos, capacity[0], 0.0)
    fixed[1] = np.where(saturated_neg, capacity[1], 0.0)
    saturated = saturated_pos | saturated_neg
    target = np.where(saturated, 0.0, problem.target)
    lower = np.stack([np.zeros_like(target), np.where(saturated, 0.0, capacity[1])])
    upper = np.stack([np.where(saturated, 0.0, capacity[0]), np.zeros_like(target)])
    return fixed, target, lower, upper


def separable_duals(problem: Problem, guess: np.ndarray, p_pp: np.ndarray, p_nn: np.ndarray) -> np.ndarray:
    """OSQP duals (n, 3m): torque balance, t+ bounds, t- bounds, exact for the closed-form
    solution ``guess`` (2, n, m) of the problem without co-contraction: the acting MTG's bound is
    inactive and the resting one's carries the balance multiplier with the opposite sign."""
    acting_pos = guess[0] > 0
    balance = -np.where(acting_pos, p_pp * guess[0], p_nn * guess[1])
    resting = guess[0] + guess[1] != 0
    bound_pos = np.where(resting & ~acting_pos, -balance, 0.0)
    bound_neg = np.where(resting & acting_pos, -balance, 0.0)
    return np.concatenate([balance, bound_pos, bound_neg], axis=1)


def solution_from_torques(problem: Problem, torques: np.ndarray, solver: str, start: float, options: dict,
                          status: str = "solved") -> Solution:
    """Activations t / C and reserves tau - t+ - t- from MTG torques (2, n, m) within their bounds."""
    torques = np.clip(torques, np.minimum(problem.capacity, 0.0), np.maximum(problem.capacity, 0.0))
    activations = activations_from_torques(torques, problem.capacity)
    reserves = problem.target - (activations * problem.capacity).sum(axis=0)
    return Solution(problem, activations, reserves, solver, time.perf_counter() - start, options, status)


def solve_qp_frames(problem: Problem, **settings) -> Solution:
    import osqp  # here, not at module level: `import lbmsk` stays light

    if problem.rate_limits is not None:
        raise SolverError("rate limits couple frames: use the qp-batched solver")
    options = {**DEFAULT_SETTINGS, **settings}
    start = time.perf_counter()
    n, m = problem.n_frames, problem.n_dofs
    p_pp, p_pn, p_nn = objective_values(problem)
    fixed, reachable, t_lower, t_upper = fixed_and_free(problem)
    lower = np.concatenate([reachable[0], t_lower[0, 0], t_lower[1, 0]])
    upper = np.concatenate([reachable[0], t_upper[0, 0], t_upper[1, 0]])
    solver = osqp.OSQP()
    torques = np.empty_like(problem.capacity)
    Px = np.empty(3 * m)

    guess = solve_exact(Problem(problem.capacity, problem.target, problem.weights)).mtg_torques - fixed
    duals = separable_duals(problem, guess, p_pp, p_nn)
    with quiet_stdout():
        solver.setup(objective_matrix(p_pp[0], p_pn[0], p_nn[0]), np.zeros(2 * m), frame_constraint_matrix(m),
                     lower, upper, **options)
        for k in range(n):
            Px[:m], Px[m::2], Px[m + 1::2] = p_pp[k], p_pn[k], p_nn[k]
            lower[:m] = upper[:m] = reachable[k]
            lower[m:2 * m], lower[2 * m:] = t_lower[0, k], t_lower[1, k]
            upper[m:2 * m], upper[2 * m:] = t_upper[0, k], t_upper[1, k]
            solver.update(Px=Px, l=lower, u=upper)
            solver.warm_start(x=np.concatenate([guess[0, k], guess[1, k]]), y=duals[k])
            result = solver.solve(raise_error=False)
            if result.info.status_val not in SOLVED:
                raise SolverError(f"OSQP failed at frame {k}: {result.info.status}")
            torques[0, k], torques[1, k] = result.x[:m], result.x[m:]
    return solution_from_torques(problem, torques + fixed, "qp", start, options)
