"""A banded primal-dual interior-point method for the time-coupled problem of :mod:`.dynamic`.

Per DoF the unknowns are, frame by frame, p = a+_k, q = a-_k and t_k >= |s_k|, with the reserve in
units of the DoF's peak capacity R eliminated through the torque balance,
s_k = tau_k / R - p C+_k / R - q C-_k / R (so the balance holds exactly). Minimise

    f = sum_k  w+ p^2 + w- q^2 + c p q + W t + eps s^2

subject to (every constraint written sigma(x) >= 0)

    p, 1 - p, q, 1 - q, t - s, t + s                                  (per frame)
    Δ_k - h_k F0(ā_k),  h_k F1(ā_k) - Δ_k      for a in (p, q), k >= 1 (Eq. 9 rate bounds)

with Δ_k = a_k - a_{k-1}, ā_k = θ a_k + (1 - θ) a_{k-1} and F0 = f(0, ·) <= 0, F1 = f(1, ·) >= 0
the fastest fall and rise (:func:`.dynamic._rate_bounds`).

Why a method of its own: the Newton matrix is banded. With t_k eliminated (it couples with p_k,
q_k only) and (p_k, q_k) ordered frame after frame, DoF after DoF, it has bandwidth 2, so a step
of all 14 DoFs costs one banded Cholesky (LAPACK pbtrf/pbtrs) of 2 x 14 x n unknowns, O(n): about
4 ms for 1500 frames. IPOPT through CasADi (:mod:`.dynamic_ipopt`, the reference) spends 10-70 ms
per iteration, 50-320 iterations per DoF and 2.3 s of symbolic set-up on the same trial.

The method: a feasible primal-dual barrier method. Iterates stay strictly inside every constraint;
the start is every activation at 0.3 (strictly inside the rate bounds: Δ = 0) with t centred so
that the reserve bounds' multipliers sum to W. Newton steps on the barrier problem use the
primal-dual Hessian H_L + sum (lambda / sigma) grad sigma grad sigma^T; Armijo backtracking on the
barrier function with a fraction-to-boundary rule on every sigma (primal and dual steps apart);
mu decreased per DoF as IPOPT's monotone mode (when the barrier problem is solved to 10 mu:
mu <- min(0.2 mu, mu^1.5)) from mu = 100. Converged DoFs leave the iteration. The rate
constraints are convex functions >= 0 (a non-convex set); their curvature enters H_L with a
negative sign. It is kept unless the matrix is then not positive definite; then that step drops
it, which still gives a descent direction of the barrier function. Stops when the scaled KKT error
(IPOPT's: dual residual and complementarity over s_d; primal feasibility holds by construction)
is below ``tol``.

Measured on the real 1500-frame trial: 27-64 iterations per DoF (the ankle DoFs the most), about
1.6 s for all 14 DoFs, activations within 1e-7 of IPOPT's. Choices measured and left: a start at
the closed form (clipped into the rate bounds) with mu = 1e-2 to 1 stalls with steps of ~1e-3 for
hundreds of iterations (its multipliers are far from dual feasible); mu schedules 0.05-0.2 and
exponents 1.5-1.8 change nothing (61-67 iterations); Mehrotra's predictor-corrector needs 45 but
on ankle_eversion_l ends in another local minimum (cost 1e-5 higher, activations 1e-2 apart) --
the problem is not convex and has them; the monotone path and IPOPT from the closed form agree.
Two threads or two processes over the DoFs did not pay on the shared 2-core machine (2.8-2.9 s
against 2.6-2.7 s serial at load 4).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# (a, derivatives) -> F0, F1 and, with derivatives, F0', F1', F0'', F1'' (else None)
RateFunction = Callable[[np.ndarray, bool], tuple]

FRACTION_TO_BOUNDARY = 0.99
ARMIJO = 1e-4
KAPPA_EPSILON = 10.0  # solve each barrier problem to KAPPA_EPSILON * mu
KAPPA_SIGMA = 1e10  # dual safeguard: lambda within [mu / (K sigma), K mu / sigma]
MU_FACTOR, MU_POWER = 0.2, 1.5  # IPOPT monotone: mu <- max(tol / 10, min(0.2 mu, mu^1.5))
MU_INIT = 100.0  # with START_ACTIVATION: 30-64 iterations on the trial (10 to 1000: the same +-10 %)
START_ACTIVATION = 0.3  # the interior start, every activation (0.1-0.5: the same +-10 %)
# IPOPT's acceptable termination (acceptable_tol, acceptable_iter): a DoF whose scaled KKT error
# stays within 1e-6 for 15 iterations has converged as far as rounding lets it. With reserve
# weights >= 1e5 the dual residual sums terms of size W, and its floor (measured: 1e-5, scaled
# 3e-9, on ankle_eversion_r of the 1500-frame trial at W = 1e5, the cost constant to 11 digits for
# 160 iterations) lies above the default tolerance 1e-9.
ACCEPTABLE_TOLERANCE, ACCEPTABLE_ITERATIONS = 1e-6, 15
# A DoF still not converged after this many iterations at the smallest mu has stalled at rounding
# level (W = 1e6 on the 1500-frame trial: 300 iterations without progress): it leaves as broken.
STALLED_ITERATIONS = 40


class _Data:
    """Scaled data of the DoFs: (m, n) arrays cp = C+/R >= 0, cn = C-/R <= 0, tau = tau/R; h (n-1,) s."""

    def __init__(self, cp, cn, tau, h, weights, cocontraction, penalty, quadratic, theta, rates: RateFunction):
        self.cp, self.cn, self.tau, self.h = cp, cn, tau, np.asarray(h, dtype=float)[None, :]
        self.wp, self.wn = np.asarray(weights[0], dtype=float)[:, None], np.asarray(weights[1], dtype=float)[:, None]
        self.cc, self.W, self.eps, self.theta, self.rates = cocontraction, penalty, quadratic, theta, rates

    def subset(self, rows: np.ndarray) -> _Data:
        return _Data(self.cp[rows], self.cn[rows], self.tau[rows], self.h[0], (self.wp[rows, 0], self.wn[rows, 0]),
                     self.cc, self.W, self.eps, self.theta, self.rates)

    def reserve(self, p, q):
        return self.tau - self.cp * p - self.cn * q

    def cost(self, p, q, t):
        s = self.reserve(p, q)
        return (self.wp * p * p + self.wn * q * q + self.cc * p * q + self.W * t + self.eps * s * s).sum(axis=1)

    def cost_gradient(self, p, q, t):
        s = self.reserve(p, q)
        return (2 * self.wp * p + self.cc * q - 2 * self.eps * s * self.cp,
                2 * self.wn * q + self.cc * p - 2 * self.eps * s * self.cn, np.full_like(t, self.W))

    def sigmas(self, p, q, t, *, derivatives=False):
        """The ten constraint values (list of (m, n) or (m, n - 1) arrays) and, with ``derivatives``,
        per rate constraint (d sigma / d a_k, d sigma / d a_{k-1}, d2 sigma / d abar2 >= 0)."""
        s = self.reserve(p, q)
        th, h = self.theta, self.h
        a = np.stack([p, q])
        delta = a[:, :, 1:] - a[:, :, :-1]
        f0, f1, d0, d1, c0, c1 = self.rates(th * a[:, :, 1:] + (1.0 - th) * a[:, :, :-1], derivatives)
        fall, rise = delta - h * f0, h * f1 - delta
        values = [p, 1.0 - p, q, 1.0 - q, t - s, t + s, fall[0], rise[0], fall[1], rise[1]]
        if not derivatives:
            return values
        fall_k, fall_km, fall_c = 1.0 - th * h * d0, -1.0 - (1.0 - th) * h * d0, -h * c0
        rise_k, rise_km, rise_c = th * h * d1 - 1.0, (1.0 - th) * h * d1 + 1.0, h * c1
        parts = [(fall_k[i], fall_km[i], fall_c[i]) if j == 0 else (rise_k[i], rise_km[i], rise_c[i])
                 for i in (0, 1) for j in (0, 1)]
        return values, parts


def _weighted_gradient(data: _Data, weights, parts):
    """sum_i weights_i grad sigma_i as (d/dp, d/dq, d/dt)."""
    gp = weights[0] - weights[1] + data.cp * (weights[4] - weights[5])
    gq = weights[2] - weights[3] + data.cn * (weights[4] - weights[5])
    gt = weights[4] + weights[5]
    for g, first in ((gp, 6), (gq, 8)):
        for i in (first, first + 1):
            dk, dkm, _ = parts[i - 6]
            g[:, 1:] += weights[i] * dk
            g[:, :-1] += weights[i] * dkm
    return gp, gq, gt


def _reduced_matrix(data: _Data, lam, ratio, parts, curvature: bool) -> np.ndarray:
    """Upper band (3, m * n * 2) of the Newton matrix H_L + sum (lambda / sigma) grad sigma grad sigma^T
    with t eliminated (its block is diagonal: t_k couples with p_k, q_k only), variables ordered
    (p_k, q_k) frame after frame and DoF after DoF; H_L's negative curvature from the rate
    constraints only with ``curvature``. The reserve bounds enter as 4 r4 r5 / (r4 + r5), the
    Schur complement written without its cancellation."""
    m, n = data.tau.shape
    th = data.theta
    h45 = 4.0 * ratio[4] * ratio[5] / (ratio[4] + ratio[5])
    ab = np.zeros((3, m, n, 2))
    ab[2, :, :, 0] = 2 * data.wp + 2 * data.eps * data.cp ** 2 + ratio[0] + ratio[1] + h45 * data.cp ** 2
    ab[2, :, :, 1] = 2 * data.wn + 2 * data.eps * data.cn ** 2 + ratio[2] + ratio[3] + h45 * data.cn ** 2
    ab[1, :, :, 1] = data.cc + (2 * data.eps + h45) * data.cp * data.cn  # (p_k, q_k)
    for var, first in ((0, 6), (1, 8)):
        diag, upper = ab[2, :, :, var], ab[0, :, 1:, var]  # upper: (a_{k-1}, a_k)
        for i in (first, first + 1):
            dk, dkm, c2 = parts[i - 6]
            diag[:, 1:] += ratio[i] * dk * dk
            diag[:, :-1] += ratio[i] * dkm * dkm
            upper += ratio[i] * dk * dkm
            if curvature:
                diag[:, 1:] -= lam[i] * c2 * th * th
                diag[:, :-1] -= lam[i] * c2 * (1 - th) ** 2
                upper -= lam[i] * c2 * th * (1 - th)
    return ab


class Breakdown(ArithmeticError):
    """The Newton matrix of one DoF (``row``, in the DoFs still iterating) is not positive
    definite in floating point even without H_L's curvature (it is in exact arithmetic: a sum of
    positive semi-definite terms and 2 w I). Happens when active constraints' lambda / sigma reach
    ~1e16 times the activation weights -- reserve weights >= 1e4 (lambda ~ W, so lambda / sigma ~ W^2 / mu)
    -- and the cancellation in eliminating their rank-one terms exceeds the matrix's small part."""

    def __init__(self, row: int):
        super().__init__(f"the Newton matrix of DoF row {row} is not positive definite in floating point")
        self.row = row


