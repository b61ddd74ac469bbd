"""The equations of motion as CasADi expressions (the paper's symbolic extraction, Eqs. 10-12).

Pinocchio's PyPI wheel has no CasADi bindings, so the recursive algorithms are written here over
the kinematic tree of :func:`lbmsk.model.skeleton.build_skeleton` -- the same description that feeds
the URDF and the Pinocchio model -- in CasADi ``SX`` symbols. CasADi is an optional dependency
(``pip install 'lbmsk[symbolic]'``); it is imported only when a function here is called.

Equations (n = 20 coordinates in :data:`lbmsk.model.coordinates.COORDINATE_NAMES` order, m = 14 joints)::

    Eq. 10   M(θ) dω/dt = F(ω, θ) + Q
             F(ω, θ) = -(C(θ, ω) ω + g(θ)) = -nonLinearEffects(θ, ω)        (SIGN: F is the
             negative of Pinocchio's nonLinearEffects, i.e. F = -RNEA(θ, ω, 0): Coriolis,
             centrifugal and gravity forces moved to the right-hand side)
             ID(θ, ω, dω/dt) = M dω/dt - F = RNEA(θ, ω, dω/dt) = Q
    Eq. 12   Q_joints = a+ ∘ τω+(ω) ∘ τθ+(θ) ∘ τ0+ + a- ∘ τω-(ω) ∘ τθ-(θ) ∘ τ0- + τp(θ, ω)
             (:mod:`lbmsk.muscle.equations` bound to CasADi: the same source as the numpy and numba paths)

Here θ is the whole q (m for pelvis_t*, rad otherwise) and ω = q̇. Units: M in kg, kg·m, kg·m²;
F, Q, ID in N (pelvis_t*) and N·m; MTG torques in N·m.

Algorithms (Featherstone's spatial algebra, 6-vectors (linear, angular) as in Pinocchio, all
expressed in ground at the ground origin so that velocities, accelerations, forces and
composite inertias simply add along the tree):

* joint i with parent link λ, origin o (parent frame), unit axis u (parent frame):
  o_w = p_λ + R_λ o,  a_w = R_λ u;  revolute: R_i = R_λ Rot(u, q_i), p_i = o_w, S_i = (o_w × a_w, a_w);
  prismatic: R_i = R_λ, p_i = o_w + a_w q_i, S_i = (a_w, 0)
* body inertia in ground (m, h = m c_w, I_o = R I_c Rᵀ + m (|c_w|² 1 - c_w c_wᵀ)),
  Y·(v, w) = (m v - h × w, I_o w + h × v)
* RNEA: V_i = V_λ + S_i q̇_i,  A_i = A_λ + S_i q̈_i + (V_λ × S_i) q̇_i,  A_ground = (-g, 0);
  f_i = Y_i A_i + V_i ×* (Y_i V_i);  f_λ += f_i (leaves first);  τ_i = S_i · f_i
* CRBA: Y^c_i = Y_i + Σ_children Y^c_j;  M_ji = M_ij = S_j · (Y^c_i S_i) for j = i and every
  ancestor joint j of i, 0 between the two legs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from lbmsk.errors import InputError
from lbmsk.model.anthropometry import anthropometry
from lbmsk.model.coordinates import COORDINATE_NAMES, JOINT_NAMES, N_COORDINATES, N_JOINT_COORDINATES
from lbmsk.model.skeleton import GROUND, Skeleton, build_skeleton
from lbmsk.model.subject import Subject

INSTALL_HINT = "CasADi is not installed: install lbmsk[symbolic] (pip install 'lbmsk[symbolic]', which brings PyPI casadi)"


def require_casadi():
    """The ``casadi`` module, or an :class:`LbmskError` telling how to install it."""
    try:
        import casadi
    except ImportError:
        raise InputError(INSTALL_HINT) from None
    return casadi


# --------------------------------------------------------------------------------------------
# Scalar/vector helpers: 3-vectors are lists of 3 scalars (float or SX). Constant zeros and ones
# stay Python floats, so the expressions carry no multiplications by 0 or 1.
# --------------------------------------------------------------------------------------------


def _is_const(x: Any) -> bool:
    return isinstance(x, float)


def _mul(a: Any, b: Any) -> Any:
    if _is_const(a):
        if a == 0.0:
            return 0.0
        if a == 1.0:
            return b
        if a == -1.0:
            return b * -1.0 if _is_const(b) else -b
    if _is_const(b):
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
        if b == -1.0:
            return -a
    return a * b


def _add(a: Any, b: Any) -> Any:
    if _is_const(a) and a == 0.0:
        return b
    if _is_const(b) and b == 0.0:
        return a
    return a + b


def _sub(a: Any, b: Any) -> Any:
    if _is_const(b) and b == 0.0:
        return a
    if _is_const(a) and a == 0.0:
        return -b
    return a - b


def _sum(terms: Sequence[Any]) -> Any:
    out: Any = 0.0
    for t in terms:
        out = _add(out, t)
    return out


def _vadd(a, b):
    return [_add(x, y) for x, y in zip(a, b)]


def _vsub(a, b):
    return [_sub(x, y) for x, y in zip(a, b)]


def _vscale(a, s):
    return [_mul(x, s) for x in a]


def _dot(a, b):
    return _sum([_mul(x, y) for x, y in zip(a, b)])


def _cross(a, b):
    return [
        _sub(_mul(a[1], b[2]), _mul(a[2], b[1])),
        _sub(_mul(a[2], b[0]), _mul(a[0], b[2])),
        _sub(_mul(a[0], b[1]), _mul(a[1], b[0])),
    ]


def _matvec(m, v):
    return [_dot(row, v) for row in m]


def _matmul(a, b):
    return [[_sum([_mul(a[i][k], b[k][j]) for k in range(3)]) for j in range(3)] for i in range(3)]


def _transpose(m):
    return [[m[j][i] for j in range(3)] for i in range(3)]


def _const_vec(x) -> list[float]:
    return [float(v) + 0.0 for v in np.asarray(x, dtype=float)]


def _const_mat(x) -> list[list[float]]:
    return [[float(v) + 0.0 for v in row] for row in np.asarray(x, dtype=float)]


_IDENTITY = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]


def _rotation(axis: list[float], c: Any, s: Any) -> list[list[Any]]:
    """Rot(u, q) = c 1 + s [u]× + (1 - c) u uᵀ for a unit axis u; exact 1 on an aligned axis."""
    u = axis
    aligned = sum(1 for x in u if x != 0.0) == 1
    skew = [[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]]
    one_minus_c = None
    out = []
    for i in range(3):
        row = []
        for j in range(3):
            uu = u[i] * u[j]
            if aligned and i == j and uu != 0.0:
                row.append(1.0)
                continue
            entry = c if i == j else 0.0
            entry = _add(entry, _mul(s, skew[i][j] + 0.0))
            if uu != 0.0:
                if one_minus_c is None:
                    one_minus_c = 1.0 - c
                entry = _add(entry, _mul(one_minus_c, uu))
            row.append(entry)
        out.append(row)
    return out


# 6-vectors are (linear, angular) pairs of 3-vectors; spatial inertias (m, h, I_o) in ground.


def _motion_cross(v, m):
    """v × m for motions (the derivative of a motion m carried by a body moving at v)."""
    vl, va = v
    ml, ma = m
    return (_vadd(_cross(va, ml), _cross(vl, ma)), _cross(va, ma))


def _force_cross(v, f):
    """v ×* f for a force f."""
    vl, va = v
    fl, fa = f
    return (_cross(va, fl), _vadd(_cross(va, fa), _cross(vl, fl)))


def _inertia_apply(y, m):
    mass, h, inertia = y
    ml, ma = m
    return (_vsub(_vscale(ml, mass), _cross(h, ma)), _vadd(_matvec(inertia, ma), _cross(h, ml)))


def _pair_add(a, b):
    return (_vadd(a[0], b[0]), _vadd(a[1], b[1]))


def _pair_dot(a, b):
    return _add(_dot(a[0], b[0]), _dot(a[1], b[1]))


def _pair_scale(a, s):
    return (_vscale(a[0], s), _vscale(a[1], s))


def _inertia_add(a, b):
    return (_add(a[0], b[0]), _vadd(a[1], b[1]), [_vadd(ra, rb) for ra, rb in zip(a[2], b[2])])


_ZERO_PAIR = ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])


@dataclasses.dataclass
class _Kinematics:
    parent: list[int]  # parent joint index, -1 for ground
    S: list[Any]  # motion subspace in ground (pairs)
    Y: list[Any]  # body inertia in ground, or None (massless link)
    rot: list[Any] = dataclasses.field(default_factory=list)  # ground_R_link per joint (3x3 nested lists)
    pos: list[Any] = dataclasses.field(default_factory=list)  # link origin in ground per joint (3 entries)


def _tree(skeleton: Skeleton) -> list[int]:
    joint_of_link: dict[str, int] = {}
    parents = []
    names = tuple(j.coordinate.name for j in skeleton.joints)
    if names != COORDINATE_NAMES:
        raise InputError("the skeleton's joints must be the lbmsk coordinates in coordinate order")
    for i, joint in enumerate(skeleton.joints):
        if joint.parent == GROUND:
            parents.append(-1)
        elif joint.parent in joint_of_link:
            parents.append(joint_of_link[joint.parent])
        else:
            raise InputError(f"joint {joint.coordinate.name}: parent link '{joint.parent}' is not moved by an earlier joint")
        if joint.child in joint_of_link:
            raise InputError(f"link '{joint.child}' is the child of two joints")
        joint_of_link[joint.child] = i
    return parents


def _kinematics(skeleton: Skeleton, q: Sequence[Any]) -> _Kinematics:
    cs = require_casadi()
    links = {link.name: link for link in skeleton.links}
    parents = _tree(skeleton)
    rot: list[Any] = []
    pos: list[Any] = []
    S: list[Any] = []
    Y: list[Any] = []
    for i, joint in enumerate(skeleton.joints):
        lam = parents[i]
        R_p = _IDENTITY if lam < 0 else rot[lam]
        p_p = [0.0, 0.0, 0.0] if lam < 0 else pos[lam]
        u = _const_vec(joint.coordinate.axis)
        o_w = _vadd(p_p, _matvec(R_p, _const_vec(joint.origin)))
        a_w = _matvec(R_p, u)
        if joint.coordinate.translational:
            R_i, p_i = R_p, _vadd(o_w, _vscale(a_w, q[i]))
            S.append((a_w, [0.0, 0.0, 0.0]))
        else:
            R_i, p_i = _matmul(R_p, _rotation(u, cs.cos(q[i]), cs.sin(q[i]))), o_w
            S.append((_cross(o_w, a_w), a_w))
        rot.append(R_i)
        pos.append(p_i)
        link = links[joint.child]
        inertia = np.asarray(link.inertia, dtype=float)
        if link.mass == 0.0 and not np.any(inertia):
            Y.append(None)
            continue
        m = float(link.mass)
        c_w = _vadd(p_i, _matvec(R_i, _const_vec(link.com)))
        rotated = _matmul(_matmul(R_i, _const_mat(inertia)), _transpose(R_i))
        cc = _dot(c_w, c_w)
        i_o = [[_add(rotated[r][k], _mul(m, _sub(cc if r == k else 0.0, _mul(c_w[r], c_w[k])))) for k in range(3)]
               for r in range(3)]
        Y.append((m, _vscale(c_w, m), i_o))
    return _Kinematics(parents, S, Y, rot, pos)


def _elements(x: Any, n: int, name: str) -> list[Any]:
    """The n scalar entries of a CasADi column (or a sequence of scalars)."""
    cs = require_casadi()
    if isinstance(x, (cs.SX, cs.MX, cs.DM)):
        if x.numel() != n:
            raise InputError(f"{name} must have {n} entries, got shape {x.shape}")
        return [x[k] for k in range(n)]
    items = list(x)
    if len(items) != n:
        raise InputError(f"{name} must have {n} entries, got {len(items)}")
    return [float(v) if isinstance(v, (int, float, np.floating, np.integer)) else v for v in items]


def _column(entries: Sequence[Any]):
    cs = require_casadi()
    return cs.vertcat(*[cs.SX(e) if _is_const(e) else e for e in entries])


def rnea_expr(skeleton: Skeleton, q: Any, qd: Any, qdd: Any | None = None, gravity: bool = True):
    """Inverse dynamics RNEA(q, q̇, q̈) as a (20, 1) SX: M q̈ + C q̇ + g (without g if ``gravity``
    is False; q̈ = 0 when None). q, q̇, q̈ are SX columns of 20 (or sequences of scalars)."""
    require_casadi()
    n = N_COORDINATES
    q_s, v_s = _elements(q, n, "q"), _elements(qd, n, "qd")
    a_s = [0.0] * n if qdd is None else _elements(qdd, n, "qdd")
    kin = _kinematics(skeleton, q_s)
    g = _const_vec(skeleton.gravity) if gravity else [0.0, 0.0, 0.0]
    base_acc = ([-x + 0.0 for x in g], [0.0, 0.0, 0.0])
    vel: list[Any] = []
    acc: list[Any] = []
    force: list[Any] = []
    for i in range(n):
        lam = kin.parent[i]
        v_p = _ZERO_PAIR if lam < 0 else vel[lam]
        a_p = base_acc if lam < 0 else acc[lam]
        S = kin.S[i]
        v_i = _pair_add(v_p, _pair_scale(S, v_s[i]))
        a_i = _pair_add(_pair_add(a_p, _pair_scale(S, a_s[i])), _pair_scale(_motion_cross(v_p, S), v_s[i]))
        vel.append(v_i)
        acc.append(a_i)
        Y = kin.Y[i]
        if Y is None:
            force.append(_ZERO_PAIR)
        else:
            force.append(_pair_add(_inertia_apply(Y, a_i), _force_cross(v_i, _inertia_apply(Y, v_i))))
    tau: list[Any] = [0.0] * n
    for i in reversed(range(n)):
        tau[i] = _pair_dot(kin.S[i], force[i])
        lam = kin.parent[i]
        if lam >= 0:
            force[lam] = _pair_add(force[lam], force[i])
    return _column(tau)


def mass_matrix_expr(skeleton: Skeleton, q: Any):
    """The joint-space inertia matrix M(q) by the composite-rigid-body algorithm, a dense
    (20, 20) SX (the entries coupling the two legs are exact zeros)."""
    cs = require_casadi()
    n = N_COORDINATES
    kin = _kinematics(skeleton, _elements(q, n, "q"))
    zero_inertia = (0.0, [0.0, 0.0, 0.0], [[0.0] * 3 for _ in range(3)])
    composite = [zero_inertia if y is None else y for y in kin.Y]
    for i in reversed(range(n)):
        lam = kin.parent[i]
        if lam >= 0:
            composite[lam] = _inertia_add(composite[lam], composite[i])
    M = cs.SX.zeros(n, n)
    for i in range(n):
        f_i = _inertia_apply(composite[i], kin.S[i])
        j = i
        while j >= 0:
            entry = _pair_dot(kin.S[j], f_i)
            M[j, i] = entry
            M[i, j] = entry
            j = kin.parent[j]
    return M


def bias_force_expr(skeleton: Skeleton, q: Any, qd: Any):
    """F(ω, θ) of Eq. 10 = -(C(q, q̇) q̇ + g(q)) = -RNEA(q, q̇, 0), a (20, 1) SX."""
    return -rnea_expr(skeleton, q, qd, None, gravity=True)


def mtg_torque_expr(params: Any, theta: Any, omega: Any, a_pos: Any, a_neg: Any):
    """Eq. 12 joint torques (N·m), a (14, 1) SX: :func:`lbmsk.muscle.equations.mtg_joint_torque` bound to CasADi
    (``fmax`` for the ramp and the concentric/eccentric switch), one scalar expression per joint
    with the parameter set's constants as numbers."""
    cs = require_casadi()
    # deferred for start-up: lbmsk.muscle.equations 3 ms
    from lbmsk.muscle.equations import bind, casadi_primitives

    eq = bind(casadi_primitives())
    m = N_JOINT_COORDINATES
    th, om = _elements(theta, m, "theta"), _elements(omega, m, "omega")
    act = (_elements(a_pos, m, "a_pos"), _elements(a_neg, m, "a_neg"))
    # The constants as Python floats (object arrays indexed [row, d, j] / [row, j] as the equation reads them).
    cm, cj = (np.array(np.asarray(c, dtype=float).tolist(), dtype=object) for c in params.coefficients)
    return cs.vertcat(*(eq.mtg_joint_torque(th[j], om[j], act[0][j], act[1][j], cm, cj, j)[3] for j in range(m)))


