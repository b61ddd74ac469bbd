"""The time-coupled solver ``dynamic``: static optimisation whose activations Eq. 9 can realise.

Frame-by-frame static optimisation picks each frame's activations on their own, and the
excitations that Eq. 9's inverse then asks of them fall far outside [0, 1] (on the real Gait2392
trial: 99 % of frames, down to -14.7). With the kinematics prescribed the 14 joint DoFs decouple,
and each is a small optimal-control problem over the motion's frames k = 0..n-1 (step h_k):

    states   a+_k, a-_k in [0, 1]       controls  u+_k, u-_k in [0, 1]     reserve  r_k (N*m)
    Eq. 9    (a_k - a_{k-1}) / h_k = f(u_k, a_k)           (implicit Euler on the frames)
    torque   a+_k C+_k + a-_k C-_k + r_k = tau_k           (C± at the frame's angle and velocity)
    cost     sum_k w+ (a+_k)^2 + w- (a-_k)^2 + c a+_k a-_k  +  W sum_k |r_k| / R  +  eps (r_k / R)^2

The controls are eliminated exactly: Eq. 9 is monotonic in u, so u_k in [0, 1] is the same as
f(0, a_k) <= (a_k - a_{k-1}) / h_k <= f(1, a_k) -- the fastest fall (u = 0, the deactivation
branch) and the fastest rise (u = 1, the activation branch), each a smooth function of a_k. No
smoothing of Eq. 9's switch is needed, and the excitations follow from Eq. 9's exact inverse
(decision 11) with the same backward differences, u_k = a_k + ȧ_k t_act (0.5 + 1.5 a_k) (ȧ_k >= 0)
or a_k + ȧ_k t_deact / (0.5 + 1.5 a_k): in [0, 1] by construction (to the solver's tolerance).

Cost: a² (not u²), so that where no rate binds the solution is the frame-by-frame one (the
``exact`` solver's); u² would trade activation for smoother excitation everywhere. The reserve
cost is an exact (L1) penalty: with W = 1000 per peak capacity R of the DoF a reserve costs more
than any activation could, so it appears only where the MTGs cannot follow -- beyond capacity,
or a torque that changes faster than Eq. 9 lets the activation follow.

All 14 DoFs go into one sparse NLP (block diagonal), solved by IPOPT through CasADi with exact
derivatives, warm-started from the closed form. The first frame's activation is free.
"""

from __future__ import annotations

import time

import numpy as np

from lbmsk.errors import InputError, SolverError
from lbmsk.optimisation.problem import Problem, Solution

RESERVE_PENALTY = 1e3  # W: cost of a reserve of the DoF's peak capacity, in fully active MTGs
RESERVE_QUADRATIC = 1e-3  # eps: keeps the reserve unique where the L1 penalty is flat
DEFAULT_TOLERANCE = 1e-9
DEFAULT_MAX_ITER = 500
_VERBOSE = False


def _require_casadi():
    try:
        import casadi
    except ImportError:
        raise InputError("the dynamic solver needs CasADi: pip install 'lbmsk[symbolic]'") from None
    return casadi


def _rate_bounds(ca, a, t_act: float, t_deact: float):
    """(fastest fall, fastest rise) of Eq. 9 at activation a, 1/s: f(0, a) and f(1, a)."""
    # TODO(merge): Eq. 9 from lbmsk.muscle.equations (the one definition) bound to CasADi.
    def eq9(u, a):
        f = 0.5 + 1.5 * a
        return ca.if_else(u - a >= 0, (u - a) / (t_act * f), (u - a) * f / t_deact)

    return eq9(0.0, a), eq9(1.0, a)


