"""The time-coupled solver ``dynamic``: static optimisation whose activations Eq. 9 can realise.

Frame-by-frame static optimisation picks each frame's activations on their own, and the
excitations that Eq. 9's inverse then asks of them fall far outside [0, 1] (on the real Gait2392
trial: 99 % of frames, down to -14.7). With the kinematics prescribed the 14 joint DoFs decouple,
and each is a small optimal-control problem over the motion's frames k = 0..n-1 (step h_k):

    states   a+_k, a-_k in [0, 1]       controls  u+_k, u-_k in [0, 1]     reserve  r_k (N*m)
    Eq. 9    (a_k - a_{k-1}) / h_k = f(u_k, ā_k)        ā_k = (a_k + a_{k-1}) / 2   (implicit midpoint)
    torque   a+_k C+_k + a-_k C-_k + r_k = tau_k        (C± at the frame's angle and velocity)
    cost     sum_k w+ (a+_k)^2 + w- (a-_k)^2 + c a+_k a-_k  +  W |r_k| / R  +  eps (r_k / R)^2

The controls are eliminated exactly: Eq. 9 is monotonic in u, so u_k in [0, 1] is the same as
f(0, ā_k) <= (a_k - a_{k-1}) / h_k <= f(1, ā_k) -- the fastest fall (u = 0) and the fastest rise
(u = 1), each a smooth function (:func:`_rate_bounds`). No smoothing of Eq. 9's switch is needed,
and the excitations follow from Eq. 9's exact inverse (decision 11) with the same backward
differences at the same ā_k, u_k = ā + ȧ t_act (0.5 + 1.5 ā) (ȧ >= 0) or ā + ȧ t_deact / (0.5 + 1.5 ā):
in [0, 1] by construction (to the solver's tolerance). u_k is the excitation held over
(t_{k-1}, t_k]; the first frame takes the second's. The excitation files say so in their header
(``excitation_rows = held_over_preceding_step``, :data:`lbmsk.conventions.EXCITATION_ROWS_HELD`),
and ``lbmsk simulate --level excitation`` reads them that way (issue 25: read as linearly
interpolated, the replay missed the activations by 0.019 on the real trial; held, by 4e-5).

Transcription: the implicit midpoint rule is second order for an excitation held over each step,
so integrating Eq. 9 from these excitations reproduces the activations -- measured on the real
trial (1 kHz, LSODA): 4e-5, where implicit Euler (ā_k = a_k, first order) is off by 7.6e-3
wherever a rate bound binds (h / (0.5 t_act) ~ 0.04 per step on a fastest rise from 0).

Cost: a² (not u²), so that where no rate binds the solution is the frame-by-frame one (the
``exact`` solver's); u² would trade activation for smoother excitation everywhere. The reserve
cost is an exact (L1) penalty: with W = 1000 per peak capacity R of the DoF a reserve costs more
than the activations could, so it appears only where the MTGs cannot follow -- beyond capacity,
or a torque that changes faster than Eq. 9 lets the activation follow. A reserve of either sign
costs the same, so at a torque step the fastest rise is centred on the step (a negative reserve
just before it, a positive one after), and no reserve is needed at all where starting early
suffices. Eq. 9 never lets an activation reach 0 again (the fall is exponential, time constant
2 t_deact at a = 0), so after a torque reversal the unloaded MTG decays and the other carries its
remainder: the rate bounds bind at every sign change of a DoF's torque, hence the co-contraction.
No solution can have less reserve than the torque beyond capacity (|a C| <= |C|).

The problem is not convex (the rate bounds are convex functions >= 0) and can have local minima;
the solvers below, from their different starts, agree on the real trial to 1e-7.

Solvers (measured on the 1500-frame trial on the shared 2-core machine):

* ``method="ipm"`` (default), :mod:`.dynamic_ipm`: a primal-dual interior-point method written for
  this structure -- all 14 DoFs at once, one banded Cholesky per iteration; no set-up. About
  1.6 s for the trial (27-64 iterations per DoF).
* ``method="ipopt"``, :mod:`.dynamic_ipopt`: the same NLP in another formulation through CasADi +
  IPOPT, the independent reference (the tests compare the two). Built once per number of frames
  with the data as parameters and reused for every DoF: 2.3 s of set-up, then 1.4-10 s per DoF
  (53-323 iterations), about 60 s for the trial.

Large reserve weights (issue 24): the multipliers of active constraints grow like W, so their
lambda / sigma in the Newton matrix like W^2 / mu, and from W ~ 1e4 (1e5 on the squat) the
banded Cholesky's cancellation exceeds the matrix's small part (lambda / sigma ~ 1e17 against
2 w ~ 2): "not positive definite" in floating point, though it is in exact arithmetic. Those
DoFs (:class:`.dynamic_ipm.Breakdown`), and any that does not converge in ``max_iter``, are handed
to IPOPT (LDL^T with pivoting) and named in the settings (``ipopt_dofs``); DoFs whose KKT error
stalls at rounding level within IPOPT's acceptable tolerance are accepted as IPOPT does
(``acceptable_dofs``). Capping lambda / sigma
(a dual regularisation of 1e-8 or 1e-10) instead stalls every DoF at 300 iterations. Measured
on the loaded shared machine, 1500-frame trial: W <= 1e3 all DoFs by this method, 1.2-1.8 s (IPOPT
alone 22-195 s, the same objective to 9 digits); W = 1e4 2 DoFs to IPOPT, 12-21 s (IPOPT alone
654 s); W = 1e5 2 to IPOPT, 3 acceptable, 23 s; W = 1e6 5 to IPOPT, 11 min. The bundled squat and
the Gait2354 walk: 0.1-3.8 s for every W (IPOPT alone 0.7-2.4 s).
"""

