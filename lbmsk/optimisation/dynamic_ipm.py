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

Why a method of its own: the Newton matrix of this problem is banded (variables ordered
(p_k, q_k, t_k) frame after frame: bandwidth 3), so a step costs one banded Cholesky (LAPACK pbtrf)
of all 14 DoFs at once, O(n) -- about a millisecond for 1500 frames -- where IPOPT through CasADi
spent 40-70 ms per iteration plus 1.5 s of symbolic set-up per DoF.

The method: a feasible primal-dual barrier method (iterates stay strictly inside every constraint,
from a start built frame by frame inside the rate bounds), Newton steps on the barrier problem
with the primal-dual Hessian H_L + sum (lambda / sigma) grad sigma grad sigma^T, Armijo
backtracking on the barrier function with a fraction-to-boundary rule on every sigma, and the
barrier parameter mu decreased per DoF (Fiacco-McCormick, as IPOPT's monotone mode) when the
barrier problem is solved to 10 mu. The rate constraints are convex functions >= 0 (a non-convex
set); their curvature enters H_L with a negative sign. It is kept (quadratic convergence) unless
the matrix is then not positive definite; then it is dropped for that step, which still gives a
descent direction of the barrier function. Stops when the scaled KKT error (IPOPT's definition:
dual residual and complementarity, primal feasibility holding by construction) is below ``tol``.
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
MU_INIT = float(__import__('os').environ.get('MU0', '1e-2'))
import os
_DEBUG = int(os.environ['IPMDEBUG']) if 'IPMDEBUG' in os.environ else None


class _Data:
    """Scaled data of all DoFs: (m, n) arrays cp = C+/R >= 0, cn = C-/R <= 0, tau = tau/R; h (n-1,) s."""

    def __init__(self, cp, cn, tau, h, weights, cocontraction, penalty, quadratic, theta, rates: RateFunction):
        self.cp, self.cn, self.tau, self.h = cp, cn, tau, np.asarray(h, dtype=float)[None, :]
        self.wp, self.wn = weights[0][:, None], weights[1][:, None]
        self.cc, self.W, self.eps, self.theta, self.rates = cocontraction, penalty, quadratic, theta, rates

    def reserve(self, p, q):
        return self.tau - self.cp * p - self.cn * q

    def cost(self, p, q, t):
        s = self.reserve(p, q)
        return (self.wp * p * p + self.wn * q * q + self.cc * p * q + self.W * t + self.eps * s * s).sum(axis=1)

    def cost_gradient(self, p, q, t):
        s = self.reserve(p, q)
        return (2 * self.wp * p + self.cc * q - 2 * self.eps * s * self.cp,
                2 * self.wn * q + self.cc * p - 2 * self.eps * s * self.cn, np.full_like(t, self.W))

    def sigmas(self, p, q, t, derivatives=False):
        """The ten constraint values (list of (m, n) or (m, n - 1) arrays) and, with ``derivatives``,
        per rate constraint (d sigma / d a_k, d sigma / d a_{k-1}, d2 sigma / d abar2 >= 0)."""
        s = self.reserve(p, q)
        values = [p, 1.0 - p, q, 1.0 - q, t - s, t + s]
        parts = []
        th, h = self.theta, self.h
        for a in (p, q):
            delta = a[:, 1:] - a[:, :-1]
            f0, f1, d0, d1, c0, c1 = self.rates(th * a[:, 1:] + (1.0 - th) * a[:, :-1], derivatives)
            values += [delta - h * f0, h * f1 - delta]
            if derivatives:
                parts += [(1.0 - th * h * d0, -1.0 - (1.0 - th) * h * d0, -h * c0),
                          (th * h * d1 - 1.0, (1.0 - th) * h * d1 + 1.0, h * c1)]
        return (values, parts) if derivatives else values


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


def _newton_matrix(data: _Data, lam, ratio, parts, curvature: bool) -> np.ndarray:
    """Upper band (4, m * n * 3) of H_L + sum (lambda / sigma) grad sigma grad sigma^T, variables
    ordered (p_k, q_k, t_k) frame after frame and DoF after DoF; H_L's negative curvature from the
    rate constraints only with ``curvature``."""
    m, n = data.tau.shape
    th = data.theta
    r45 = ratio[4] + ratio[5]
    ab = np.zeros((4, m, n, 3))
    ab[3, :, :, 0] = 2 * data.wp + 2 * data.eps * data.cp ** 2 + ratio[0] + ratio[1] + r45 * data.cp ** 2
    ab[3, :, :, 1] = 2 * data.wn + 2 * data.eps * data.cn ** 2 + ratio[2] + ratio[3] + r45 * data.cn ** 2
    ab[3, :, :, 2] = r45
    ab[2, :, :, 1] = data.cc + 2 * data.eps * data.cp * data.cn + r45 * data.cp * data.cn  # (p_k, q_k)
    ab[2, :, :, 2] = data.cn * (ratio[4] - ratio[5])  # (q_k, t_k)
    ab[1, :, :, 2] = data.cp * (ratio[4] - ratio[5])  # (p_k, t_k)
    for var, first in ((0, 6), (1, 8)):
        diag, upper = ab[3, :, :, var], ab[0, :, 1:, var]  # upper: (a_{k-1}, a_k)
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


def _sigma_directions(data: _Data, dp, dq, dt, parts):
    """The linearised change of every sigma along (dp, dq, dt)."""
    torque = data.cp * dp + data.cn * dq  # = -ds
    out = [dp, -dp, dq, -dq, dt + torque, dt - torque]
    for i, d in ((0, dp), (1, dp), (2, dq), (3, dq)):
        dk, dkm, _ = parts[i]
        out.append(dk * d[:, 1:] + dkm * d[:, :-1])
    return out


def _barrier(data: _Data, x, mu):
    """The barrier function per DoF, +inf where a constraint is not strictly satisfied."""
    total = data.cost(*x)
    for v in data.sigmas(*x):
        positive = v > 0.0
        logs = np.log(np.where(positive, v, 1.0)).sum(axis=1)
        total = np.where(positive.all(axis=1), total - mu * logs, np.inf)
    return total


def _centred_bound(data: _Data, p, q, mu: float):
    """t = |s| + d with mu / d + mu / (d + 2 |s|) = W: the reserve bounds' multipliers then sum to
    the penalty W, as they must at a solution (the start has no dual infeasibility in t)."""
    s = np.abs(data.reserve(p, q))
    b = 2 * data.W * s - 2 * mu
    d = (-b + np.sqrt(b * b + 8 * data.W * mu * s)) / (2 * data.W)
    d = np.where(s > 0, d, 2 * mu / data.W)
    return s + np.maximum(d, 1e-300)


def _reserve_multipliers(data: _Data, x):
    """(W + nu) / 2, (W - nu) / 2 with nu the torque balance's multiplier estimated by least squares
    from the cost gradient (|nu| <= 0.9 W)."""
    gp, gq, _ = data.cost_gradient(*x)
    nu = (gp * data.cp + gq * data.cn) / np.maximum(data.cp ** 2 + data.cn ** 2, 1e-300)
    nu = np.clip(nu, -0.9 * data.W, 0.9 * data.W)
    return 0.5 * (data.W + nu), 0.5 * (data.W - nu)


def _max_abs(arrays):
    return np.max([np.abs(a).max(axis=1) for a in arrays], axis=0)


def solve_ipm(data: _Data, x, *, tol: float, max_iter: int):
    """Solve from the strictly feasible x = (p, q, t) ((m, n) each); returns (p, q, t, iterations
    per DoF, converged per DoF)."""
    from scipy.linalg import LinAlgError, cho_solve_banded, cholesky_banded

    x = [np.array(v, dtype=float) for v in x]
    m, n = data.tau.shape
    mu = np.full(m, MU_INIT)
    x[2] = _centred_bound(data, x[0], x[1], MU_INIT)
    lam = [mu[:, None] / v for v in data.sigmas(*x)]
    iterations = np.zeros(m, dtype=int)
    done = np.zeros(m, dtype=bool)
    n_constraints = sum(l.shape[1] for l in lam)
    for _ in range(max_iter):
        values, parts = data.sigmas(*x, derivatives=True)
        grad = data.cost_gradient(*x)
        dual = _max_abs([g - l for g, l in zip(grad, _weighted_gradient(data, lam, parts))])
        sd = np.maximum(100.0, sum(l.sum(axis=1) for l in lam) / n_constraints) / 100.0  # IPOPT's s_d
        products = [l * v for l, v in zip(lam, values)]
        done |= np.maximum(dual, _max_abs(products)) / sd <= tol
        if done.all():
            break
        # decrease mu where its barrier problem is solved (several times in a row if need be)
        for _ in range(5):
            error = np.maximum(dual, _max_abs([pr - mu[:, None] for pr in products])) / sd
            ready = ~done & (error <= KAPPA_EPSILON * mu) & (mu > tol / 10)
            if not ready.any():
                break
            mu = np.where(ready, np.maximum(tol / 10, np.minimum(0.2 * mu, mu ** 1.5)), mu)
        barrier_grad = [g - b for g, b in zip(grad, _weighted_gradient(data, [mu[:, None] / v for v in values], parts))]
        rhs = -np.stack(barrier_grad, axis=2)
        rhs[done] = 0.0
        ratio = [l / v for l, v in zip(lam, values)]
        step = None
        for curvature in (True, False):
            ab = _newton_matrix(data, lam, ratio, parts, curvature)
            ab[3, done], ab[:3, done] = 1.0, 0.0  # converged DoFs: identity, zero step
            try:
                factor = cholesky_banded(ab.reshape(4, -1), lower=False, check_finite=False)
            except LinAlgError:
                continue
            step = cho_solve_banded((factor, False), rhs.reshape(-1), check_finite=False).reshape(m, n, 3)
            break
        if step is None:
            raise FloatingPointError("the convexified Newton matrix is not positive definite")
        dx = [step[..., 0], step[..., 1], step[..., 2]]
        ds = _sigma_directions(data, *dx, parts)
        slope = (rhs * step).sum(axis=(1, 2))  # -grad phi . dx >= 0
        tau = np.maximum(FRACTION_TO_BOUNDARY, 1.0 - mu)[:, None]
        alpha = np.ones(m)
        with np.errstate(divide="ignore", invalid="ignore"):
            for v, d in zip(values, ds):
                alpha = np.minimum(alpha, np.where(d < 0.0, -tau * v / d, np.inf).min(axis=1))
        phi0 = _barrier(data, x, mu)
        alpha_max = alpha.copy()
        if _DEBUG is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                lims = [np.where(d < 0.0, -tau * v / d, np.inf).min(axis=1)[_DEBUG] for v, d in zip(values, ds)]
            print("limits", np.round(np.log10(lims), 1))
        accepted = done.copy()
        for _ in range(40):  # backtracking, per DoF
            trial = [v + alpha[:, None] * d for v, d in zip(x, dx)]
            ok = np.ones(m, dtype=bool)
            for v_new, v in zip(data.sigmas(*trial), values):
                ok &= (v_new >= (1.0 - tau) * v).all(axis=1)
            phi = _barrier(data, trial, mu)
            ok &= phi <= phi0 - ARMIJO * alpha * slope + 1e-14 * np.abs(phi0)
            accepted |= ok
            if accepted.all():
                break
            alpha = np.where(accepted, alpha, 0.5 * alpha)
        alpha = np.where(accepted & ~done, alpha, 0.0)
        x = [v + alpha[:, None] * d for v, d in zip(x, dx)]
        # dual step: dlambda = mu / sigma - lambda - (lambda / sigma) dsigma, fraction to boundary
        values_new = data.sigmas(*x)
        dls = [mu[:, None] / v - l - r * d for l, v, r, d in zip(lam, values, ratio, ds)]
        alpha_d = np.ones(m)
        with np.errstate(divide="ignore", invalid="ignore"):
            for l, dl in zip(lam, dls):
                alpha_d = np.minimum(alpha_d, np.where(dl < 0.0, -tau * l / dl, np.inf).min(axis=1))
        alpha_d = np.where(done, 0.0, alpha_d)[:, None]
        lam = [np.clip(l + alpha_d * dl, mu[:, None] / (KAPPA_SIGMA * v), KAPPA_SIGMA * mu[:, None] / v)
               for l, dl, v in zip(lam, dls, values_new)]
        iterations += ~done
        if _DEBUG is not None:
            j = _DEBUG
            print(iterations[j], f"amax {alpha_max[j]:.2e} mu {mu[j]:.2e} dual {dual[j]/sd[j]:.2e} comp {_max_abs(products)[j]/sd[j]:.2e} a {alpha[j]:.2e} ad {alpha_d[j,0]:.2e} curv {curvature}")
    return x[0], x[1], x[2], iterations, done


def interior_start(data: _Data, a_plus: np.ndarray, a_minus: np.ndarray, shrink: float = 0.5):
    """A strictly feasible point near (a_plus, a_minus) ((m, n) each). Frame by frame each activation
    is clipped into linear inner bounds of Eq. 9's range from the previous one -- the tangents of
    the rate bounds where they are tightest (the rise at a = 1, the fall at a = 0), whose rates
    are multiplied by ``shrink`` < 1 to stay strictly inside -- and t = |s| + 0.01."""
    m, n = a_plus.shape
    th = data.theta
    ends = np.array([0.0, 1.0])
    _, _, d0, d1, _, _ = data.rates(ends, True)
    g0, g1 = shrink * abs(d0[0]), shrink * abs(d1[1])  # |F0(a)| >= |F0'(0)| a, F1(a) >= |F1'(1)| (1 - a)
    h = data.h[0]
    fall = (1.0 - h * g0 * (1.0 - th)) / (1.0 + h * g0 * th)  # a_k >= fall * a_{k-1}
    rise_a, rise_b = (1.0 - h * g1 * (1.0 - th)) / (1.0 + h * g1 * th), h * g1 / (1.0 + h * g1 * th)
    a = np.concatenate([a_plus, a_minus]).astype(float)
    a[:, 0] = np.clip(a[:, 0], 0.02, 0.98)
    columns = [a[:, k] for k in range(n)]
    for k in range(1, n):
        prev = columns[k - 1]
        columns[k] = np.minimum(np.maximum(columns[k], fall[k - 1] * prev), rise_a[k - 1] * prev + rise_b[k - 1])
    a = np.stack(columns, axis=1)
    p, q = a[:m], a[m:]
    return p, q, np.abs(data.reserve(p, q)) + 1e-2