# --------------------------------------------------------------------------------------------
# The subject's functions
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class FunctionSpec:
    """Names, sizes and units of one exported function's inputs and outputs."""

    name: str
    doc: str
    inputs: tuple[tuple[str, int, int, str, str], ...]  # (name, rows, cols, unit, description)
    outputs: tuple[tuple[str, int, int, str, str], ...]


_Q_UNIT = "m (pelvis_t*), rad"
_V_UNIT = "m/s (pelvis_t*), rad/s"
_A_UNIT = "m/s^2 (pelvis_t*), rad/s^2"
_F_UNIT = "N (pelvis_t*), N*m"
_N, _MJ = N_COORDINATES, N_JOINT_COORDINATES

FUNCTION_SPECS: tuple[FunctionSpec, ...] = (
    FunctionSpec("lbmsk_mass_matrix", "joint-space inertia matrix M(q) of Eq. 10 (CRBA); symmetric",
                 (("q", _N, 1, _Q_UNIT, "generalized coordinates, coordinate order"),),
                 (("M", _N, _N, "kg, kg*m, kg*m^2", "dense, column-major (= row-major: symmetric)"),)),
    FunctionSpec("lbmsk_bias_force", "F(omega, theta) of Eq. 10 = -(C(q, qd) qd + g(q)) = -nonLinearEffects",
                 (("q", _N, 1, _Q_UNIT, "generalized coordinates"), ("qd", _N, 1, _V_UNIT, "generalized velocities")),
                 (("F", _N, 1, _F_UNIT, "bias force, on the right-hand side of M qdd = F + Q"),)),
    FunctionSpec("lbmsk_inverse_dynamics", "RNEA(q, qd, qdd) = M qdd - F: the generalized forces Q of Eq. 10",
                 (("q", _N, 1, _Q_UNIT, "generalized coordinates"), ("qd", _N, 1, _V_UNIT, "generalized velocities"),
                  ("qdd", _N, 1, _A_UNIT, "generalized accelerations")),
                 (("tau", _N, 1, _F_UNIT, "generalized forces"),)),
    FunctionSpec("lbmsk_mtg_torque", "Eq. 12 joint torques a+ C+(theta, omega) + a- C-(theta, omega) + tau_p(theta, omega)",
                 (("theta", _MJ, 1, "rad", "the 14 joint angles (q[6:20])"), ("omega", _MJ, 1, "rad/s", "joint velocities (qd[6:20])"),
                  ("a_pos", _MJ, 1, "1", "activations of the '+' MTGs, in [0, 1]"),
                  ("a_neg", _MJ, 1, "1", "activations of the '-' MTGs, in [0, 1]")),
                 (("tau", _MJ, 1, "N*m", "joint torques Q_joints = Q[6:20]"),)),
)
SPECS_BY_NAME = {spec.name: spec for spec in FUNCTION_SPECS}