from __future__ import annotations

import time

import numpy as np

from lbmsk.errors import ArgumentError, SolverError
from lbmsk.muscle import equations as E
from lbmsk.muscle.activation import held_excitations
from lbmsk.optimisation.problem import Problem, Solution

RESERVE_PENALTY = 1e3  # W: cost of a reserve of the DoF's peak capacity, in fully active MTGs
RESERVE_QUADRATIC = 1e-3  # eps: keeps the reserve unique where the L1 penalty is flat
THETA = 0.5  # ā_k = THETA a_k + (1 - THETA) a_{k-1}: the implicit midpoint rule
DEFAULT_TOLERANCE = 1e-9
DEFAULT_MAX_ITER = {"ipm": 300, "ipopt": 3000}
METHODS = ("ipm", "ipopt")
_COMPLEX_STEP = 1e-30
_CURVATURE_STEP = 1e-4


def _rate_bounds(a, t_act: float, t_deact: float):
    """(fastest fall f(0, a), fastest rise f(1, a)) of Eq. 9 at activation ``a``, 1/s: the two
    branches of :func:`lbmsk.muscle.equations.activation_rate` (u = 0 is always on the falling
    branch, u = 1 on the rising one, for a in [0, 1]). Plain arithmetic, so ``a`` may be numpy
    (real, or complex for the complex-step derivatives) or CasADi symbols. Written once:
    :func:`lbmsk.muscle.equations.activation_rate_limits`."""

    return E.activation_rate_limits(a, t_act, t_deact)


def rate_function(t_act: float, t_deact: float):
    """a -> (F0, F1, F0', F1', F0'', F1'') of :func:`_rate_bounds` (derivatives None unless asked):
    first derivatives by complex step (exact to rounding), second by a one-sided second difference
    (error ~1e-4 relative; only the Newton matrix uses it)."""
    def evaluate(a, derivatives=False):
        if not derivatives:
            return _rate_bounds(a, t_act, t_deact) + (None,) * 4
        fall, rise = _rate_bounds(a + 1j * _COMPLEX_STEP, t_act, t_deact)
        # second differences inwards (three points on one side), so that Eq. 9's branch stays the same
        step = np.where(a < 0.5, _CURVATURE_STEP, -_CURVATURE_STEP)
        (fall_1, rise_1), (fall_2, rise_2) = (_rate_bounds(a + k * step, t_act, t_deact) for k in (1.0, 2.0))
        return (fall.real, rise.real, fall.imag / _COMPLEX_STEP, rise.imag / _COMPLEX_STEP,
                (fall_2 - 2 * fall_1 + fall.real) / step ** 2, (rise_2 - 2 * rise_1 + rise.real) / step ** 2)

    return evaluate


