"""Each equation written once: Eq. 12 (the MTG joint torque) is composed in exactly one function,
lbmsk.muscle.equations.mtg_joint_torque, which every backend evaluates (numpy, numba, CasADi, the
derivative code); Eq. 9's rate limits, the MTG column names and the interleave helpers are defined
once. The numeric check evaluates Eq. 12 by hand from the paper's formula (docs/EQUATIONS.md, rows
5, 7, 8 and 12) from the raw parameters, not from the packed coefficients."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

import lbmsk
from lbmsk.muscle import equations as E
from lbmsk.muscle.compiled import numba_available
from lbmsk.muscle.parameters import N_JOINTS, mtg_parameters

PACKAGE = Path(lbmsk.__file__).parent


_QUALIFIERS = {"E", "eq", "equations"}  # how modules reach lbmsk.muscle.equations (bound or not)


def _calls_by_function() -> dict[tuple[str, str], set[str]]:
    """(module path, function qualname) -> the equations it calls: ``E.f(...)``/``eq.f(...)``, a bare
    ``f(...)`` inside equations.py, ``_eq_f(...)`` (the compiled kernels' globals) as ``f``."""
    found: dict[tuple[str, str], set[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        rel = path.relative_to(PACKAGE).as_posix()

        def called(f) -> str:
            if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id in _QUALIFIERS:
                return f.attr
            if isinstance(f, ast.Name):
                if f.id.startswith("_eq_"):
                    return f.id.removeprefix("_eq_")
                if rel == "muscle/equations.py":
                    return f.id
            return ""

        def visit(node, prefix):
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    name = f"{prefix}{child.name}"
                    if not isinstance(child, ast.ClassDef):
                        calls = found.setdefault((rel, name), set())
                        calls.update(called(sub.func) for sub in ast.walk(child) if isinstance(sub, ast.Call))
                    visit(child, name + ".")
        visit(tree, "")
    return found


def _callers(name: str) -> set[tuple[str, str]]:
    return {key for key, calls in _calls_by_function().items() if name in calls}


def _defined() -> dict[str, list[str]]:
    defined: dict[str, list[str]] = {}
    for (path, name) in _calls_by_function():
        defined.setdefault(name.rsplit(".", 1)[-1], []).append(path)
    return defined


def test_eq12_is_assembled_in_exactly_one_function():
    # Eq. 12's sum a+ C+ + a- C- + τp and its product a C are called by the composition only.
    assert _callers("joint_torque") == {("muscle/equations.py", "mtg_joint_torque")}
    assert _callers("mtg_torque") == {("muscle/equations.py", "mtg_part")}
    # C = τω τθ τ0: in the composition, and in the derivative of Eq. 12 (product rule) only.
    assert _callers("capacity") == {("muscle/equations.py", "mtg_part"),
                                    ("dynamics/derivatives.py", "mtg_torque_derivatives")}
    # Every backend calls the composition.
    callers = _callers("mtg_joint_torque")
    for site in [("muscle/torques.py", "eq12_terms"),
                 ("muscle/compiled.py", "_k_mtg_torque"), ("muscle/compiled.py", "_k_terms_frames"),
                 ("muscle/mtg_kernels.py", "MTGEvaluator.torque"), ("codegen/symbolic.py", "mtg_torque_expr")]:
        assert site in callers, site
    source = {name: (PACKAGE / name).read_text(encoding="utf-8") for name in ("muscle/torques.py", "dynamics/derivatives.py")}
    assert "return eq12_terms(" in source["muscle/torques.py"] and "= eq12_terms(" in source["dynamics/derivatives.py"]
    # grep "Eq. 12" in equations.py finds the one composition among its functions' docstrings.
    tree = ast.parse((PACKAGE / "muscle" / "equations.py").read_text(encoding="utf-8"))
    named = [f.name for f in tree.body if isinstance(f, ast.FunctionDef) and (ast.get_docstring(f) or "").startswith("Eq. 12")]
    assert named == ["mtg_joint_torque"]


def test_rate_limits_columns_and_interleave_are_defined_once():
    defined = _defined()
    assert sorted(defined["activation_rate_limits"]) == ["control/bounds.py", "muscle/equations.py"]  # bounds' is a wrapper
    # Eq. 9's rate limits f(0, a), f(1, a): composed in equations.activation_rate_limits, which the
    # NMPC bounds and the dynamic optimisation call instead of re-assembling its branches.
    for name in ("activation_fall", "activation_rise", "activation_factor"):
        assert not {path for path, _ in _callers(name)} & {"control/bounds.py", "optimisation/dynamic.py"}, name
    assert ("control/bounds.py", "activation_rate_limits") in _callers("activation_rate_limits")
    assert ("optimisation/dynamic.py", "_rate_bounds") in _callers("activation_rate_limits")
    for name in ("interleave", "deinterleave", "mtg_columns"):
        assert defined[name] == ["muscle/labels.py"], name
    for name in ("_interleave", "_deinterleave", "activation_columns"):
        assert name not in defined, name
    source = "\n".join(p.read_text(encoding="utf-8") for p in PACKAGE.rglob("*.py"))
    # The packed coefficients are read by the named rows of equations.py, not by bare indices.
    for pattern in (r"\b(cm|cj)\[\d", r"\.per_mtg\[\d", r"\.per_joint\[\d", r"\bcm\[\d*:\d"):
        assert not re.search(pattern, source), pattern


# --------------------------------------------------------------------------------------------
# Eq. 12 by hand (docs/EQUATIONS.md), against every backend
# --------------------------------------------------------------------------------------------


def _eq12_by_hand(p, theta, omega, a_pos, a_neg, j, damping_sign=-1.0):
    """τ_j = a+ τω+ τθ+ τ0+ + a- τω- τθ- τ0- + τp, scalar by scalar from the raw parameters."""
    tau = 0.0
    for d, (sign, a) in enumerate(((1.0, a_pos), (-1.0, a_neg))):
        p1, p2, p3 = p.poly[d, j]
        tau_theta = max(0.0, p1 + p2 * theta + p3 * theta ** 2)  # Eq. 7
        w_max, gamma, s, r = p.omega_max[d, j], p.gamma[d, j], p.slope_s[d, j], p.asymptote_r[d, j]
        v = sign * omega  # the MTG's shortening velocity
        if v >= w_max:  # Eq. 8
            tau_omega = 0.0
        elif v >= 0.0:
            tau_omega = (w_max - v) / (w_max + gamma * v)
        else:
            tau_omega = ((1 - r) * w_max + s * v * r * (gamma + 1)) / ((1 - r) * w_max + s * v * (gamma + 1))
        tau += a * tau_omega * tau_theta * p.tau0[d, j]
    passive = (p.k1[j] * np.exp(-p.k2[j] * (theta - p.theta_min[j])) - p.k3[j] * np.exp(p.k4[j] * (theta - p.theta_max[j]))
               + damping_sign * p.damping[j] * omega)  # Eq. 5
    return tau + passive


@pytest.fixture(scope="module")
def params(male):
    return mtg_parameters(male)


@pytest.fixture(scope="module")
def state(params):
    rng = np.random.default_rng(12)
    n = 6
    mid = 0.5 * (params.theta_min + params.theta_max)
    theta = mid + rng.uniform(-0.6, 0.6, (n, N_JOINTS)) * (params.theta_max - params.theta_min)
    omega = rng.uniform(-6.0, 6.0, (n, N_JOINTS))
    omega[0] = 0.0
    a = rng.uniform(0.05, 1.0, (2, n, N_JOINTS))
    return theta, omega, a


def _backends(params, theta, omega, a):
    """Eq. 12 joint torques (n, 14) from each backend."""
    from lbmsk.dynamics.derivatives import mtg_torque_derivatives
    from lbmsk.muscle.mtg_kernels import MTGEvaluator
    from lbmsk.muscle.torques import joint_torque, mtg_terms

    out = {"torques.joint_torque": joint_torque(params, a[0], a[1], theta, omega),
           "mtg_terms numpy": mtg_terms(params, theta, omega, a, kernel="numpy").joint_torque,
           "derivatives": mtg_torque_derivatives(params, a[0], a[1], theta, omega).torque}
    kernels = ["numpy"] + (["numba"] if numba_available() else [])
    if numba_available():
        out["mtg_terms numba"] = mtg_terms(params, theta, omega, a, kernel="numba").joint_torque
    for kernel in kernels:
        ev = MTGEvaluator(params, kernel)
        rows = []
        for k in range(theta.shape[0]):
            tau = np.empty(N_JOINTS)
            ev.torque(theta[k], omega[k], np.ascontiguousarray(a[:, k].reshape(-1)), True, tau)
            rows.append(tau)
        out[f"MTGEvaluator {kernel}"] = np.array(rows)
    try:
        import casadi
    except ImportError:
        return out
    from lbmsk.codegen.symbolic import mtg_torque_expr

    syms = [casadi.SX.sym(name, N_JOINTS) for name in ("theta", "omega", "a_pos", "a_neg")]
    f = casadi.Function("tau", syms, [mtg_torque_expr(params, *syms)])
    out["casadi"] = np.array([np.asarray(f(theta[k], omega[k], a[0, k], a[1, k])).ravel() for k in range(theta.shape[0])])
    return out


def test_every_backend_evaluates_eq12_as_written_in_the_paper(params, state):
    theta, omega, a = state
    joints = [3, 7]  # two of the 14 joints (MTG pairs), one per leg
    hand = np.array([[_eq12_by_hand(params, theta[k, j], omega[k, j], a[0, k, j], a[1, k, j], j) for j in joints]
                     for k in range(theta.shape[0])])
    flipped = np.array([[_eq12_by_hand(params, theta[k, j], omega[k, j], a[0, k, j], a[1, k, j], j, damping_sign=1.0)
                         for j in joints] for k in range(theta.shape[0])])
    # The check has the power to see a flipped damping sign (ω != 0 in all but the first frame).
    assert np.all(np.abs(flipped[1:] - hand[1:]) > 1e-6 * np.abs(hand[1:]).max())
    for name, tau in _backends(params, theta, omega, a).items():
        np.testing.assert_allclose(tau[:, joints], hand, rtol=1e-12, atol=1e-12 * np.abs(hand).max(), err_msg=name)
        assert not np.allclose(tau[1:, joints], flipped[1:], rtol=1e-9, atol=0.0), name


def test_backends_agree_on_all_joints_bit_for_bit_where_they_should(params, state):
    theta, omega, a = state
    out = _backends(params, theta, omega, a)
    reference = out["mtg_terms numpy"]
    for name, tau in out.items():
        np.testing.assert_allclose(tau, reference, rtol=1e-12, atol=1e-12, err_msg=name)
    # The numpy paths are one source evaluated alike: identical bits.
    for name in ("torques.joint_torque", "derivatives"):
        np.testing.assert_array_equal(out[name], reference, err_msg=name)


def test_packed_layout_is_named(female):
    p = mtg_parameters(female)
    co = p.coefficients
    assert co.per_mtg.shape == (E.N_PER_MTG, 2, N_JOINTS) and co.per_joint.shape == (E.N_PER_JOINT, N_JOINTS)
    np.testing.assert_array_equal(co.per_mtg[E.TAU0], p.tau0)
    np.testing.assert_array_equal(co.tau0, p.tau0)
    for k, row in enumerate((E.ANGLE_P1, E.ANGLE_P2, E.ANGLE_P3)):
        np.testing.assert_array_equal(co.per_mtg[row], p.poly[..., k])
    np.testing.assert_array_equal(co.per_mtg[E.VELOCITY_GAMMA], p.gamma)
    np.testing.assert_array_equal(co.per_mtg[E.VELOCITY_R], p.asymptote_r)
    np.testing.assert_array_equal(co.per_joint[E.PASSIVE_DAMPING], p.damping)
    assert len(co.angle) == 3 and len(co.velocity) == 4 and len(co.passive) == 5