class _Newton:
    """The factorised Newton matrix (banded Cholesky), with H_L's curvature when the matrix stays
    positive definite with it; solves for (dp, dq, dt) from right-hand sides (-grad phi)."""

    def __init__(self, data: _Data, lam, values, parts):
        from scipy.linalg.lapack import dpbtrf

        self.data, self.parts = data, parts
        self.ratio = [l / v for l, v in zip(lam, values)]
        r_sum = self.ratio[4] + self.ratio[5]
        self.r_sum, self.share = r_sum, (self.ratio[4] - self.ratio[5]) / r_sum
        for curvature in (True, False):
            self.factor, info = dpbtrf(_reduced_matrix(data, lam, self.ratio, parts, curvature).reshape(3, -1), lower=0)
            if info == 0:
                break
        else:  # info: the first column (1-based) whose pivot is not positive; 2 n columns per DoF
            raise Breakdown((info - 1) // (2 * data.tau.shape[1]))

    def solve(self, rhs):
        from scipy.linalg.lapack import dpbtrs

        data = self.data
        m, n = data.tau.shape
        rp, rq, rt = rhs
        reduced = np.stack([rp - data.cp * self.share * rt, rq - data.cn * self.share * rt], axis=2).reshape(-1)
        solution, _ = dpbtrs(self.factor, reduced, lower=0)
        step = solution.reshape(m, n, 2)
        dp, dq = step[..., 0], step[..., 1]
        return dp, dq, rt / self.r_sum - self.share * (data.cp * dp + data.cn * dq)

    def direction(self, grad, lam, values, targets):
        """(-grad phi, dx, dsigma, dlambda) of the step towards lambda sigma = targets (list like values)."""
        weights = [c / v for c, v in zip(targets, values)]
        rhs = [b - g for g, b in zip(grad, _weighted_gradient(self.data, weights, self.parts))]
        dx = self.solve(rhs)
        ds = _sigma_directions(self.data, *dx, self.parts)
        dl = [w - l - r * d for w, l, r, d in zip(weights, lam, self.ratio, ds)]
        return rhs, dx, ds, dl


def _max_step(values, directions, tau):
    """Largest alpha <= 1 with values + alpha directions >= (1 - tau) values, per DoF."""
    alpha = np.ones(values[0].shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        for v, d in zip(values, directions):
            alpha = np.minimum(alpha, np.where(d < 0.0, -tau * v / d, np.inf).min(axis=1))
    return alpha


def _sigma_directions(data: _Data, dp, dq, dt, parts):
    """The linearised change of every sigma along (dp, dq, dt)."""
    torque = data.cp * dp + data.cn * dq  # = -ds
    out = [dp, -dp, dq, -dq, dt + torque, dt - torque]
    for i, d in ((0, dp), (1, dp), (2, dq), (3, dq)):
        dk, dkm, _ = parts[i]
        out.append(dk * d[:, 1:] + dkm * d[:, :-1])
    return out


def _barrier(cost, values, mu):
    """The barrier function per DoF from the cost and (strictly positive) constraint values."""
    return cost - mu * sum(np.log(v).sum(axis=1) for v in values)


def _max_abs(arrays):
    return np.max([np.abs(a).max(axis=1) for a in arrays], axis=0)


def _centred_bound(data: _Data, p, q, mu):
    """t = |s| + d with mu / d + mu / (d + 2 |s|) = W: the reserve bounds' multipliers mu / sigma
    then sum to the penalty W, as they must at a solution."""
    s = np.abs(data.reserve(p, q))
    b = 2 * data.W * s - 2 * mu
    d = (-b + np.sqrt(b * b + 8 * data.W * mu * s)) / (2 * data.W)
    return s + np.where(s > 0, np.maximum(d, 1e-300), 2 * mu / data.W)


def solve_ipm(data: _Data, *, tol: float, max_iter: int, start=None, mu_init: float = MU_INIT):
    """Solve every DoF; returns (p, q, t) ((m, n) each), iterations, convergence, breakdown
    (:class:`Breakdown`) and convergence to the acceptable level only (:data:`ACCEPTABLE_TOLERANCE`)
    per DoF. Converged and broken-down DoFs leave the iteration (the arrays shrink to the others)."""
    m, n = data.tau.shape
    out = [np.empty((m, n)) for _ in range(3)]
    iterations = np.zeros(m, dtype=int)
    converged = np.zeros(m, dtype=bool)
    broken = np.zeros(m, dtype=bool)
    acceptable = np.zeros(m, dtype=bool)  # converged to ACCEPTABLE_TOLERANCE only
    streak = np.zeros(m, dtype=int)  # consecutive iterations within ACCEPTABLE_TOLERANCE
    at_floor = np.zeros(m, dtype=int)  # consecutive iterations at the smallest mu
    rows = np.arange(m)
    x: list[np.ndarray] = [np.full((m, n), START_ACTIVATION), np.full((m, n), START_ACTIVATION)] if start is None else list(start)
    mu = np.full(m, mu_init)
    x.append(_centred_bound(data, x[0], x[1], mu[:, None]))
    lam = [mu[:, None] / v for v in data.sigmas(*x)]
    n_constraints = sum(l.shape[1] for l in lam)
    values, parts = data.sigmas(*x, derivatives=True)
    # deferred for start-up: lbmsk.optimisation.solver_progress 1 ms
    from lbmsk.optimisation.solver_progress import active

    progress = active()  # iterates stay feasible: the KKT error is what falls
    if progress is not None:
        progress.start(f"so dynamic, interior point, {m} DoFs", "KKT error")
    for iteration in range(max_iter):
        grad = data.cost_gradient(*x)
        dual = _max_abs([g - l for g, l in zip(grad, _weighted_gradient(data, lam, parts))])
        sd = np.maximum(100.0, sum(l.sum(axis=1) for l in lam) / n_constraints) / 100.0  # IPOPT's s_d
        products = [l * v for l, v in zip(lam, values)]
        error = np.maximum(dual, _max_abs(products)) / sd
        if progress is not None:
            progress.update(iteration, float(data.cost(*x).sum()), float(error.max()), f", {rows.size} DoFs left")
        streak[rows] = np.where(error <= ACCEPTABLE_TOLERANCE, streak[rows] + 1, 0)
        done = (error <= tol) | (streak[rows] >= ACCEPTABLE_ITERATIONS)
        if done.any():
            acceptable[rows[done & (error > tol)]] = True
            for target, v in zip(out, x):
                target[rows[done]] = v[done]
            converged[rows[done]] = True
            keep = ~done
            if not keep.any():
                break
            rows, mu, sd, dual = rows[keep], mu[keep], sd[keep], dual[keep]
            data = data.subset(keep)
            x, lam, values, grad, products = ([v[keep] for v in group] for group in (x, lam, values, grad, products))
            parts = [tuple(v[keep] for v in part) for part in parts]
        # decrease mu where its barrier problem is solved (several times in a row if need be)
        for _ in range(5):
            error = np.maximum(dual, _max_abs([pr - mu[:, None] for pr in products])) / sd
            ready = (error <= KAPPA_EPSILON * mu) & (mu > tol / 10)
            if not ready.any():
                break
            mu = np.where(ready, np.maximum(tol / 10, np.minimum(MU_FACTOR * mu, mu ** MU_POWER)), mu)
        while True:
            try:
                newton = _Newton(data, lam, values, parts)
                break
            except Breakdown as failed:  # that DoF leaves the iteration (not converged, broken)
                keep = np.arange(rows.size) != failed.row
                broken[rows[~keep]] = True
                for target, v in zip(out, x):
                    target[rows[~keep]] = v[~keep]
                if not keep.any():
                    return out[0], out[1], out[2], iterations, converged, broken, acceptable
                rows, mu, sd, dual = rows[keep], mu[keep], sd[keep], dual[keep]
                data = data.subset(keep)
                x, lam, values, grad, products = ([v[keep] for v in group] for group in (x, lam, values, grad, products))
                parts = [tuple(v[keep] for v in part) for part in parts]
        targets = [np.broadcast_to(mu[:, None], v.shape) for v in values]
        rhs, dx, ds, dls = newton.direction(grad, lam, values, targets)
        slope = sum((r * d).sum(axis=1) for r, d in zip(rhs, dx))  # -grad phi . dx >= 0
        tau = np.maximum(FRACTION_TO_BOUNDARY, 1.0 - mu)[:, None]
        alpha = _max_step(values, ds, tau)
        phi0 = _barrier(data.cost(*x), values, mu)
        accepted = np.zeros(rows.size, dtype=bool)
        for _ in range(40):  # backtracking, per DoF
            trial = [v + alpha[:, None] * d for v, d in zip(x, dx)]
            trial_values = data.sigmas(*trial)
            ok = ~accepted
            for v_new, v in zip(trial_values, values):
                ok &= (v_new >= (1.0 - tau) * v).all(axis=1)
            safe = [np.where(ok[:, None], v_new, 1.0) for v_new in trial_values]  # log only where positive
            ok &= _barrier(data.cost(*trial), safe, mu) <= phi0 - ARMIJO * alpha * slope + 1e-14 * np.abs(phi0)
            if ok.any():
                x = [np.where(ok[:, None], t_, v) for t_, v in zip(trial, x)]
            accepted |= ok
            if accepted.all():
                break
            alpha = np.where(accepted, alpha, 0.5 * alpha)
        alpha = np.where(accepted, alpha, 0.0)
        # dual step, fraction to boundary
        alpha_d = _max_step(lam, dls, tau)
        values, parts = data.sigmas(*x, derivatives=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = [np.clip(l + alpha_d[:, None] * dl, mu[:, None] / (KAPPA_SIGMA * v), KAPPA_SIGMA * mu[:, None] / v)
                   for l, dl, v in zip(lam, dls, values)]
        iterations[rows] += 1
        at_floor[rows] = np.where(mu <= tol / 10, at_floor[rows] + 1, 0)
        # a slack that rounds to 0 (t - |s| below the resolution of t when mu / W is ~1e-16 of the
        # reserve) ends the barrier method for that DoF: broken, as a Newton matrix that fails
        interior = np.logical_and.reduce([(v > 0.0).all(axis=1) & np.isfinite(l).all(axis=1) for v, l in zip(values, lam)])
        interior &= at_floor[rows] < STALLED_ITERATIONS  # stalled at rounding level: broken too
        if not interior.all():
            broken[rows[~interior]] = True
            for target, v in zip(out, x):
                target[rows[~interior]] = v[~interior]
            if not interior.any():
                return out[0], out[1], out[2], iterations, converged, broken, acceptable
            rows, mu = rows[interior], mu[interior]
            data = data.subset(interior)
            x, lam, values = ([v[interior] for v in group] for group in (x, lam, values))
            parts = [tuple(v[interior] for v in part) for part in parts]
    else:
        for target, v in zip(out, x):
            target[rows] = v
    return out[0], out[1], out[2], iterations, converged, broken, acceptable