def solve_dynamic(problem: Problem, dt: np.ndarray, t_act: float, t_deact: float, *, method: str = "ipm",
                  tolerance: float = DEFAULT_TOLERANCE, max_iter: int | None = None,
                  reserve_penalty: float = RESERVE_PENALTY) -> Solution:
    """Solve ``problem`` (capacities (2, n, m) N*m, targets (n, m) N*m) with Eq. 9 between frames
    ``dt`` (s, (n - 1,)) for activation and deactivation time constants ``t_act``, ``t_deact`` (s).
    The solution carries ``excitations`` (2, n, m) from Eq. 9's exact inverse. ``max_iter``: per
    DoF, default 300 (ipm) or 3000 (ipopt); ``reserve_penalty``: W."""
    # deferred for start-up: lbmsk.optimisation.dynamic_ipm 4 ms
    from lbmsk.optimisation.dynamic_ipm import _Data, solve_ipm

    start = time.perf_counter()
    n, m = problem.n_frames, problem.n_dofs
    dt = np.asarray(dt, dtype=float)
    if n < 2:
        raise ArgumentError("time", "the dynamic solver needs at least two frames")
    if dt.shape != (n - 1,) or not np.all(np.isfinite(dt) & (dt > 0.0)):
        raise ArgumentError("dt", f"must hold {n - 1} positive time steps (s), got shape {dt.shape}")
    for name, value in (("t_act", t_act), ("t_deact", t_deact), ("reserve_penalty", reserve_penalty)):
        if not (np.isfinite(value) and value > 0.0):
            raise ArgumentError(name, f"must be > 0, got {value!r}")
    if method not in METHODS:
        raise ArgumentError("method", f"'{method}' is not one of {', '.join(METHODS)}")
    max_iter = DEFAULT_MAX_ITER[method] if max_iter is None else int(max_iter)
    if problem.rate_limits is not None:
        raise ArgumentError("rate_limits", "the dynamic solver imposes Eq. 9 itself: leave the tangent-line rate limits off")
    cap, w = problem.capacity, problem.weights
    peak = np.maximum(np.abs(cap).max(axis=(0, 1)), 1.0)  # R per DoF, N*m (>= 1 for DoFs without strength)
    data = _Data(cap[0].T / peak[:, None], cap[1].T / peak[:, None], problem.target.T / peak[:, None], dt, w,
                 problem.cocontraction, reserve_penalty, RESERVE_QUADRATIC, THETA, rate_function(t_act, t_deact))
    setup = time.perf_counter() - start
    # deferred for start-up: lbmsk.model.coordinates 3 ms
    from lbmsk.model.coordinates import JOINT_NAMES

    def names(mask):
        return [JOINT_NAMES[j] if m == len(JOINT_NAMES) else str(j) for j in np.flatnonzero(mask)]

    handed_over: list[str] = []
    acceptable_dofs: list[str] = []
    if method == "ipm":
        p, q, _, iterations, converged, broken, acceptable = solve_ipm(data, tol=tolerance, max_iter=max_iter)
        acceptable_dofs = names(acceptable)
        broken |= ~converged
        if broken.any():
            # DoFs whose Newton matrix the banded Cholesky cannot factorise, or that stall at
            # rounding level (large reserve weights): IPOPT's LDL^T with pivoting solves the same
            # NLP from the closed form
            handed_over = names(broken)
            if not _ipopt_available():
                raise SolverError(f"the dynamic solver's interior-point method failed at reserve weight {reserve_penalty:g} for "
                                  f"{', '.join(handed_over)} (Newton matrix not positive definite in floating point, or no convergence "
                                  f"in {max_iter} iterations); IPOPT would solve them: pip install 'lbmsk[symbolic]', or lower the reserve weight")
            # deferred for start-up: lbmsk.optimisation.dynamic_ipopt 1 ms
            from lbmsk.optimisation.dynamic_ipopt import solve_ipopt

            p_b, q_b, it_b, conv_b = solve_ipopt(data.subset(broken), t_act, t_deact, tol=tolerance,
                                                 max_iter=DEFAULT_MAX_ITER["ipopt"])
            p[broken], q[broken], iterations[broken], converged[broken] = p_b, q_b, it_b, conv_b
    else:
        # deferred for start-up: lbmsk.optimisation.dynamic_ipopt 1 ms
        from lbmsk.optimisation.dynamic_ipopt import solve_ipopt

        p, q, iterations, converged = solve_ipopt(data, t_act, t_deact, tol=tolerance, max_iter=max_iter)
    if not converged.all():
        raise SolverError(f"the dynamic solver ({method}) did not converge in {max_iter} iterations for {', '.join(names(~converged))}")
    activations = np.clip(np.stack([p.T, q.T]), 0.0, 1.0)
    reserves = data.reserve(p, q).T * peak
    solution = Solution(problem, activations, reserves, "dynamic", time.perf_counter() - start,
                        settings={"method": method, "tolerance": tolerance, "max_iter": max_iter,
                                  "reserve_penalty": reserve_penalty, "transcription": "implicit midpoint",
                                  "iterations": [int(i) for i in iterations], "setup_s": setup,
                                  "ipopt_dofs": handed_over, "acceptable_dofs": acceptable_dofs},
                        status="solved")
    solution.excitations = excitations_from_backward_differences(activations, dt, t_act, t_deact)
    return solution


def _ipopt_available() -> bool:
    try:
        import casadi  # noqa: F401
    except ImportError:
        return False
    return True


def excitations_from_backward_differences(activations: np.ndarray, dt: np.ndarray, t_act: float, t_deact: float) -> np.ndarray:
    """u_k from Eq. 9's exact inverse at ā_k with ȧ_k = (a_k - a_{k-1}) / h_k (the solver's
    transcription): the excitation held over (t_{k-1}, t_k]; the first frame takes the second's.
    (2, n, m) -> (2, n, m). One definition: :func:`lbmsk.muscle.activation.held_excitations`
    (THETA = 0.5, the midpoint)."""
    return held_excitations(activations, dt, t_act, t_deact)
