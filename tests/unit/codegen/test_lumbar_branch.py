"""lbmsk.codegen.symbolic's prescribed lumbar branch (the upper body on the lumbar joint) against an
independent computation: Pinocchio's RNEA of a 23-DoF model built here -- the 20-DoF model with the
pelvis carrying its own inertia, plus three revolute joints Z, X, Y at the pelvis origin (the lumbar
sequence of lbmsk.model.lumbar) carrying the upper body's inertia -- at 200 random states, to 1e-9
relative (|delta| <= 1e-9 max(|reference|, 1)). Also: zero lumbar motion gives the welded model's RNEA
exactly; the wrench at the LJC is the Newton-Euler balance of the upper body; and the symbolic branch
equals the numpy Newton-Euler module lbmsk.dynamics.trunk (lumbar moments, the wrench at the LJC, and
the welded model's RNEA plus its pelvis correction) to 1e-9."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

cs = pytest.importorskip("casadi")

from lbmsk import Subject  # noqa: E402
from lbmsk.codegen.symbolic import branch_wrench_expr, lumbar_branch, rnea_branch_expr, rnea_expr  # noqa: E402
from lbmsk.errors import InputError  # noqa: E402
from lbmsk.model.lumbar import lumbar_joint_axes, pelvis_R_upper_body  # noqa: E402
from lbmsk.model.multibody import build_model, pinocchio_model_from_skeleton  # noqa: E402

N = 200
TOL = 1e-9


def worst_error(value, reference) -> float:
    return float(np.max(np.abs(value - reference) / np.maximum(np.abs(reference), 1.0)))


@pytest.fixture(scope="module", params=["male", "female"])
def welded(request):
    return build_model(Subject(request.param, 30, 1.72, 70.0, upper_body=True)).skeleton


def _functions(skeleton):
    own, branch = lumbar_branch(skeleton)
    q, qd, qdd = (cs.SX.sym(n, 20) for n in ("q", "qd", "qdd"))
    l, ld, ldd = (cs.SX.sym(n, 3) for n in ("l", "ld", "ldd"))
    tau, lumbar = rnea_branch_expr(own, branch, q, qd, qdd, l, ld, ldd)
    wrench = branch_wrench_expr(own, branch, q, qd, qdd, l, ld, ldd)
    f = cs.Function("f", [q, qd, qdd, l, ld, ldd], [tau, lumbar, wrench])
    welded_f = cs.Function("w", [q, qd, qdd], [rnea_expr(skeleton, q, qd, qdd)])
    return own, branch, f, welded_f


def _pinocchio_23(own, branch):
    """The independent model: Pinocchio's own tree of the un-welded skeleton plus the lumbar chain."""
    model = pinocchio_model_from_skeleton(own)
    pelvis = model.getJointId("pelvis_rotation")
    parent = pelvis
    for k, joint in enumerate((pin.JointModelRZ(), pin.JointModelRX(), pin.JointModelRY())):
        placement = pin.SE3(np.eye(3), np.asarray(branch.origin)) if k == 0 else pin.SE3.Identity()
        parent = model.addJoint(parent, joint, placement, f"lumbar_{k}")
    body = branch.body
    model.appendBodyToJoint(parent, pin.Inertia(body.mass, np.asarray(body.com), np.asarray(body.inertia)), pin.SE3.Identity())
    return model


def _states(seed: int):
    rng = np.random.default_rng(seed)
    q = np.concatenate([rng.uniform(-1, 1, (N, 3)), rng.uniform(-np.pi, np.pi, (N, 3)), rng.uniform(-1.5, 1.5, (N, 14))], 1)
    lumbar = rng.uniform(-0.8, 0.8, (N, 3))
    return q, rng.uniform(-5, 5, (N, 20)), rng.uniform(-30, 30, (N, 20)), lumbar, rng.uniform(-5, 5, (N, 3)), rng.uniform(-30, 30, (N, 3))