@dataclasses.dataclass
class SymbolicModel:
    """A subject's equations as CasADi ``Function`` objects (dense outputs, SX inside).

    * ``mass_matrix(q) -> M`` (20, 20)
    * ``bias_force(q, qd) -> F`` (20,), F = -(C q̇ + g): Eq. 10 is M q̈ = F + Q
    * ``inverse_dynamics(q, qd, qdd) -> tau`` (20,) = M q̈ - F
    * ``mtg_torque(theta, omega, a_pos, a_neg) -> tau`` (14,), Eq. 12

    Call them with numbers (``model.mass_matrix(q).full()``), with CasADi symbols, or batched with
    ``.map(n)`` on (20, n) arrays. :attr:`functions` lists them in export order."""

    skeleton: Skeleton
    params: Any
    mass_matrix: Any
    bias_force: Any
    inverse_dynamics: Any
    mtg_torque: Any

    @property
    def functions(self) -> tuple[Any, ...]:
        return (self.mass_matrix, self.bias_force, self.inverse_dynamics, self.mtg_torque)

    coordinate_names: tuple[str, ...] = COORDINATE_NAMES
    joint_names: tuple[str, ...] = JOINT_NAMES


def _function(name: str, inputs: list[Any], output: Any):
    cs = require_casadi()
    spec = SPECS_BY_NAME[name]
    return cs.Function(name, inputs, [cs.densify(output)], [i[0] for i in spec.inputs], [o[0] for o in spec.outputs])


