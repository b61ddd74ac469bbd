"""lbmsk.codegen.symbolic: the CasADi M(q), F(q, q̇), inverse dynamics and MTG torque equal Pinocchio's
and lbmsk.muscle.torques' at 1,000 random states to 1e-9 (|Δ| <= 1e-9 max(|reference|, 1) entry by entry),
and their CasADi derivatives equal Pinocchio's analytic ones."""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest

cs = pytest.importorskip("casadi")

import _paper_reference as paper

from lbmsk.codegen.symbolic import (
    SymbolicModel,
    bias_force_expr,
    mass_matrix_expr,
    mtg_torque_expr,
    require_casadi,
    symbolic_model,
)
from lbmsk.dynamics.derivatives import mtg_torque_derivatives, rnea_derivatives
from lbmsk.errors import LbmskError
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import joint_torque

N_RANDOM = 1000
TOL = 1e-9


def worst_error(value: np.ndarray, reference: np.ndarray) -> float:
    return float(np.max(np.abs(value - reference) / np.maximum(np.abs(reference), 1.0)))


@pytest.fixture(scope="module", params=["male", "female"])
def pair(request, male, female):
    subject = male if request.param == "male" else female
    model = build_model(subject)
    return model, symbolic_model(model)


def random_states(seed: int, n: int = N_RANDOM):
    rng = np.random.default_rng(seed)
    q = np.concatenate([rng.uniform(-1.0, 1.0, (n, 3)), rng.uniform(-np.pi, np.pi, (n, 3)), rng.uniform(-1.5, 1.5, (n, 14))], axis=1)
    return q, rng.uniform(-5.0, 5.0, (n, 20)), rng.uniform(-30.0, 30.0, (n, 20))


def test_mass_matrix_bias_and_inverse_dynamics_equal_pinocchio(pair):
    model, sym = pair
    q, v, a = random_states(11)
    M_all = sym.mass_matrix.map(N_RANDOM)(q.T).full().reshape(20, N_RANDOM, 20)  # (row, state, col)
    F_all = sym.bias_force.map(N_RANDOM)(q.T, v.T).full()
    ID_all = sym.inverse_dynamics.map(N_RANDOM)(q.T, v.T, a.T).full()
    pm, pd = model.pin_model, model.pin_data
    errors = {"M": 0.0, "F": 0.0, "ID": 0.0}
    for k in range(N_RANDOM):
        M_pin = pin.crba(pm, pd, q[k])
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        errors["M"] = max(errors["M"], worst_error(M_all[:, k, :], M_pin))
        nle = pin.nonLinearEffects(pm, pd, q[k], v[k])
        errors["F"] = max(errors["F"], worst_error(F_all[:, k], -nle))  # F = -nonLinearEffects
        errors["ID"] = max(errors["ID"], worst_error(ID_all[:, k], pin.rnea(pm, pd, q[k], v[k], a[k])))
    assert max(errors.values()) <= TOL, errors
    # Eq. 10 is consistent: ID = M qdd - F
    k = 0
    np.testing.assert_allclose(ID_all[:, k], M_all[:, k, :] @ a[k] - F_all[:, k], rtol=1e-12, atol=1e-9)


def test_mtg_torque_equals_mtg_module_and_the_papers_equations(male, female):
    """CasADi's Eq. 12 against lbmsk.muscle.torques, and against the paper's closed form
    (tests/_paper_reference.py: Eqs. 5-8 written out, the tables read from data/*.csv) for the
    fixtures' subjects (male 25 y, 1.80 m, 80 kg, right-dominant; female 22 y, 1.65 m, 60 kg)."""
    references = (paper.SubjectReference(True, 25, 1.80, 80.0, "right"), paper.SubjectReference(False, 22, 1.65, 60.0))
    for seed, subject, reference in ((21, male, references[0]), (22, female, references[1])):
        params = mtg_parameters(subject)
        sym = symbolic_model(subject, params)
        rng = np.random.default_rng(seed)
        span = params.theta_max - params.theta_min
        theta = params.theta_min - 0.2 * span + 1.4 * span * rng.random((N_RANDOM, 14))
        omega = rng.uniform(-1.5, 1.5, (N_RANDOM, 14)) * params.omega_max.max(axis=0)
        a_pos, a_neg = rng.random((N_RANDOM, 14)), rng.random((N_RANDOM, 14))
        value = sym.mtg_torque.map(N_RANDOM)(theta.T, omega.T, a_pos.T, a_neg.T).full().T
        assert worst_error(value, joint_torque(params, a_pos, a_neg, theta, omega)) <= TOL
        assert worst_error(value, reference.joint_torque(a_pos, a_neg, theta, omega)) <= TOL


def test_casadi_derivatives_equal_pinocchio_analytic_derivatives(pair):
    model, sym = pair
    q, qd, qdd = (cs.SX.sym(n, 20) for n in ("q", "qd", "qdd"))
    tau = sym.inverse_dynamics(q, qd, qdd)
    jac = cs.Function("id_jacobians", [q, qd, qdd], [cs.jacobian(tau, q), cs.jacobian(tau, qd), cs.jacobian(tau, qdd)])
    qs, vs, accs = random_states(12, 20)
    for k in range(20):
        d = rnea_derivatives(model, qs[k], vs[k], accs[k])
        for symbolic, analytic in zip(jac(qs[k], vs[k], accs[k]), d):
            assert worst_error(symbolic.full(), analytic) <= TOL


