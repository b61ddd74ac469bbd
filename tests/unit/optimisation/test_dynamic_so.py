"""The dynamic static optimisation (lbmsk.optimisation.dynamic): activations that Eq. 9 realises.

Checked against computations that do not share its transcription: Eq. 9 integrated by LSODA from
its excitations, the closed form where no rate binds, the closed-form fastest rise (Lambert W) after
a torque step, and IPOPT on the same NLP in another formulation (reserve as variables, torque
balance as equality)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO
from scipy.integrate import solve_ivp
from scipy.special import lambertw

from lbmsk.cli.main import main
from lbmsk.errors import ArgumentError
from lbmsk.muscle.activation import activation_rate
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation import Problem, solve
from lbmsk.optimisation.static import static_optimization

EXAMPLE = REPO / "data" / "examples"
T_ACT, T_DEACT = 0.04625, 0.185  # s, the 25-year-old's (t_deact = 4 t_act)


def _dynamic(capacity, target, dt, **settings):
    return solve(Problem(capacity, target), "dynamic", dt=dt, t_act=T_ACT, t_deact=T_DEACT, **settings)


def fastest_rise(a0: float, elapsed: np.ndarray, t_act: float = T_ACT) -> np.ndarray:
    """Closed form of da/dt = f(1, a) = (1 - a) / (t_act (0.5 + 1.5 a)) from a(0) = a0: separating,
    G(a) = -1.5 a - 2 ln(1 - a) grows by elapsed / t_act; with y = 1 - a, y e^(-0.75 y) = e^(-(G + 1.5) / 2),
    so y = -W0(-0.75 e^(-(G + 1.5) / 2)) / 0.75 (principal branch: 0.75 y < 1)."""
    g = -1.5 * a0 - 2.0 * np.log(1.0 - a0) + elapsed / t_act
    y = -lambertw(-0.75 * np.exp(-(g + 1.5) / 2.0), 0).real / 0.75
    return 1.0 - y


def test_fastest_rise_closed_form_solves_eq9():
    elapsed = np.linspace(0.0, 0.2, 201)
    a = fastest_rise(0.1, elapsed)
    assert a[0] == pytest.approx(0.1, abs=1e-12)
    ode = solve_ivp(lambda _, y: activation_rate(1.0, y, T_ACT, T_DEACT), (0.0, 0.2), [0.1], t_eval=elapsed,
                    method="Radau", rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(a, ode.y[0], atol=1e-8)


# -- synthetic problems -------------------------------------------------------------------------

def test_slow_torques_equal_exact():
    """Torques slow enough that no rate bound binds (each DoF's torque keeps its sign, the inactive
    MTG stays at 0): the time coupling must change nothing."""
    n = 801
    t = np.arange(n) * 1e-3
    capacity = np.stack([np.tile([120.0, 60.0, 90.0], (n, 1)), np.tile([-80.0, -70.0, -40.0], (n, 1))])
    capacity[0, :, 2] *= 1.0 + 0.2 * np.sin(2 * np.pi * 0.5 * t)  # a capacity that varies slowly too
    target = np.column_stack([120.0 * (0.30 + 0.05 * np.sin(2 * np.pi * t)),
                              -70.0 * (0.50 + 0.10 * np.sin(2 * np.pi * 0.7 * t + 1.0)),
                              90.0 * (0.20 + 0.03 * np.cos(2 * np.pi * 1.2 * t))])
    dynamic = _dynamic(capacity, target, np.diff(t))
    exact = solve(Problem(capacity, target), "exact")
    np.testing.assert_allclose(dynamic.activations, exact.activations, atol=1e-3)
    assert np.abs(dynamic.reserves).max() < 1e-3  # N*m
    assert dynamic.equality_error < 1e-9


@pytest.mark.parametrize("cocontraction", [-1.8, 1.0])
def test_cocontraction_has_the_qp_solvers_meaning(cocontraction):
    """c a+ a- in each frame's cost (--cocontraction): where no rate bound binds the dynamic
    solution is the frame-by-frame one of the qp solver with the same c, and a reward beyond -2 |C-| / C+ (here -1.33 and -1.71) co-contracts,
    unlike c = 0."""
    n = 401
    t = np.arange(n) * 1e-3
    capacity = np.stack([np.tile([120.0, 60.0], (n, 1)), np.tile([-80.0, -70.0], (n, 1))])
    target = np.column_stack([120.0 * (0.30 + 0.05 * np.sin(2 * np.pi * t)), -70.0 * (0.50 + 0.10 * np.cos(2 * np.pi * t))])
    dynamic = solve(Problem(capacity, target, cocontraction=cocontraction), "dynamic", dt=np.diff(t), t_act=T_ACT, t_deact=T_DEACT)
    qp = solve(Problem(capacity, target, cocontraction=cocontraction), "qp")
    np.testing.assert_allclose(dynamic.activations, qp.activations, atol=1e-3)
    plain = _dynamic(capacity, target, np.diff(t))
    pair = np.minimum(dynamic.activations[0], dynamic.activations[1]).min()
    assert (pair > 0.05) if cocontraction < 0 else (pair < 1e-3)
    assert np.minimum(plain.activations[0], plain.activations[1]).max() < 1e-3


def test_torque_step_needs_a_reserve_only_around_the_step():
    """A step from 10 % to 60 % of capacity at t = 0.2 s is faster than Eq. 9: the reserve covers it
    around the step only (both signs cost alike, so the solution centres the rise on the step:
    a negative reserve before, a positive one after), and the activation rises as fast as Eq. 9
    allows -- the closed-form fastest rise from the pre-step activation, with u = 1."""
    n, step = 401, 200
    t = np.arange(n) * 1e-3
    capacity = np.stack([np.full((n, 1), 100.0), np.full((n, 1), -80.0)])
    target = np.where(np.arange(n) < step, 10.0, 60.0)[:, None]
    solution = _dynamic(capacity, target, np.diff(t))
    reserve, a_pos = solution.reserves[:, 0], solution.activations[0, :, 0]
    with_reserve = np.flatnonzero(np.abs(reserve) > 1e-4)
    first, last = with_reserve.min(), with_reserve.max()
    assert step - 30 < first < step < last < step + 60  # around the step ...
    assert np.all(np.abs(reserve[with_reserve.min(): with_reserve.max() + 1]) > 1e-4)  # ... in one piece
    assert np.abs(np.delete(reserve, np.arange(first, last + 1))).max() < 1e-6  # zero elsewhere
    assert reserve[first] < 0 < reserve[last]
    np.testing.assert_allclose(a_pos[: first - 1], 0.1, atol=1e-6)  # before: the closed form
    np.testing.assert_allclose(a_pos[last + 2:], 0.6, atol=1e-6)  # after: the closed form
    rise = fastest_rise(a_pos[first - 1], t[first: last + 1] - t[first - 1])
    np.testing.assert_allclose(a_pos[first: last + 1], rise, atol=1e-3)
    np.testing.assert_allclose(solution.excitations[0, first: last + 1, 0], 1.0, atol=1e-6)
    assert solution.activations[1].max() < 1e-6  # the "-" MTG is not used


def test_ipm_matches_ipopt():
    """The banded interior-point method and IPOPT (another formulation of the same NLP) agree."""
    pytest.importorskip("casadi")
    rng = np.random.default_rng(4)
    n, m = 150, 3
    t = np.arange(n) * 1e-3
    capacity = np.stack([rng.uniform(60, 120, m) * (1 + 0.1 * np.sin(9 * t))[:, None],
                         -rng.uniform(40, 90, m) * (1 + 0.1 * np.cos(7 * t))[:, None]])
    target = np.column_stack([70 * np.sin(2 * np.pi * 4 * t), 100 * np.cos(2 * np.pi * 3 * t) + 20,
                              np.where(t < 0.07, -30.0, 50.0)])  # sign changes, beyond capacity, a step
    ipm = _dynamic(capacity, target, np.diff(t))
    ipopt = _dynamic(capacity, target, np.diff(t), method="ipopt")
    assert np.abs(ipm.reserves).max() > 1.0  # the reserves are part of the comparison
    np.testing.assert_allclose(ipm.activations, ipopt.activations, atol=1e-6)
    np.testing.assert_allclose(ipm.reserves, ipopt.reserves, atol=1e-4)
    exact = solve(Problem(capacity, target), "exact")
    assert np.abs(ipm.activations - exact.activations).max() > 0.05  # the rate bounds do bind here


def test_dynamic_argument_errors(male):
    params = mtg_parameters(male)
    n = 5
    time, q = np.arange(n) * 0.01, np.zeros((n, 20))
    for kwargs, argument in (({"rate_limits": True}, "rate_limits"), ({"excitation_lowpass_hz": 6.0}, "excitation_lowpass_hz")):
        with pytest.raises(ArgumentError, match=argument):
            static_optimization(params, time, q, q, q, solver="dynamic", **kwargs)
    with pytest.raises(ArgumentError, match="time"):
        static_optimization(params, time[:1], q[:1], q[:1], q[:1], solver="dynamic")
    with pytest.raises(ArgumentError, match="method"):
        _dynamic(np.stack([np.ones((n, 1)), -np.ones((n, 1))]), np.zeros((n, 1)), np.full(n - 1, 0.01), method="newton")


def test_cli_so_dynamic(tmp_path):
    out = tmp_path / "so"
    assert main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), "--solver", "dynamic", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"] == "dynamic"
    assert summary["percent_frames_excitation_outside_0_1"]["any"] == 0.0


# -- the real trial -----------------------------------------------------------------------------