def symbolic_model(source: Any, params: Any = None) -> SymbolicModel:
    """The CasADi equations of a subject.

    ``source`` is a :class:`lbmsk.Subject`, an :class:`lbmsk.model.multibody.Model` or a
    :class:`lbmsk.model.skeleton.Skeleton` (then ``params`` is required); ``params`` are the
    :class:`lbmsk.muscle.parameters.MTGParameters` (default: :func:`lbmsk.muscle.parameters.mtg_parameters` of the subject)."""
    cs = require_casadi()

    if isinstance(source, Skeleton):
        skeleton, subject = source, None
    elif isinstance(source, Subject):

        skeleton, subject = build_skeleton(anthropometry(source)), source
    elif hasattr(source, "skeleton"):
        skeleton, subject = source.skeleton, getattr(source, "subject", None)
    else:
        raise TypeError(f"expected a Subject, Model or Skeleton, got {type(source).__name__}")
    if params is None:
        if subject is None:
            raise InputError("MTG parameters are needed with a bare Skeleton")
        # deferred for start-up: lbmsk.muscle.parameters 19 ms
        from lbmsk.muscle.parameters import mtg_parameters

        params = mtg_parameters(subject)
    q, qd, qdd = (cs.SX.sym(s, _N) for s in ("q", "qd", "qdd"))
    theta, omega, a_pos, a_neg = (cs.SX.sym(s, _MJ) for s in ("theta", "omega", "a_pos", "a_neg"))
    return SymbolicModel(
        skeleton=skeleton,
        params=params,
        mass_matrix=_function("lbmsk_mass_matrix", [q], mass_matrix_expr(skeleton, q)),
        bias_force=_function("lbmsk_bias_force", [q, qd], bias_force_expr(skeleton, q, qd)),
        inverse_dynamics=_function("lbmsk_inverse_dynamics", [q, qd, qdd], rnea_expr(skeleton, q, qd, qdd)),
        mtg_torque=_function("lbmsk_mtg_torque", [theta, omega, a_pos, a_neg], mtg_torque_expr(params, theta, omega, a_pos, a_neg)),
    )
