"""The NLP of :mod:`.dynamic` through CasADi + IPOPT: the independent reference for the banded
interior-point method (``method="ipopt"``; tests compare the two on short windows).

A different formulation of the same problem: the reserve is a variable, split r = R (r_up - r_down)
with r_up, r_down >= 0 and the torque balance an equality constraint; the rate bounds come from
:func:`.dynamic._rate_bounds` on CasADi symbols (exact derivatives). The rate bounds are
multiplied by h (O(1) multipliers) and IPOPT's own scaling is off; the bounds are not relaxed
(``bound_relax_factor`` 0): an activation that stays at 0 sits on Eq. 9's switch u = a, and a
relaxed bound lets IPOPT step across it, where the fall bound's derivative jumps -- measured: the
dual infeasibility then stalls at ~1e-2 for 3000 iterations on several DoFs. The NLP is built once per
number of frames with the DoF's data -- capacities, targets, steps, weights, time constants,
penalties -- as parameters (nlpsol's p) and cached, so the symbolic set-up (about 1.5 s for 1500
frames) is paid once for all DoFs. Measured on the 1500-frame trial: 25-300 IPOPT iterations of
40-70 ms per DoF (ankle eversion and several left DoFs the slowest), 20-40 s for the trial.
"""

from __future__ import annotations

import functools

import numpy as np

from lbmsk.errors import InputError
from lbmsk.muscle import equations as E


def _require_casadi():
    try:
        import casadi
    except ImportError:
        raise InputError("method='ipopt' of the dynamic solver needs CasADi: pip install 'lbmsk[symbolic]'") from None
    return casadi


@functools.lru_cache(maxsize=4)
def _solver(n: int, theta: float, tol: float, max_iter: int, progress_callback=None):
    """(nlpsol, number of parameters) for one DoF over n frames."""
    ca = _require_casadi()
    p_pos, p_neg, r_up, r_down = (ca.SX.sym(name, n) for name in ("a_pos", "a_neg", "r_up", "r_down"))
    cp, cn, tau, h = ca.SX.sym("cp", n), ca.SX.sym("cn", n), ca.SX.sym("tau", n), ca.SX.sym("h", n - 1)
    wp, wn, cc, t_act, t_deact, W, eps = (ca.SX.sym(name) for name in ("wp", "wn", "cc", "t_act", "t_deact", "W", "eps"))
    x = ca.vertcat(p_pos, p_neg, r_up, r_down)
    params = ca.vertcat(cp, cn, tau, h, wp, wn, cc, t_act, t_deact, W, eps)
    cost = (wp * ca.dot(p_pos, p_pos) + wn * ca.dot(p_neg, p_neg) + cc * ca.dot(p_pos, p_neg)
            + W * ca.sum1(r_up + r_down) + eps * (ca.dot(r_up, r_up) + ca.dot(r_down, r_down)))
    constraints = [cp * p_pos + cn * p_neg + r_up - r_down - tau]  # = 0, in units of R
    for a in (p_pos, p_neg):
        now, before = a[1:], a[:-1]
        fall, rise = E.activation_rate_limits(theta * now + (1.0 - theta) * before, t_act, t_deact)
        delta = now - before  # the rate bounds times h: O(1) multipliers, well scaled without IPOPT's scaling
        constraints += [delta - h * fall, h * rise - delta]  # >= 0
    options = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": tol, "max_iter": max_iter,
                                              "mu_strategy": "adaptive", "nlp_scaling_method": "none",
                                              "bound_relax_factor": 0.0}}
    if progress_callback is not None:  # lbmsk.optimisation.solver_progress: iterations on the terminal
        options["iteration_callback"] = progress_callback
    return ca.nlpsol("dynamic_so", "ipopt", {"x": x, "p": params, "f": cost, "g": ca.vertcat(*constraints)}, options)


def solve_ipopt(data, t_act: float, t_deact: float, *, tol: float, max_iter: int):
    """Each DoF of ``data`` (:class:`.dynamic_ipm._Data`) with IPOPT from the closed-form start;
    returns (p, q, iterations, converged) as :func:`.dynamic_ipm.solve_ipm`."""
    # deferred for start-up: lbmsk.optimisation.solver_progress 1 ms
    from lbmsk.optimisation.solver_progress import active, ipopt_iteration_callback

    m, n = data.tau.shape
    n_rate = 4 * (n - 1)
    lbg = np.zeros(n + n_rate)
    ubg = np.concatenate([np.zeros(n), np.full(n_rate, np.inf)])
    progress = active()
    callback = None if progress is None else ipopt_iteration_callback(progress, 4 * n, n + n_rate, 4 * n - 1 + 7, lbg, ubg,
                                                                      "so dynamic, IPOPT")
    solver = _solver(n, float(data.theta), float(tol), int(max_iter), callback)
    lbx = np.zeros(4 * n)
    ubx = np.concatenate([np.ones(2 * n), np.full(2 * n, np.inf)])
    p, q = np.empty((m, n)), np.empty((m, n))
    iterations, converged = np.zeros(m, dtype=int), np.zeros(m, dtype=bool)
    for j in range(m):
        produced = np.clip(data.tau[j], data.cn[j], data.cp[j])
        with np.errstate(divide="ignore", invalid="ignore"):
            a_pos = np.where(data.cp[j] > 0, np.maximum(produced, 0.0) / data.cp[j], 0.0)
            a_neg = np.where(data.cn[j] < 0, np.minimum(produced, 0.0) / data.cn[j], 0.0)
        shortfall = data.tau[j] - produced
        x0 = np.concatenate([a_pos, a_neg, np.maximum(shortfall, 0.0), np.maximum(-shortfall, 0.0)])
        params = np.concatenate([data.cp[j], data.cn[j], data.tau[j], data.h[0], [data.wp[j, 0], data.wn[j, 0], data.cc,
                                 t_act, t_deact, data.W, data.eps]])
        if callback is not None:
            callback.begin(f"so dynamic, IPOPT, DoF {j + 1} of {m}")
        result = solver(x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        values = np.asarray(result["x"]).ravel()
        p[j], q[j] = values[:n], values[n:2 * n]
        iterations[j], converged[j] = int(stats.get("iter_count", -1)), bool(stats.get("success", False))
    return p, q, iterations, converged
