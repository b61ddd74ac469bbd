"""One frame of marker fitting: min_q 1/2 sum_k w_k |p_k(q) - y_k|^2 (+ 1/2 r |q - q_ref|^2 on the joints)
subject to lower <= q <= upper, by a damped (Levenberg-Marquardt) Gauss-Newton with bounds.

Why this and not scipy's ``least_squares(method='trf')``: the problem is small (20 unknowns, up to
~100 residuals) and solved once per frame from a warm start, so the cost is per-iteration overhead, not
linear algebra; trf's reflective bound handling and Python-level bookkeeping cost about ten times a
20x20 Cholesky solve. Here each iteration is one Pinocchio Jacobian call plus numpy: coordinates at a
bound whose Gauss-Newton step points outward are held (an active set), the others take the damped step
and are clipped into the box; the damping grows when a step does not lower the cost and shrinks when
it does (Nielsen's rule), which keeps a far start (the first frame) robust and a near one quadratic.
Missing markers (NaN) have weight zero.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lbmsk.kinematics.marker_kinematics import MarkerKinematics

MAX_ITERATIONS = 100
STEP_TOLERANCE = 1e-6  # rad or m: stop after a step this small
COST_TOLERANCE = 1e-6  # or after a step that lowers the cost by less than this fraction (linear GN tail: < 0.01 deg left)


@dataclasses.dataclass
class FrameFit:
    q: np.ndarray  # (nv,) solution
    ground_p_model: np.ndarray  # (m, 3) model markers at q, m
    cost: float
    iterations: int
    converged: bool


def fit_frame(kin: MarkerKinematics, ground_p_measured: np.ndarray, weights: np.ndarray, q0: np.ndarray,
              lower: np.ndarray, upper: np.ndarray, regularisation: float = 0.0,
              q_ref: np.ndarray | None = None, max_iterations: int = MAX_ITERATIONS) -> FrameFit:
    """Fit one frame. ``ground_p_measured`` (m, 3) in m with NaN rows for missing markers, ``weights`` (m,)."""
    visible = ~np.isnan(ground_p_measured).any(axis=1)
    w = np.where(visible, weights, 0.0)
    sqrt_w = np.sqrt(w)[:, None]
    target = np.where(visible[:, None], ground_p_measured, 0.0)
    nv = q0.size
    reg = np.zeros(nv)
    if regularisation > 0.0:
        reg[6:] = regularisation  # the joints only: the pelvis is what the markers place
    reg_matrix = np.diag(reg)
    ref = np.zeros(nv) if q_ref is None else q_ref
    q = np.clip(q0, lower, upper)

    def evaluate(q: np.ndarray):
        p, jac = kin.positions_and_jacobian(q)
        r = (sqrt_w * (p - target)).reshape(-1)
        cost = 0.5 * (r @ r + reg @ (q - ref) ** 2)
        return p, jac, r, cost

    p, jac, r, cost = evaluate(q)
    mu, nu = None, 2.0
    converged = False
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007 - the count is reported after the loop
        J = (sqrt_w[:, :, None] * jac).reshape(-1, nv)
        H = J.T @ J + reg_matrix
        g = J.T @ r + reg * (q - ref)
        if mu is None:
            mu = 1e-6 * max(float(np.max(np.diag(H))), 1e-12)
        # active set: at a bound with the descent direction (-g) pointing out of the box
        held = ((q <= lower + 1e-12) & (g > 0.0)) | ((q >= upper - 1e-12) & (g < 0.0))
        step = _bounded_step(H, g, mu, q, lower, upper, held)
        if step is None:
            mu *= nu
            nu *= 2.0
            continue
        q_new = np.clip(q + step, lower, upper)
        p_new, jac_new, r_new, cost_new = evaluate(q_new)
        actual = cost - cost_new
        taken = q_new - q
        predicted = -(g @ taken + 0.5 * taken @ H @ taken)
        if actual > 0.0:
            rho = actual / predicted if predicted > 0.0 else 1.0
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            small_step = float(np.max(np.abs(taken))) < STEP_TOLERANCE
            small_gain = actual <= COST_TOLERANCE * max(cost, 1e-30)
            q, p, jac, r, cost = q_new, p_new, jac_new, r_new, cost_new
            if small_step or small_gain:
                converged = True
                break
        else:
            if float(np.max(np.abs(taken))) < STEP_TOLERANCE:
                converged = True  # no step lowers the cost: a (bound-constrained) minimum
                break
            mu *= nu
            nu *= 2.0
    return FrameFit(q, p, float(cost), iterations, converged)


def _bounded_step(H: np.ndarray, g: np.ndarray, mu: float, q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                  held: np.ndarray) -> np.ndarray | None:
    """The damped Gauss-Newton step with the ``held`` coordinates fixed; a coordinate whose step would
    leave the box is moved onto its bound and fixed, and the others re-solved (a few passes), so that
    a bound does not cost an iteration each time it is met. None if the system is singular."""
    nv = q.size
    damping = mu * (np.diag(H) + 1e-9)
    if not held.any():  # the common case: one solve, inside the box
        try:
            step = np.linalg.solve(H + np.diag(damping), -g)
        except np.linalg.LinAlgError:
            return None
        target = q + step
        if np.all(target >= lower) and np.all(target <= upper):
            return step
    step = np.zeros(nv)
    held = held.copy()
    for _ in range(4):
        free = ~held
        rhs = -(g[free] + H[np.ix_(free, held)] @ step[held])
        try:
            step[free] = np.linalg.solve(H[np.ix_(free, free)] + np.diag(damping[free]), rhs)
        except np.linalg.LinAlgError:
            return None
        target = q + step
        out = free & ((target < lower) | (target > upper))
        if not out.any():
            break
        step[out] = np.clip(target[out], lower[out], upper[out]) - q[out]
        held |= out
    return step
