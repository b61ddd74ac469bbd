"""lbmsk.muscle.equations: one source on three backends (numpy, numba, CasADi) and the derivatives
written next to each equation, against CasADi's AD and central finite differences."""

from __future__ import annotations

import _paper_reference as paper
import numpy as np
import pytest

from lbmsk.muscle import equations as E
from lbmsk.muscle.compiled import numba_available
from lbmsk.muscle.parameters import mtg_parameters

casadi = pytest.importorskip("casadi")


@pytest.fixture(scope="module")
def coef(male):
    return mtg_parameters(male).coefficients


def _points(coef, n=400, seed=0):
    """(θ, ω) and one MTG's constants per point: angles over and beyond the ROMs, speeds either way
    past |ωmax| (both branches of Eq. 8 and the ramp of Eq. 7 are crossed)."""
    rng = np.random.default_rng(seed)
    d, j = rng.integers(0, 2, n), rng.integers(0, 14, n)
    theta = rng.uniform(-3.0, 1.5, n)
    omega = rng.uniform(-25.0, 25.0, n)
    angle = [c[d, j] for c in coef.angle]
    velocity = [c[d, j] for c in coef.velocity]
    passive = [c[j] for c in coef.passive]
    return theta, omega, angle, velocity, passive, coef.per_mtg[0][d, j]


def _casadi_eval(func, args):
    """``func`` bound to CasADi, built on scalar symbols for the array arguments, evaluated point by point."""
    eq = E.bind(E.casadi_primitives())
    syms = [casadi.SX.sym(f"x{i}") for i in range(len(args))]
    f = casadi.Function("f", syms, [getattr(eq, func)(*syms)])
    return np.array([float(f(*(float(a[k]) for a in args))) for k in range(len(args[0]))])


CASES = {
    "torque_angle": lambda t, w, ang, vel, pas, tau0: (t, *ang),
    "torque_angle_derivative": lambda t, w, ang, vel, pas, tau0: (t, *ang),
    "torque_velocity": lambda t, w, ang, vel, pas, tau0: (w, *vel),
    "torque_velocity_derivative": lambda t, w, ang, vel, pas, tau0: (w, *vel),
    "passive_torque": lambda t, w, ang, vel, pas, tau0: (t, w, *pas),
    "passive_torque_dtheta": lambda t, w, ang, vel, pas, tau0: (t, *pas[:4]),
    "passive_energy": lambda t, w, ang, vel, pas, tau0: (t, *pas[:4]),
}


# The paper's closed forms (tests/_paper_reference.py: Eqs. 5, 7, 8 branch by branch, the table
# values read from data/*.csv) at point k, whose MTG is direction d[k] of joint j[k] (the male fixture).
PAPER = {
    "torque_angle": lambda t, w, d, j: paper.tau_theta(paper.DOFS[j % 7], "+-"[d], t),
    "torque_velocity": lambda t, w, d, j: paper.tau_omega(paper.DOFS[j % 7], "+-"[d], w),
    "passive_torque": lambda t, w, d, j: paper.passive(paper.DOFS[j % 7], True, t, w),
}


def _mtg_of_points(n=400, seed=0):
    """(d, j) of :func:`_points` with the same seed (the same draws, in the same order)."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, 2, n), rng.integers(0, 14, n)


@pytest.mark.parametrize("name", sorted(CASES))
def test_numpy_numba_and_casadi_evaluate_the_same_equation(coef, name):
    points = _points(coef)
    args = [np.asarray(a, float) for a in CASES[name](*points)]
    reference = getattr(E, name)(*args)
    if name in PAPER:  # numpy against the paper's closed form; the other backends against numpy
        d, j = _mtg_of_points()
        closed = [PAPER[name](points[0][k], points[1][k], d[k], j[k]) for k in range(d.size)]
        np.testing.assert_allclose(reference, closed, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(_casadi_eval(name, args), reference, rtol=1e-13, atol=1e-13)
    if numba_available():
        from lbmsk.muscle.compiled import equations

        compiled = getattr(equations(), name)
        np.testing.assert_allclose([compiled(*(float(a[k]) for a in args)) for k in range(args[0].size)], reference,
                                   rtol=1e-13, atol=1e-13)


def test_activation_equations_on_every_backend():
    rng = np.random.default_rng(3)
    u, a, a_dot = rng.random(300), rng.random(300), rng.normal(size=300) * 5
    t_act, t_deact = np.full(300, 0.04625), np.full(300, 0.185)
    for name, args in (("activation_rate", (u, a, t_act, t_deact)), ("excitation_from_activation", (a, a_dot, t_act, t_deact))):
        reference = getattr(E, name)(*args)
        np.testing.assert_allclose(_casadi_eval(name, args), reference, rtol=1e-14, atol=1e-14)
        if numba_available():
            from lbmsk.muscle.compiled import equations

            compiled = getattr(equations(), name)
            np.testing.assert_array_equal([compiled(*(float(x[k]) for x in args)) for k in range(300)], reference)


@pytest.mark.parametrize("value, derivative, variable", [
    ("torque_angle", "torque_angle_derivative", 0),
    ("torque_velocity", "torque_velocity_derivative", 0),
    ("passive_torque", "passive_torque_dtheta", 0),
])
def test_derivatives_match_casadi_ad_and_finite_differences(coef, value, derivative, variable):
    theta, omega, angle, velocity, passive, _ = _points(coef, seed=1)
    args = [np.asarray(a, float) for a in CASES[value](theta, omega, angle, velocity, passive, None)]
    extra = args if derivative != "passive_torque_dtheta" else [args[0], *args[2:6]]
    closed = getattr(E, derivative)(*extra)
    # CasADi AD of the same equation (away from the kinks, where AD picks a side of its own).
    eq = E.bind(E.casadi_primitives())
    syms = [casadi.SX.sym(f"x{i}") for i in range(len(args))]
    grad = casadi.Function("g", syms, [casadi.jacobian(getattr(eq, value)(*syms), syms[variable])])
    h = 1e-6
    plus, minus = list(args), list(args)
    plus[variable], minus[variable] = args[variable] + h, args[variable] - h
    fd = (getattr(E, value)(*plus) - getattr(E, value)(*minus)) / (2 * h)
    # Points within 2h of a kink are left to the one-sided convention of the module doc.
    smooth = np.abs(fd - (getattr(E, value)(*args) - getattr(E, value)(*minus)) / h) < 1e-3 * np.maximum(np.abs(fd), 1.0)
    assert smooth.mean() > 0.9
    ad = np.array([float(grad(*(float(a[k]) for a in args))) for k in range(args[0].size)])
    np.testing.assert_allclose(closed[smooth], ad[smooth], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(closed[smooth], fd[smooth], rtol=1e-6, atol=1e-6)
    assert np.ptp(closed) > 0.1  # the points really exercise the slope


def test_bind_rebinds_every_equation_and_needs_all_primitives():
    calls = []

    def maximum(x, y):
        calls.append("maximum")
        return np.maximum(x, y)

    eq = E.bind({"maximum": maximum, "exp": np.exp, "where": np.where})
    assert eq.capacity(eq.torque_angle(0.2, 1.0, 0.0, -1.0), eq.torque_velocity(0.0, 0.1, 4.0, 0.1, 1.5), 100.0) \
        == pytest.approx(96.0)
    assert calls.count("maximum") == 4  # the ramp of Eq. 7 and the three clamps of Eq. 8, through the new globals
    assert E.maximum is np.maximum  # the module's own functions are untouched
    with pytest.raises(ValueError, match="where"):
        E.bind({"maximum": np.maximum, "exp": np.exp})