def test_branch_rnea_equals_pinocchio_23_dof_model(welded):
    own, branch, f, _ = _functions(welded)
    model = _pinocchio_23(own, branch)
    assert model.nq == 23
    data = model.createData()
    order = [model.names[i] for i in range(1, model.njoints)]
    # Pinocchio orders the joints depth-first: the lumbar joints come after the pelvis's subtree as added
    index = [order.index(name) for name in [j.coordinate.name for j in own.joints] + ["lumbar_0", "lumbar_1", "lumbar_2"]]
    q, v, a, l, ld, ldd = _states(3)
    tau, lumbar, _ = (x.full() for x in f.map(N)(q.T, v.T, a.T, l.T, ld.T, ldd.T))
    errors = []
    for k in range(N):
        qq, vv, aa = np.zeros(23), np.zeros(23), np.zeros(23)
        qq[index], vv[index], aa[index] = (np.concatenate([x[k], y[k]]) for x, y in ((q, l), (v, ld), (a, ldd)))
        reference = pin.rnea(model, data, qq, vv, aa)[index]
        errors.append(worst_error(np.concatenate([tau[:, k], lumbar[:, k]]), reference))
    assert max(errors) <= TOL, max(errors)


def test_zero_lumbar_motion_is_the_welded_model(welded):
    _, _, f, welded_f = _functions(welded)
    q, v, a, _, _, _ = _states(5)
    zeros = np.zeros((3, N))
    tau, _, _ = (x.full() for x in f.map(N)(q.T, v.T, a.T, zeros, zeros, zeros))
    assert worst_error(tau, welded_f.map(N)(q.T, v.T, a.T).full()) <= TOL
    # and the lumbar motion matters (the comparison above is not vacuous)
    bent = np.full((3, N), 0.3)
    tau_bent = f.map(N)(q.T, v.T, a.T, bent, zeros, zeros)[0].full()
    assert np.abs(tau_bent[:6] - tau[:6]).max() > 1.0


def test_wrench_is_the_upper_bodys_newton_euler_balance(welded):
    """At rest with the pelvis still (q̇ = q̈ = 0) the wrench at the LJC is the upper body's weight and
    its moment: F = -m g, M = c x F (pelvis frame, c the COM turned by the lumbar angles), and the
    lumbar torques are the joint axes dotted with that moment."""
    own, branch, f, _ = _functions(welded)
    body = branch.body
    rng = np.random.default_rng(8)
    q = np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.6, 0.6, 3), np.zeros(14)])
    l = rng.uniform(-0.5, 0.5, 3)
    _, lumbar, wrench = (x.full().ravel() for x in f(q, np.zeros(20), np.zeros(20), l, np.zeros(3), np.zeros(3)))
    R = _pelvis_rotation(q)
    g_p = R.T @ np.asarray(own.gravity)
    c = pelvis_R_upper_body(l) @ np.asarray(body.com)
    assert np.allclose(wrench[:3], -body.mass * g_p, atol=1e-9)
    assert np.allclose(wrench[3:], np.cross(c, -body.mass * g_p), atol=1e-9)
    assert np.allclose(lumbar, lumbar_joint_axes(l).T @ wrench[3:], atol=1e-9)


def _pelvis_rotation(q):
    def r(axis, angle):
        return pin.AngleAxis(angle, np.eye(3)[axis]).toRotationMatrix()
    return r(2, q[3]) @ r(0, q[4]) @ r(1, q[5])


def test_refuses_a_skeleton_without_the_upper_body():
    skeleton = build_model(Subject("male", 30, 1.72, 70.0)).skeleton
    with pytest.raises(InputError, match="upper body"):
        lumbar_branch(skeleton)


def test_branch_equals_the_numpy_trunk_module():
    """Two writings of the same physics: lbmsk.dynamics.trunk (numpy Newton-Euler over the pelvis chain)
    and the symbolic RNEA branch; moments, wrench and generalized forces agree to 1e-9."""
    from lbmsk.dynamics.trunk import lumbar_dynamics

    model = build_model(Subject("male", 30, 1.72, 70.0, upper_body=True))
    own, branch, f, _ = _functions(model.skeleton)
    q, v, a, l, ld, ldd = _states(9)
    tau, lumbar, wrench = (x.full().T for x in f.map(N)(q.T, v.T, a.T, l.T, ld.T, ldd.T))
    numpy = lumbar_dynamics(model, q, v, a, l, ld, ldd)
    assert worst_error(lumbar, numpy.moments) <= TOL
    R = np.stack([_pelvis_rotation(x) for x in q])  # ground_R_pelvis
    to_pelvis = lambda x: np.einsum("nji,nj->ni", R, x)  # noqa: E731
    assert worst_error(wrench[:, :3], to_pelvis(numpy.force)) <= TOL
    assert worst_error(wrench[:, 3:], to_pelvis(numpy.moment)) <= TOL
    welded_tau = np.stack([model.rnea(q[k], v[k], a[k]) for k in range(N)])
    assert worst_error(tau, welded_tau + numpy.correction) <= TOL