def test_casadi_mtg_derivatives_equal_closed_form(male):
    params = mtg_parameters(male)
    sym = symbolic_model(male, params)
    th, om, ap, an = (cs.SX.sym(n, 14) for n in ("theta", "omega", "a_pos", "a_neg"))
    tau = sym.mtg_torque(th, om, ap, an)
    jac = cs.Function("mtg_jacobians", [th, om, ap, an], [cs.diag(cs.jacobian(tau, v)) for v in (th, om, ap, an)])
    rng = np.random.default_rng(23)
    theta = rng.uniform(params.theta_min, params.theta_max, (50, 14))
    omega = rng.uniform(-8.0, 8.0, (50, 14))
    a_pos, a_neg = rng.random((50, 14)), rng.random((50, 14))
    d = mtg_torque_derivatives(params, a_pos, a_neg, theta, omega)
    values = [x.full().T for x in jac.map(50)(theta.T, omega.T, a_pos.T, a_neg.T)]
    for symbolic, closed in zip(values, (d.dtau_dtheta, d.dtau_domega, d.dtau_da[0], d.dtau_da[1])):
        assert worst_error(symbolic, closed) <= TOL


def test_structure_and_builders(male):
    model = build_model(male)
    sym = symbolic_model(model)
    assert isinstance(sym, SymbolicModel)
    assert [f.name() for f in sym.functions] == ["lbmsk_mass_matrix", "lbmsk_bias_force", "lbmsk_inverse_dynamics", "lbmsk_mtg_torque"]
    assert sym.mass_matrix.name_in() == ["q"] and sym.bias_force.name_in() == ["q", "qd"]
    assert sym.mtg_torque.name_in() == ["theta", "omega", "a_pos", "a_neg"]
    assert all(f.sparsity_out(0).is_dense() for f in sym.functions)
    # the expression builders take plain numbers too, and a Skeleton with parameters
    q = np.linspace(-0.5, 0.5, 20)
    M = cs.evalf(mass_matrix_expr(model.skeleton, list(q))).full()
    np.testing.assert_allclose(M, model.mass_matrix(q), atol=1e-12)
    F = cs.evalf(bias_force_expr(model.skeleton, list(q), [0.0] * 20)).full().ravel()
    np.testing.assert_allclose(F, -pin.computeGeneralizedGravity(model.pin_model, model.pin_data, q), atol=1e-10)
    params = mtg_parameters(male)
    tau = cs.evalf(mtg_torque_expr(params, [0.1] * 14, [0.5] * 14, [0.2] * 14, [0.3] * 14)).full().ravel()
    np.testing.assert_allclose(tau, joint_torque(params, 0.2, 0.3, np.full(14, 0.1), np.full(14, 0.5)), rtol=1e-13)
    sym2 = symbolic_model(model.skeleton, params)
    np.testing.assert_allclose(sym2.mass_matrix(q).full(), model.mass_matrix(q), atol=1e-12)
    with pytest.raises(ValueError, match="MTG parameters"):
        symbolic_model(model.skeleton)
    with pytest.raises(ValueError, match="20 entries"):
        mass_matrix_expr(model.skeleton, cs.SX.sym("q", 3))
    # the legs do not couple
    assert np.all(M[6:13, 13:20] == 0.0)


def test_missing_casadi_is_a_one_line_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)  # import casadi now raises ImportError
    with pytest.raises(LbmskError, match=r"install lbmsk\[symbolic\]"):
        require_casadi()


# -- examples/tracking_nmpc.py (Eqs. 15-16 with IPOPT), reduced ----------------------------------


def _load_example():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[3] / "examples" / "tracking_nmpc.py"
    if not path.exists():
        pytest.skip(f"example not present: {path}")
    spec = importlib.util.spec_from_file_location("lbmsk_example_tracking_nmpc", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_tracking_example_reduced(male):
    example = _load_example()
    duration, nodes = 0.1, 10
    result = example.solve_tracking(male, duration=duration, nodes=nodes, tracked={"hip_flexion_r": 0.2, "knee_angle_r": -0.3})
    assert result.success, result.status
    assert max(result.rms_error_deg().values()) < 1.0
    params = mtg_parameters(male)
    tol = 1e-6
    assert np.all(result.theta >= params.theta_min - tol) and np.all(result.theta <= params.theta_max + tol)
    assert np.all(result.activations >= -tol) and np.all(result.activations <= 1 + tol)
    assert np.all(result.activation_rate <= 2 / params.t_act + tol) and np.all(result.activation_rate >= -2 / params.t_deact - tol)
    # the solution satisfies Eq. 10 with Eq. 12, checked independently with Pinocchio and lbmsk.muscle.torques
    model = build_model(male)
    h = duration / nodes
    for k in range(nodes):
        q = np.concatenate([np.zeros(6), result.theta[k + 1]])
        v = np.concatenate([np.zeros(6), result.omega[k + 1]])
        a = np.concatenate([np.zeros(6), (result.omega[k + 1] - result.omega[k]) / h])
        tau = model.rnea(q, v, a)[6:]
        mtg = joint_torque(params, result.activations[0, k + 1], result.activations[1, k + 1], result.theta[k + 1], result.omega[k + 1])
        np.testing.assert_allclose(tau, mtg, atol=1e-5)
        np.testing.assert_allclose(result.theta[k + 1], result.theta[k] + h * result.omega[k + 1], atol=1e-9)