def solve_dynamic(problem: Problem, dt: np.ndarray, t_act: float, t_deact: float, *,
                  tolerance: float = DEFAULT_TOLERANCE, max_iter: int = DEFAULT_MAX_ITER,
                  reserve_penalty: float = RESERVE_PENALTY) -> Solution:
    """Solve ``problem`` (capacities (2, n, m), targets (n, m)) with Eq. 9 between frames ``dt``
    (s, (n - 1,)) for activation and deactivation time constants ``t_act``, ``t_deact`` (s).
    The solution carries ``excitations`` (2, n, m) from Eq. 9's exact inverse."""
    ca = _require_casadi()
    start = time.perf_counter()
    n, m = problem.n_frames, problem.n_dofs
    dt = np.asarray(dt, dtype=float)
    if n < 2:
        raise InputError("the dynamic solver needs at least two frames")
    if dt.shape != (n - 1,) or not np.all(dt > 0.0):
        raise InputError(f"dt must hold {n - 1} positive time steps, got shape {dt.shape}")
    cap, target, w = problem.capacity, problem.target, problem.weights
    peak = np.maximum(np.abs(cap).max(axis=(0, 1)), 1.0)  # R per DoF, N*m (>= 1 for DoFs without strength)
    N = n * m  # variables are frame-major: index k * m + j
    a_pos, a_neg = ca.SX.sym("a_pos", N), ca.SX.sym("a_neg", N)
    r_up, r_down = ca.SX.sym("r_up", N), ca.SX.sym("r_down", N)
    x = ca.vertcat(a_pos, a_neg, r_up, r_down)
    R = np.tile(peak, n)  # the reserves are variables in units of R (dimensionless, like a)
    cost = (ca.dot(np.tile(w[0], n) * a_pos, a_pos) + ca.dot(np.tile(w[1], n) * a_neg, a_neg)
            + reserve_penalty * ca.sum1(r_up + r_down) + RESERVE_QUADRATIC * (ca.dot(r_up, r_up) + ca.dot(r_down, r_down)))
    if problem.cocontraction:
        cost += problem.cocontraction * ca.dot(a_pos, a_neg)
    # the torque balance in units of R too: a+ C+/R + a- C-/R + r = tau/R
    torque = (cap[0].ravel() / R) * a_pos + (cap[1].ravel() / R) * a_neg + r_up - r_down - target.ravel() / R
    h = np.repeat(dt, m)  # step before frame k >= 1, per variable
    constraints = [torque]
    for a in (a_pos, a_neg):
        now, before = a[m:], a[:-m]
        fall, rise = _rate_bounds(ca, now, t_act, t_deact)
        rate = (now - before) / h
        constraints += [rate - fall, rise - rate]  # both >= 0
    g = ca.vertcat(*constraints)
    n_rate = 2 * 2 * (n - 1) * m
    lbg = np.concatenate([np.zeros(N), np.zeros(n_rate)])
    ubg = np.concatenate([np.zeros(N), np.full(n_rate, np.inf)])
    lbx = np.zeros(4 * N)
    ubx = np.concatenate([np.ones(2 * N), np.full(2 * N, np.inf)])
    x0 = _warm_start(problem, R)
    solver = ca.nlpsol("dynamic_so", "ipopt", {"x": x, "f": cost, "g": g},
                       {"print_time": _VERBOSE, "ipopt": {"print_level": 0 if not _VERBOSE else 5, "sb": "yes", "tol": tolerance,
                                                       "max_iter": max_iter, "mu_strategy": "adaptive"}})
    built = time.perf_counter()
    result = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    if not stats.get("success", False):
        raise SolverError(f"the dynamic solver (IPOPT) did not converge: {stats.get('return_status')} after "
                          f"{stats.get('iter_count')} iterations")
    values = np.asarray(result["x"]).ravel()
    activations = np.clip(values[: 2 * N].reshape(2, n, m), 0.0, 1.0)
    reserves = ((values[2 * N: 3 * N] - values[3 * N:]) * R).reshape(n, m)
    excitations = excitations_from_backward_differences(activations, dt, t_act, t_deact)
    solution = Solution(problem, activations, reserves, "dynamic", time.perf_counter() - start,
                        settings={"tolerance": tolerance, "max_iter": max_iter, "reserve_penalty": reserve_penalty,
                                  "iterations": int(stats.get("iter_count", -1)),
                                  "setup_s": built - start},
                        status=str(stats.get("return_status")))
    solution.excitations = excitations
    return solution


def excitations_from_backward_differences(activations: np.ndarray, dt: np.ndarray, t_act: float, t_deact: float) -> np.ndarray:
    """u_k from Eq. 9's exact inverse with ȧ_k = (a_k - a_{k-1}) / h_k (the solver's transcription);
    the first frame takes the second's rate. (2, n, m) -> (2, n, m)."""
    from lbmsk.muscle.mtg import excitation_from_activation

    rate = np.empty_like(activations)
    rate[:, 1:] = np.diff(activations, axis=1) / dt[None, :, None]
    rate[:, 0] = rate[:, 1]
    return excitation_from_activation(activations, rate, t_act, t_deact)


def _warm_start(problem: Problem, R: np.ndarray) -> np.ndarray:
    from lbmsk.optimisation.exact import solve_exact

    closed = solve_exact(Problem(problem.capacity, problem.target, problem.weights))
    reserves = closed.reserves.ravel() / R
    up, down = np.maximum(reserves, 0.0), np.maximum(-reserves, 0.0)
    return np.concatenate([closed.activations[0].ravel(), closed.activations[1].ravel(), up.ravel(), down.ravel()])
