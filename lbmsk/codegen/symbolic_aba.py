"""Forward dynamics q'' = ABA(q, q', Q) as CasADi expressions: Featherstone's articulated-body
algorithm in each joint's own (child) frame over the kinematic tree of
:mod:`lbmsk.codegen.symbolic` (the same skeleton as the Pinocchio model), so that it is the
solution of that module's M q'' = F + Q without forming or factorising M
(tests/unit/codegen/test_compiled_forward.py compares it with Pinocchio's ``aba``).

Why local frames: every joint turns about (or slides along) a constant coordinate axis of its own
frame, so its motion subspace S_i = ±e_k is a signed unit vector, the body inertias Y_i are
numbers, and ``child_X_parent`` is one rotation about a coordinate axis plus a constant offset.
U_i = I^A_i S_i is a column of I^A_i, D_i one of its entries, and the articulated inertia handed
to the parent has row and column k exactly zero. With constant zeros and ones folded (the
helpers of :mod:`lbmsk.codegen.symbolic`) and symmetric matrices built once per upper-triangle
entry, the right-hand side of :mod:`lbmsk.codegen.compiled_forward` drops from 9,391 scalar
operations with the ground-frame version (dense 6x6 articulated inertias, 8,083 of them the ABA)
to the count in that module's docstring.

Spatial 6-vectors here are (angular, linear) in the joint's child frame at its origin (internal
only: the inputs and output are joint-space). ``X = child_X_parent``: E = Rot(u, q)ᵀ, r = the
child origin in parent coordinates (o, or o + u q for a prismatic joint)::

    X m = (E w, E (v - r × w)),   Xᵀ f = (Eᵀ n + r × Eᵀ f_lin, Eᵀ f_lin)
    pass 1 (root to leaves): v_i = X v_λ + S_i q'_i,  c_i = v_i × S_i q'_i,
                             I^A_i = Y_i,  p^A_i = v_i ×* (Y_i v_i)
    pass 2 (leaves to root): U_i = I^A_i S_i,  D_i = S_iᵀ U_i,  u_i = Q_i - S_iᵀ p^A_i,
                             I^a = I^A_i - U_i U_iᵀ / D_i,  p^a = p^A_i + I^a c_i + U_i u_i / D_i,
                             I^A_λ += Xᵀ I^a X,  p^A_λ += Xᵀ p^a
    pass 3 (root to leaves): a'_i = X a_λ + c_i (a_ground = (0, -g)),  q''_i = (u_i - U_iᵀ a'_i) / D_i,
                             a_i = a'_i + S_i q''_i
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lbmsk.codegen.symbolic import (
    _add,
    _column,
    _const_vec,
    _cross,
    _dot,
    _elements,
    _matvec,
    _mul,
    _rotation,
    _sub,
    _sum,
    _transpose,
    _tree,
    _vadd,
    _vscale,
    _vsub,
    require_casadi,
)
from lbmsk.errors import InputError
from lbmsk.model.coordinates import N_COORDINATES
from lbmsk.model.skeleton import Skeleton

Matrix6 = list[list[Any]]  # symmetric: entry (r, k) and (k, r) are the same object


def _zeros6() -> Matrix6:
    return [[0.0] * 6 for _ in range(6)]


def _skew(r) -> list[list[Any]]:
    return [[0.0, _mul(-1.0, r[2]), r[1]], [r[2], 0.0, _mul(-1.0, r[0])], [_mul(-1.0, r[1]), r[0], 0.0]]


def _sym(build) -> list[list[Any]]:
    """A symmetric 3x3 from ``build(i, j)`` evaluated on the upper triangle only."""
    out: list[list[Any]] = [[0.0] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(i, 3):
            out[i][j] = out[j][i] = build(i, j)
    return out


def _blocks(m: Matrix6):
    return ([row[:3] for row in m[:3]], [row[3:] for row in m[:3]], [row[3:] for row in m[3:]])


def _body_inertia(link) -> Matrix6:
    """Y about the link frame origin, (angular, linear): [[I_c + m [c]×[c]×ᵀ, m [c]×], [m [c]×ᵀ, m 1]]."""
    m = float(link.mass)
    c = np.asarray(link.com, dtype=float)
    cx = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    y = np.zeros((6, 6))
    y[:3, :3] = np.asarray(link.inertia, dtype=float) + m * cx @ cx.T
    y[:3, 3:] = m * cx
    y[3:, :3] = m * cx.T
    y[3:, 3:] = m * np.eye(3)
    return [[float(v) + 0.0 for v in row] for row in y]


def _matvec6(m: Matrix6, v) -> list[Any]:
    return [_sum([_mul(m[r][k], v[k]) for k in range(6)]) for r in range(6)]


def _motion_cross(v, m) -> list[Any]:
    """v × m, (angular, linear)."""
    w, vl = v[:3], v[3:]
    return [*_cross(w, m[:3]), *_vadd(_cross(w, m[3:]), _cross(vl, m[:3]))]


def _force_cross(v, f) -> list[Any]:
    """v ×* f, (angular, linear)."""
    w, vl = v[:3], v[3:]
    return [*_vadd(_cross(w, f[:3]), _cross(vl, f[3:])), *_cross(w, f[3:])]


class _Joint:
    """child_X_parent of one joint: rotation R = parent_R_child = Rot(u, q), offset r (parent frame)."""

    def __init__(self, joint, q: Any):
        cs = require_casadi()
        self.axis = _const_vec(joint.coordinate.axis)
        self.k = int(np.argmax(np.abs(self.axis)))
        self.sign = self.axis[self.k]
        if sum(1 for x in self.axis if x != 0.0) != 1 or abs(self.sign) != 1.0:

            raise InputError(f"joint {joint.coordinate.name}: the local-frame ABA needs a coordinate axis, got {self.axis}")
        origin = _const_vec(joint.origin)
        if joint.coordinate.translational:
            self.R = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
            self.r = _vadd(origin, _vscale(self.axis, q))
            self.k += 3  # S = (0, u)
        else:
            self.R = _rotation(self.axis, cs.cos(q), cs.sin(q))
            self.r = origin
        self.Rt = _transpose(self.R)
        self.moves = any(not isinstance(x, float) or x != 0.0 for x in self.r)

    def motion(self, m) -> list[Any]:
        """X m: a parent-frame motion in the child frame."""
        w, v = m[:3], m[3:]
        if self.moves:
            v = _vsub(v, _cross(self.r, w))
        return [*_matvec(self.Rt, w), *_matvec(self.Rt, v)]

    def force_to_parent(self, f) -> list[Any]:
        """Xᵀ f: a child-frame force in the parent frame."""
        n, fl = _matvec(self.R, f[:3]), _matvec(self.R, f[3:])
        if self.moves:
            n = _vadd(n, _cross(self.r, fl))
        return [*n, *fl]

    def inertia_to_parent(self, m: Matrix6) -> Matrix6:
        """Xᵀ I X of a symmetric 6x6: rotate the blocks to the parent frame, then shift by r."""
        A, B, C = _blocks(m)
        R = self.R
        AR = [[_dot(A[i], R[j]) for j in range(3)] for i in range(3)]  # A Rᵀ
        CR = [[_dot(C[i], R[j]) for j in range(3)] for i in range(3)]
        BR = [[_dot(B[i], R[j]) for j in range(3)] for i in range(3)]
        A = _sym(lambda i, j: _sum([_mul(R[i][k], AR[k][j]) for k in range(3)]))
        C = _sym(lambda i, j: _sum([_mul(R[i][k], CR[k][j]) for k in range(3)]))
        B = [[_sum([_mul(R[i][k], BR[k][j]) for k in range(3)]) for j in range(3)] for i in range(3)]
        if self.moves:
            rx = _skew(self.r)
            K = [[_dot(B[i], [rx[k][j] for k in range(3)]) for j in range(3)] for i in range(3)]  # B [r]×
            rC = [[_dot(rx[i], [C[k][j] for k in range(3)]) for j in range(3)] for i in range(3)]  # [r]× C
            # A - K - Kᵀ - [r]× C [r]×  ([r]×ᵀ = -[r]×);  B + [r]× C
            A = _sym(lambda i, j: _sub(_sub(_sub(A[i][j], K[i][j]), K[j][i]), _dot(rC[i], [rx[k][j] for k in range(3)])))
            B = [[_add(B[i][j], rC[i][j]) for j in range(3)] for i in range(3)]
        out = _zeros6()
        for i in range(3):
            for j in range(3):
                out[i][j], out[i + 3][j + 3] = A[i][j], C[i][j]
                out[i][j + 3] = out[j + 3][i] = B[i][j]
        return out


def aba_expr(skeleton: Skeleton, q: Any, qd: Any, tau: Any):
    """q'' (20, 1) SX of M q'' = F(q, q') + Q (gravity from the skeleton), Q = ``tau``."""
    require_casadi()
    n = N_COORDINATES
    q_s, v_s, t_s = _elements(q, n, "q"), _elements(qd, n, "qd"), _elements(tau, n, "tau")
    parents = _tree(skeleton)
    links = {link.name: link for link in skeleton.links}
    joints = [_Joint(j, q_s[i]) for i, j in enumerate(skeleton.joints)]
    vel: list[list[Any]] = []
    c: list[list[Any]] = []
    inertia: list[Matrix6] = []
    bias: list[list[Any]] = []
    for i, joint in enumerate(joints):
        lam = parents[i]
        v_i = [0.0] * 6 if lam < 0 else joint.motion(vel[lam])
        v_i[joint.k] = _add(v_i[joint.k], _mul(joint.sign, v_s[i]))
        s_qd = [0.0] * 6
        s_qd[joint.k] = _mul(joint.sign, v_s[i])
        vel.append(v_i)
        c.append(_motion_cross(v_i, s_qd))
        link = links[skeleton.joints[i].child]
        if link.mass == 0.0 and not np.any(np.asarray(link.inertia, dtype=float)):
            inertia.append(_zeros6())
            bias.append([0.0] * 6)
        else:
            y = _body_inertia(link)
            inertia.append(y)
            bias.append(_force_cross(v_i, _matvec6(y, v_i)))
    Ud: list[Any] = [None] * n  # U_i / D_i
    uD: list[Any] = [None] * n  # u_i / D_i
    for i in reversed(range(n)):
        joint, I_A, p_A = joints[i], inertia[i], bias[i]
        k, sign = joint.k, joint.sign
        U = [_mul(sign, I_A[r][k]) for r in range(6)]
        D = I_A[k][k]
        u = _sub(t_s[i], _mul(sign, p_A[k]))
        Ud[i] = [0.0 if isinstance(x, float) and x == 0.0 else x / D for x in U]
        Ud[i][k] = sign  # U_k / D = sign D / D
        uD[i] = u / D
        lam = parents[i]
        if lam < 0:
            continue
        # I^a = I^A - U Uᵀ / D: row and column k vanish (I^a S = 0), set as exact zeros
        ia = _zeros6()
        for r in range(6):
            for s in range(r, 6):
                if r != k and s != k:
                    ia[r][s] = ia[s][r] = _sub(I_A[r][s], _mul(Ud[i][r], U[s]))
        pa = [_add(_add(p_A[r], _dot(ia[r], c[i])), _mul(U[r], uD[i])) for r in range(6)]
        up = joint.inertia_to_parent(ia)
        inertia[lam] = [[_add(inertia[lam][r][s], up[r][s]) for s in range(6)] for r in range(6)]
        bias[lam] = [_add(x, y) for x, y in zip(bias[lam], joint.force_to_parent(pa))]
    g = _const_vec(skeleton.gravity)
    base = [0.0, 0.0, 0.0, -g[0] + 0.0, -g[1] + 0.0, -g[2] + 0.0]
    acc: list[Any] = [None] * n
    qdd: list[Any] = [None] * n
    for i, joint in enumerate(joints):
        lam = parents[i]
        a_prime = [_add(x, y) for x, y in zip(joint.motion(base if lam < 0 else acc[lam]), c[i])]
        qdd[i] = _sub(uD[i], _dot(Ud[i], a_prime))
        a_prime[joint.k] = _add(a_prime[joint.k], _mul(joint.sign, qdd[i]))
        acc[i] = a_prime
    return _column(qdd)
