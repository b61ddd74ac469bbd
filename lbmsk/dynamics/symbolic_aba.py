"""Forward dynamics q'' = ABA(q, q', Q) as CasADi expressions: Featherstone's articulated-body
algorithm over the same kinematic tree, spatial conventions and helpers as
:mod:`lbmsk.dynamics.symbolic` (6-vectors (linear, angular) in ground at the ground origin; body
inertias (m, h, I_o) in ground), so that it is the solution of that module's M q'' = F + Q without
forming or factorising M: O(n) operations, about a tenth of a symbolic solve with M
(tests/test_compiled_forward.py compares it with Pinocchio's ``aba``).

    pass 1 (root to leaves): V_i = V_λ + S_i q'_i,  c_i = (V_λ × S_i) q'_i,
                             I^A_i = Y_i,  p^A_i = V_i ×* (Y_i V_i)
    pass 2 (leaves to root): U_i = I^A_i S_i,  D_i = S_i · U_i,  u_i = Q_i - S_i · p^A_i,
                             I^a = I^A_i - U_i U_iᵀ / D_i,  p^a = p^A_i + I^a c_i + U_i u_i / D_i,
                             I^A_λ += I^a,  p^A_λ += p^a
    pass 3 (root to leaves): A'_i = A_λ + c_i (A_ground = (-g, 0)),  q''_i = (u_i - U_i · A'_i) / D_i,
                             A_i = A'_i + S_i q''_i
"""

from __future__ import annotations

from typing import Any

from lbmsk.dynamics.symbolic import (_ZERO_PAIR, _add, _column, _elements, _force_cross, _inertia_apply, _kinematics,
                                     _motion_cross, _mul, _pair_add, _pair_scale, _sub, _sum, require_casadi)
from lbmsk.model.coordinates import N_COORDINATES
from lbmsk.model.skeleton import Skeleton


def _flat(pair) -> list[Any]:
    return [*pair[0], *pair[1]]


def _inertia_matrix(y) -> list[list[Any]]:
    """The 6x6 matrix of a body inertia (m, h, I_o): (f_lin, f_ang) = (m v - h × w, I_o w + h × v)."""
    mass, h, i_o = y
    hx, hy, hz = h
    neg = [[0.0, hz, _mul(-1.0, hy)], [_mul(-1.0, hz), 0.0, hx], [hy, _mul(-1.0, hx), 0.0]]  # -[h]x
    pos = [[0.0, _mul(-1.0, hz), hy], [hz, 0.0, _mul(-1.0, hx)], [_mul(-1.0, hy), hx, 0.0]]  # [h]x
    top = [[mass if r == k else 0.0 for k in range(3)] + neg[r] for r in range(3)]
    bottom = [pos[r] + list(i_o[r]) for r in range(3)]
    return top + bottom


def _matvec6(m, v) -> list[Any]:
    return [_sum([_mul(m[r][k], v[k]) for k in range(6)]) for r in range(6)]


def _dot6(a, b) -> Any:
    return _sum([_mul(x, y) for x, y in zip(a, b)])


def _add6(a, b) -> list[Any]:
    return [_add(x, y) for x, y in zip(a, b)]


def aba_expr(skeleton: Skeleton, q: Any, qd: Any, tau: Any):
    """q'' (20, 1) SX of M q'' = F(q, q') + Q (gravity from the skeleton), Q = ``tau``."""
    require_casadi()
    n = N_COORDINATES
    q_s, v_s, t_s = _elements(q, n, "q"), _elements(qd, n, "qd"), _elements(tau, n, "tau")
    kin = _kinematics(skeleton, q_s)
    S = [_flat(s) for s in kin.S]
    vel: list[Any] = []
    c: list[list[Any]] = []
    inertia: list[list[list[Any]]] = []
    bias: list[list[Any]] = []
    for i in range(n):
        lam = kin.parent[i]
        v_p = _ZERO_PAIR if lam < 0 else vel[lam]
        v_i = _pair_add(v_p, _pair_scale(kin.S[i], v_s[i]))
        vel.append(v_i)
        c.append(_flat(_pair_scale(_motion_cross(v_p, kin.S[i]), v_s[i])))
        y = kin.Y[i]
        if y is None:
            inertia.append([[0.0] * 6 for _ in range(6)])
            bias.append([0.0] * 6)
        else:
            inertia.append(_inertia_matrix(y))
            bias.append(_flat(_force_cross(v_i, _inertia_apply(y, v_i))))
    U: list[Any] = [None] * n
    D: list[Any] = [None] * n
    u: list[Any] = [None] * n
    for i in reversed(range(n)):
        U[i] = _matvec6(inertia[i], S[i])
        D[i] = _dot6(S[i], U[i])
        u[i] = _sub(t_s[i], _dot6(S[i], bias[i]))
        lam = kin.parent[i]
        if lam < 0:
            continue
        inv_d = 1.0 / D[i]
        ia = [[_sub(inertia[i][r][k], _mul(_mul(U[i][r], U[i][k]), inv_d)) for k in range(6)] for r in range(6)]
        pa = _add6(_add6(bias[i], _matvec6(ia, c[i])), [_mul(_mul(U[i][r], u[i]), inv_d) for r in range(6)])
        inertia[lam] = [[_add(inertia[lam][r][k], ia[r][k]) for k in range(6)] for r in range(6)]
        bias[lam] = _add6(bias[lam], pa)
    g = [float(x) for x in skeleton.gravity]
    base = [-g[0] + 0.0, -g[1] + 0.0, -g[2] + 0.0, 0.0, 0.0, 0.0]
    acc: list[Any] = [None] * n
    qdd: list[Any] = [None] * n
    for i in range(n):
        lam = kin.parent[i]
        a_prime = _add6(base if lam < 0 else acc[lam], c[i])
        qdd[i] = (u[i] - _dot6(U[i], a_prime)) / D[i]
        acc[i] = _add6(a_prime, [_mul(s, qdd[i]) for s in S[i]])
    return _column(qdd)
