"""The horizon problem an NMPC step solves: Eq. 15 under Eq. 16 and Eqs. 9-12 over N intervals of
h seconds from a measured state, as a structured QP sequence (Gauss-Newton SQP) for HPIPM.

Transcription (pelvis and the joints not in ``free`` held; F = the free joints, n = |F|)::

    stage state  x_k = (θ_F, ω_F, a_F)      n + n + 2n     (rad, rad/s, 1; a_F: "+" MTGs, then "-")
    stage input  u_k = (ȧ_F, α_F)           2n + n         (1/s, rad/s²)
    gap          x_{k+1} = (θ_k + h ω_{k+1},  ω_k + h α_k,  a_k + h ȧ_k)          (linear)
    path         ID(θ_{k+1}, ω_{k+1}, α_k)_F = τ_MTG(θ_{k+1}, ω_{k+1}, a_{k+1})_F  (Eqs. 10, 12)
                 f(0, a_k) <= ȧ_k <= f(1, a_k)                                     (Eq. 9: u in [0, 1])
    bounds       Eq. 16 (:func:`lbmsk.control.bounds.bounds`): θ, ω, 0 <= a <= 1, ȧ's extremes
    cost         (1/T) Σ_k h L(x_{k+1}, ȧ_k) with L Eq. 15's integrand
                 (:func:`lbmsk.control.transcription.cost_integrand_function`)

The dynamics are backward Euler (semi-implicit: the path constraint holds at the end of the
interval, written in stage k's variables only), so that the gap is linear and every nonlinearity
sits in a stage's own rows: the block structure HPIPM's Riccati recursion exploits
(``[gap0 path0 gap1 path1 ...]`` over ``[x0 u0 x1 u1 ... xN]``). The rows of Eq. 10 come from
:func:`lbmsk.control.transcription.implicit_dynamics_function` (the model's one RNEA and Eq. 12).

Eq. 15 is a sum of squares of the variables, so its Hessian is a constant diagonal: the
Gauss-Newton SQP step is a QP with that Hessian and the constraints linearised at the current
iterate -- no second derivatives of the dynamics, the cost of each iteration one evaluation of the
constraints and their Jacobian (optionally compiled to C) and one HPIPM solve.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np

from lbmsk.errors import ArgumentError, InputError, SolverError
from lbmsk.model.coordinates import JOINT_NAMES, N_COORDINATES, N_JOINT_COORDINATES

QP_SOLVERS = ("hpipm", "qrqp", "osqp")
HPIPM_STATUS = {"0": "success", "1": "maximum iterations", "2": "minimum step length", "3": "NaN in the solution"}
ACCELERATION_BOUND = 1e4  # rad/s², a box HPIPM needs (it replaces infinities by 1e8)
RATE_ROW_BOUND = 100.0  # the rate rows (1/s times t_act) never exceed ~4; a finite box suits HPIPM
DYNAMICS_SCALE = 100.0  # N·m: the Eq. 10 rows in hundreds of N·m, O(1) for the QP


@dataclasses.dataclass
class StepSolution:
    """One horizon solve: ``status`` of the last QP, SQP ``iterations`` done, seconds spent
    evaluating the constraints (``eval_s``) and in the QP solver (``qp_s``), the constraint
    violation after the last step (``violation``, scaled rows) and the cost."""

    w: np.ndarray
    status: str
    success: bool
    iterations: int
    eval_s: float
    qp_s: float
    violation: float
    cost: float
    cpu_s: float = 0.0  # process CPU time of the whole solve: what a dedicated core would take

    @property
    def solve_s(self) -> float:
        return self.eval_s + self.qp_s


class HorizonProblem:
    """The structured QP sequence of the module doc for one subject.

    ``free`` names the joint coordinates the controller moves; ``q_hold`` (20,) the values at which
    everything else is held (m, rad); ``nodes`` N and ``step`` h (s); ``weights`` a
    :class:`lbmsk.control.weights.TrackingWeights`; ``limits`` a :class:`lbmsk.control.bounds.Bounds`;
    ``compile`` generates C for the constraint Jacobian and compiles it (needs a C compiler);
    ``qp_tolerance`` HPIPM's residual tolerances (1e-5 is ample for one SQP step of a control
    period; an offline solve to convergence wants ~1e-10)."""

    def __init__(self, model, params, free: Sequence[str], q_hold: np.ndarray, nodes: int, step: float, weights, limits,
                 *, qp_solver: str = "hpipm", compile: bool = False, qp_tolerance: float = 1e-5):
        # deferred for start-up: lbmsk.codegen.symbolic 51 ms, lbmsk.control.transcription 7 ms
        from lbmsk.codegen.symbolic import require_casadi
        from lbmsk.control.transcription import cost_integrand_function, implicit_dynamics_function, rate_constraints_expr

        cs = require_casadi()
        if qp_solver not in QP_SOLVERS:
            raise ArgumentError("qp_solver", f"unknown QP solver '{qp_solver}' (expected one of {', '.join(QP_SOLVERS)})")
        if int(nodes) < 1:
            raise ArgumentError("nodes", f"must be >= 1, got {nodes}")
        self.free = tuple(free)
        self.joint_index = np.array([JOINT_NAMES.index(name) for name in self.free], dtype=int)
        self.q_index = 6 + self.joint_index
        self.mtg_index = np.concatenate([self.joint_index, N_JOINT_COORDINATES + self.joint_index])
        n = self.n = len(self.free)
        self.nx, self.nu = 4 * n, 3 * n
        self.N, self.h = int(nodes), float(step)
        N, h, nx, nu = self.N, self.h, self.nx, self.nu
        self.q_hold = np.asarray(q_hold, float).copy()

        x, u = cs.SX.sym("x", nx), cs.SX.sym("u", nu)
        theta, omega, a = x[:n], x[n: 2 * n], x[2 * n:]
        adot, alpha = u[: 2 * n], u[2 * n:]
        omega1 = omega + h * alpha
        theta1 = theta + h * omega1
        a1 = a + h * adot
        x1 = cs.vertcat(theta1, omega1, a1)

        def full(values, base, index, size):
            entries = [cs.SX(float(v)) for v in base] if base is not None else [cs.SX(0.0)] * size
            for k, i in enumerate(index):
                entries[int(i)] = values[k]
            return cs.vertcat(*entries)

        q1 = full(theta1, self.q_hold, self.q_index, N_COORDINATES)
        qd1 = full(omega1, None, self.q_index, N_COORDINATES)
        qdd = full(alpha, None, self.q_index, N_COORDINATES)
        a_full1 = full(a1, None, self.mtg_index, 2 * N_JOINT_COORDINATES)
        dynamics = implicit_dynamics_function(model.skeleton, params, (), DYNAMICS_SCALE)
        defect = dynamics(q1, qd1, qdd, a_full1, cs.SX.zeros(6), cs.SX.zeros(0))[self.q_index.tolist()]
        rates = rate_constraints_expr(a, adot, limits.t_act, limits.t_deact)
        xn = cs.SX.sym("xn", nx)
        stage_rows = cs.vertcat(x1 - xn, defect, rates)  # [gap, path] as HPIPM orders them
        self.n_path = int(defect.numel() + rates.numel())
        stage = cs.Function("nmpc_stage", [x, u, xn], [stage_rows])

        # The whole horizon: w = [x0 u0 x1 u1 ... xN].
        nw = self.nw = (N + 1) * nx + N * nu
        W = cs.MX.sym("w", nw)
        starts = np.arange(N) * (nx + nu)
        X = cs.horzcat(*[W[int(s): int(s) + nx] for s in starts])
        U = cs.horzcat(*[W[int(s) + nx: int(s) + nx + nu] for s in starts])
        Xn = cs.horzcat(*[W[int(s) + nx + nu: int(s) + 2 * nx + nu] for s in starts])
        g = cs.vec(stage.map(N)(X, U, Xn))
        A = cs.jacobian(g, W)
        options = {}
        folder = None
        if compile:  # C code and library in a temporary folder, removed once loaded (never the cwd)
            import tempfile

            folder = tempfile.mkdtemp(prefix="lbmsk_nmpc_")
            options = {"jit": True, "compiler": "shell", "jit_cleanup": False,
                       "jit_options": {"flags": ["-O1"], "verbose": False, "directory": folder, "cleanup": False}}
        try:
            self._g_and_jacobian = cs.Function("nmpc_constraints", [W], [g, A], options)
        except RuntimeError as exc:
            raise InputError(f"compile: the constraint Jacobian could not be compiled to C ({str(exc).splitlines()[-1]}); "
                             "run without compiling, or install a C compiler") from None
        finally:
            if folder is not None:
                import shutil

                shutil.rmtree(folder, ignore_errors=True)
        self._g_only = cs.Function("nmpc_g", [W], [g])  # diagnostics only: not worth a second compilation
        self.A_sparsity = A.sparsity()
        self.ng = int(g.numel())

        # Constraint bounds per stage: gap = 0, Eq. 10 rows = 0, rate rows >= 0.
        n_rates = int(rates.numel())
        stage_lb = np.concatenate([np.zeros(nx + n), np.zeros(n_rates)])
        stage_ub = np.concatenate([np.zeros(nx + n), np.full(n_rates, RATE_ROW_BOUND)])  # finite: HPIPM's IPM
        self.lbg, self.ubg = np.tile(stage_lb, N), np.tile(stage_ub, N)

        # Variable bounds (Eq. 16).
        x_lb = np.concatenate([limits.q_lower[self.q_index], limits.qd_lower[self.q_index], np.zeros(2 * n)])
        x_ub = np.concatenate([limits.q_upper[self.q_index], limits.qd_upper[self.q_index], np.ones(2 * n)])
        u_lb = np.concatenate([np.full(2 * n, limits.rate_lower), np.full(n, -ACCELERATION_BOUND)])
        u_ub = np.concatenate([np.full(2 * n, limits.rate_upper), np.full(n, ACCELERATION_BOUND)])
        self.x_lb, self.x_ub = x_lb, x_ub
        self.lbx = np.concatenate([np.tile(np.concatenate([x_lb, u_lb]), N), x_lb])
        self.ubx = np.concatenate([np.tile(np.concatenate([x_ub, u_ub]), N), x_ub])

        # Eq. 15's constant diagonal Hessian, from its integrand (the same weights as lbmsk track).
        L = cost_integrand_function(weights, 1.0)
        qs, qds, acts, rates_s = cs.SX.sym("q", N_COORDINATES), cs.SX.sym("qd", N_COORDINATES), cs.SX.sym("a", 28), cs.SX.sym("ad", 28)
        z = cs.vertcat(qs, qds, acts, rates_s)
        hess = cs.Function("h", [z], [cs.hessian(L(qs, qds, acts, rates_s, cs.SX.zeros(6), cs.SX.zeros(N_COORDINATES),
                                                   cs.SX.zeros(N_COORDINATES)), z)[0]])
        diag = np.diag(np.asarray(hess(np.zeros(z.numel()))))
        hx = np.concatenate([diag[self.q_index], diag[N_COORDINATES + self.q_index], diag[40 + self.mtg_index]])
        hu = np.concatenate([diag[68 + self.mtg_index], np.full(n, 1e-9)])  # α: a regularisation only
        T = N * h
        stage_h = np.concatenate([np.zeros(nx), hu * h / T])
        self.hessian = np.concatenate([np.tile(stage_h, N), np.zeros(nx)])
        for k in range(N):  # x_{k+1} carries stage k's state cost
            start = (k + 1) * (nx + nu)
            self.hessian[start: start + nx] += hx * h / T
        self.hessian += 1e-9  # strictly convex in every variable (x0 is fixed by its bounds anyway)

        self._cs = cs
        self._H = cs.DM(cs.Sparsity.diag(nw), self.hessian)
        self.qp_solver = qp_solver
        qp_options: dict = {"error_on_fail": False}
        if qp_solver == "hpipm":
            qp_options.update({"N": N, "nx": [nx] * (N + 1), "nu": [nu] * N + [0], "ng": [self.n_path] * N + [0],
                               "hpipm": {"iter_max": 100, "res_g_max": qp_tolerance, "res_b_max": qp_tolerance,
                                         "res_d_max": qp_tolerance, "res_m_max": qp_tolerance}})
        elif qp_solver == "osqp":
            qp_options.update({"osqp": {"verbose": False, "polish": True, "max_iter": 20000, "eps_abs": 1e-7, "eps_rel": 1e-7},
                               "warm_start_primal": True})
        else:
            qp_options.update({"print_iter": False, "print_header": False, "print_info": False})
        self._qp = cs.conic("nmpc_qp", qp_solver, {"h": cs.Sparsity.diag(nw), "a": self.A_sparsity}, qp_options)

    # -- layout -------------------------------------------------------------------------------

    def state_slice(self, k: int) -> slice:
        start = k * (self.nx + self.nu)
        return slice(start, start + self.nx)

    def input_slice(self, k: int) -> slice:
        start = k * (self.nx + self.nu) + self.nx
        return slice(start, start + self.nu)

    def split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(states (N+1, nx), inputs (N, nu)) of a decision vector."""
        states = np.stack([w[self.state_slice(k)] for k in range(self.N + 1)])
        inputs = np.stack([w[self.input_slice(k)] for k in range(self.N)])
        return states, inputs

    def join(self, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        w = np.empty(self.nw)
        for k in range(self.N + 1):
            w[self.state_slice(k)] = states[k]
        for k in range(self.N):
            w[self.input_slice(k)] = inputs[k]
        return w

    def target(self, theta_ref: np.ndarray, omega_ref: np.ndarray) -> np.ndarray:
        """The decision vector the cost pulls toward: the reference θ, ω (N+1, n) at the nodes, a = 0, ȧ = 0."""
        states = np.zeros((self.N + 1, self.nx))
        states[:, : self.n], states[:, self.n: 2 * self.n] = theta_ref, omega_ref
        return self.join(states, np.zeros((self.N, self.nu)))

    # -- solving ------------------------------------------------------------------------------

    def solve(self, x0: np.ndarray, w: np.ndarray, target: np.ndarray, max_iter: int, tol: float = 1e-6) -> StepSolution:
        """Up to ``max_iter`` Gauss-Newton SQP steps from ``w`` with the initial state fixed at ``x0``;
        stops early when the step's largest entry is below ``tol``."""
        cpu_start = time.process_time()
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        x0 = np.clip(np.asarray(x0, float), self.x_lb, self.x_ub)
        lbx[: self.nx] = ubx[: self.nx] = x0
        w = np.clip(np.array(w, float), lbx, ubx)
        eval_s = qp_s = 0.0
        status, success, done = "not run", False, 0
        for it in range(max(1, int(max_iter))):
            start = time.perf_counter()
            g, A = self._g_and_jacobian(w)
            g = np.asarray(g).ravel()
            mid = time.perf_counter()
            gradient = self.hessian * (w - target)
            solution = self._qp(h=self._H, g=gradient, a=A, lba=self.lbg - g, uba=self.ubg - g, lbx=lbx - w, ubx=ubx - w)
            qp_s += time.perf_counter() - mid
            eval_s += mid - start
            stats = self._qp.stats()
            success = bool(stats.get("success", False))
            status = str(stats.get("return_status", "unknown"))
            status = HPIPM_STATUS.get(status, status) if self.qp_solver == "hpipm" else status
            done = it + 1
            step = np.asarray(solution["x"]).ravel()
            if not np.isfinite(step).all():
                success, status = False, f"{status} (non-finite step)"
                break
            w = np.clip(w + step, lbx, ubx)
            if np.abs(step).max() < tol:
                break
        start = time.perf_counter()
        g = np.asarray(self._g_only(w)).ravel()
        eval_s += time.perf_counter() - start
        violation = float(np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0).max()) if g.size else 0.0
        cost = float(0.5 * np.sum(self.hessian * (w - target) ** 2))
        return StepSolution(w, status, success, done, eval_s, qp_s, violation, cost, time.process_time() - cpu_start)


def require_finite(values: np.ndarray, what: str) -> np.ndarray:
    values = np.asarray(values, float)
    if not np.isfinite(values).all():
        raise SolverError(f"{what} is not finite")
    return values
