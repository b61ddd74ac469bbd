"""Forward dynamics (lbmsk.dynamics.forward): the four levels, the integrators, files and the CLI."""

from __future__ import annotations

import functools
import math

import _paper_reference as paper
import numpy as np
import pinocchio as pin
import pytest

from lbmsk.cli.main import main
from lbmsk.dynamics.energy import energy
from lbmsk.dynamics.forward import simulate
from lbmsk.dynamics.integrators import Integrator
from lbmsk.dynamics.inverse import ExternalWrench, inverse_dynamics, rnea_frames
from lbmsk.dynamics.prescribed_loads import PrescribedLoads
from lbmsk.dynamics.simulation_inputs import initial_state_from_storage, input_columns, inputs_from_storage
from lbmsk.errors import LbmskError, SimulationError
from lbmsk.io.motion import motion_from_storage, read_motion
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import BY_NAME, COORDINATE_NAMES, JOINT_NAMES, PELVIS_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.muscle.activation import activation_rate
from lbmsk.muscle.labels import mtg_columns
from lbmsk.muscle.mtg_kernels import MTGEvaluator, numba_available
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import joint_torque, passive_torque
from lbmsk.outputs.simulation import simulation_columns, write_simulation

G = 9.80665
TIGHT = Integrator(method="DOP853", rtol=1e-11, atol=1e-11, output_dt=1e-2)


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


@pytest.fixture(scope="module")
def params(male):
    return mtg_parameters(male)


def _zeros(t):
    return np.zeros(20)


def _moving_state(seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=20) * 0.2, rng.normal(size=20)


# -- kernels ----------------------------------------------------------------------------------


@pytest.mark.skipif(not numba_available(), reason="numba not installed")
def test_compiled_kernels_match_the_mtg_module_and_the_papers_equations(params):
    """Both kernels against lbmsk.muscle.torques and the paper's Eq. 12 (tests/_paper_reference.py,
    the male fixture: 25 y, 1.80 m, 80 kg, right-dominant)."""
    paper_model = paper.SubjectReference(True, 25, 1.80, 80.0, "right")
    compiled = MTGEvaluator(params, "numba")
    reference = MTGEvaluator(params, "numpy")
    rng = np.random.default_rng(1)
    for _ in range(50):
        theta = rng.uniform(params.theta_min - 0.3, params.theta_max + 0.3)
        omega = rng.normal(size=14) * 10.0
        a = rng.uniform(size=(2, 14))
        u = rng.uniform(size=(2, 14))
        for passive in (True, False):
            out, ref = np.empty(14), np.empty(14)
            compiled.torque(theta, omega, a.reshape(-1), passive, out)
            reference.torque(theta, omega, a.reshape(-1), passive, ref)
            expected = joint_torque(params, a[0], a[1], theta, omega)
            closed = paper_model.joint_torque(a[0], a[1], theta, omega)
            if not passive:
                expected = expected - passive_torque(params, theta, omega)
                closed = closed - paper_model.passive(theta, omega)
            np.testing.assert_allclose(expected, closed, rtol=1e-12, atol=1e-10)
            np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(ref, expected, rtol=1e-12, atol=1e-12)
        rate = np.empty(28)
        compiled.rate(u.reshape(-1), a.reshape(-1), rate)
        np.testing.assert_allclose(rate, activation_rate(u, a, params.t_act, params.t_deact).reshape(-1), rtol=1e-12)


# -- energy -----------------------------------------------------------------------------------


def test_energy_closed_forms(model, male):
    """Independent references: the skeleton's segment masses, and motions whose energy is known in
    closed form (Pinocchio computes the energies)."""
    mass = sum(link.mass for link in model.skeleton.links)  # kg, the segments of the anthropometry
    q, _ = _moving_state(3)
    # Pure translation of the pelvis (the first three joints, along ground X, Y, Z): every segment
    # moves at v, so T = m |v|² / 2 whatever the posture.
    qd = np.zeros(20)
    qd[:3] = (0.7, -1.3, 0.4)
    e = energy(model, q[None], qd[None])
    assert e["kinetic"][0] == pytest.approx(0.5 * mass * (0.7**2 + 1.3**2 + 0.4**2), rel=1e-12)
    # Raising the pelvis by h raises every segment by h: V(q + h e_ty) - V(q) = m g h.
    raised = q.copy()
    raised[1] += 0.25
    e2 = energy(model, np.stack([q, raised]), np.zeros((2, 20)))
    assert e2["potential"][1] - e2["potential"][0] == pytest.approx(mass * G * 0.25, rel=1e-12)
    assert np.all(e2["kinetic"] == 0.0) and np.all(e2["elastic"] == 0.0)


def test_elastic_energy_is_the_potential_of_the_passive_torque(model, params):
    """-dV/dθ = τp + c ω (central differences), and V by hand for one joint from data/passive.csv."""
    rng = np.random.default_rng(4)
    theta = rng.uniform(params.theta_min, params.theta_max, size=(20, 14))
    h = 1e-6
    for j in (0, 3, 9):
        step = np.zeros(14)
        step[j] = h
        from lbmsk.dynamics.energy import passive_potential_energy
        slope = (passive_potential_energy(params, theta + step) - passive_potential_energy(params, theta - step)) / (2 * h)
        np.testing.assert_allclose(-slope, passive_torque(params, theta, np.zeros((20, 14)))[:, j], rtol=1e-6, atol=1e-8)
    # knee_angle_r at θ = -0.5 rad: data/passive.csv KFE k1 = k3 = 2 N·m, k2 = k4 = 5 /rad; data/joints.csv
    # theta_max_M Knee "+" 0.035 rad, "-" -2.567 rad: V = (2/5) e^(-5 (-0.5 + 2.567)) + (2/5) e^(5 (-0.5 - 0.035)).
    q = np.zeros(20)
    q[BY_NAME["knee_angle_r"].index] = -0.5
    e = energy(model, q[None], np.zeros((1, 20)), params)
    others = energy(model, np.zeros((1, 20)), np.zeros((1, 20)), params)["elastic"][0]  # the other joints, at 0
    knee_at_zero = 0.4 * math.exp(-5 * 2.567) + 0.4 * math.exp(-5 * 0.035)
    hand = 0.4 * math.exp(-5 * (-0.5 + 2.567)) + 0.4 * math.exp(5 * (-0.5 - 0.035))
    assert e["elastic"][0] - (others - knee_at_zero) == pytest.approx(hand, rel=1e-12)


@pytest.mark.parametrize("integrator", [TIGHT, Integrator(method="rk4", dt=1e-3, output_dt=1e-2)], ids=["DOP853", "rk4"])
def test_energy_is_conserved_without_damping_and_actuation(model, integrator):
    q0, qd0 = _moving_state()
    result = simulate(model, "torque", _zeros, 1.0, q0=q0, qd0=qd0, integrator=integrator)
    e = energy(model, result.q, result.qd)
    drift = np.abs(e["total"] - e["total"][0]).max() / e["kinetic"].max()
    assert result.time[-1] == pytest.approx(1.0)
    assert np.ptp(result.q[:, 6:], axis=0).max() > 0.5  # the body really moves
    assert drift < 1e-6, drift


def test_energy_is_conserved_with_elastic_passive_elements(model, male):
    undamped = mtg_parameters(male, {"damping": 0.0})
    q0, qd0 = _moving_state()
    result = simulate(model, "active", _zeros, 1.0, params=undamped, q0=q0, qd0=qd0, integrator=TIGHT, kernel="numpy")
    e = energy(model, result.q, result.qd, undamped)
    assert np.ptp(e["elastic"]) > 0.3  # J: the passive elements store and return energy
    assert np.abs(e["total"] - e["total"][0]).max() / e["kinetic"].max() < 1e-6


def test_damping_dissipates(model, params):
    q0, qd0 = _moving_state()
    result = simulate(model, "active", _zeros, 0.5, params=params, q0=q0, qd0=qd0,
                        integrator=Integrator(method="DOP853", rtol=1e-10, atol=1e-10, output_dt=1e-2))
    total = energy(model, result.q, result.qd, params)["total"]
    assert np.all(np.diff(total) < 1e-9)


# -- round trip through inverse dynamics ----------------------------------------------------------


def test_round_trip_through_inverse_dynamics(model, tmp_path):
    minv = np.linalg.inv(model.mass_matrix(np.zeros(20)))
    amplitude = np.zeros(20)
    amplitude[6:] = 10.0 / np.diag(minv)[6:]  # about 10 rad/s^2 on every joint
    phase = 0.7 * np.arange(20)

    def torques(t):
        return amplitude * np.sin(2.0 * np.pi * 2.0 * t + phase)

    result = simulate(model, "torque", torques, 0.5,
                        integrator=Integrator(method="DOP853", rtol=1e-11, atol=1e-11, output_dt=1e-3))
    given = np.array([torques(t) for t in result.time])
    np.testing.assert_array_equal(result.generalized_forces, given)
    assert np.ptp(result.q[:, 6:], axis=0).min() > 0.1
    # Exact: RNEA on the recorded accelerations.
    exact = rnea_frames(model, result.q, result.qd, result.qdd)
    assert np.abs(exact - given).max() / np.abs(given).max() < 1e-9
    # Through the file and lbmsk's inverse dynamics (spline derivatives, no filter).
    path = write_simulation(result, tmp_path / "sim.sto")
    recovered = inverse_dynamics(model, read_motion(path, model), lowpass=0).generalized_forces
    error = np.abs(recovered - given).max() / np.abs(given).max()
    assert error < 1e-4, error


def test_prescribed_loads_enter_as_in_inverse_dynamics(model):
    n = 11
    time = np.linspace(0.0, 0.2, n)
    force = np.tile([30.0, 400.0, -20.0], (n, 1))
    point = np.array([0.15, -0.85, 0.1])
    moment = np.cross(point, force) + np.array([0.0, 2.0, 0.0])
    wrench = ExternalWrench("foot_r", force, moment)
    loads = PrescribedLoads(time, [wrench])
    result = simulate(model, "torque", _zeros, 0.2, loads=loads,
                        integrator=Integrator(method="DOP853", rtol=1e-10, atol=1e-10, output_dt=0.02))
    back = rnea_frames(model, result.q, result.qd, result.qdd, [ExternalWrench("foot_r", force, moment)])
    assert np.abs(back).max() < 1e-7 * np.abs(force).max()
    free = simulate(model, "torque", _zeros, 0.2, integrator=Integrator(method="DOP853", output_dt=0.02))
    assert result.qdd[0, 1] > free.qdd[0, 1] + 1.0  # the upward force slows the fall


# -- free fall --------------------------------------------------------------------------------


@pytest.mark.parametrize("level", ["torque", "activation"])
def test_free_fall_accelerates_at_g_and_keeps_the_posture(model, params, level):
    q0 = np.zeros(20)
    q0[:6] = [0.3, 1.0, -0.2, 0.1, -0.05, 0.2]
    q0[BY_NAME["hip_flexion_r"].index] = 0.6
    q0[BY_NAME["knee_angle_r"].index] = -0.9
    q0[BY_NAME["ankle_angle_l"].index] = 0.2
    inputs = _zeros if level == "torque" else (lambda t: np.zeros((2, 14)))
    result = simulate(model, level, inputs, 0.5, params=params, q0=q0, passive=False,
                        integrator=Integrator(method="DOP853", rtol=1e-11, atol=1e-12, output_dt=0.05))
    np.testing.assert_allclose(result.q[:, 3:], np.broadcast_to(q0[3:], result.q[:, 3:].shape), atol=1e-9)
    com = np.array([model.com_position(q) for q in result.q])
    t = result.time - result.time[0]
    expected = com[0] + np.outer(0.5 * t**2, [0.0, -G, 0.0])
    np.testing.assert_allclose(com, expected, atol=1e-9)
    np.testing.assert_allclose(result.qdd[:, :3], np.broadcast_to([0.0, -G, 0.0], (t.size, 3)), atol=1e-8)
    np.testing.assert_allclose(result.qdd[:, 3:], 0.0, atol=1e-8)


# -- activation and excitation levels -----------------------------------------------------------


def _rise_time(a, u, t_act):
    """Eq. 9 from a = 0 at constant u >= a: t(a) = t_act (-1.5 a - (0.5 + 1.5 u) ln(1 - a/u))."""
    return t_act * (-1.5 * a - (0.5 + 1.5 * u) * np.log1p(-a / u))


def test_excitation_step_raises_and_lowers_activations_as_eq9(model, params):
    u_step = np.linspace(0.1, 1.0, 14)
    u = np.stack([u_step, np.zeros(14)])  # "+" MTGs step up from 0, "-" MTGs relax from a0
    a0 = np.stack([np.zeros(14), np.linspace(1.0, 0.2, 14)])
    locked = [name for name in COORDINATE_NAMES if name != "knee_angle_r"]  # the mechanics do not matter here
    result = simulate(model, "excitation", lambda t: u, 0.4, params=params, a0=a0, locked=locked,
                        integrator=Integrator(method="DOP853", rtol=1e-11, atol=1e-12, output_dt=0.01))
    a = result.a
    assert np.all(np.diff(a[0], axis=0) >= -1e-12) and np.all(np.diff(a[1], axis=0) <= 1e-12)
    # Rise: the analytic time to reach each simulated activation equals the simulated time.
    rising = _rise_time(a[0, 1:], u_step, params.t_act)
    np.testing.assert_allclose(rising, np.broadcast_to(result.time[1:, None], rising.shape), atol=1e-7)
    # Fall at u = 0: ln(a / (0.5 + 1.5 a)) decreases at 1 / (2 t_deact).
    g = np.log(a[1] / (0.5 + 1.5 * a[1]))
    np.testing.assert_allclose(g - g[0], np.broadcast_to(-result.time[:, None] / (2.0 * params.t_deact), g.shape), atol=1e-7)
    np.testing.assert_array_equal(result.u, np.broadcast_to(u[:, None, :], result.u.shape))
    assert a[0, -1, -1] == pytest.approx(1.0, abs=0.01)  # after ~9 t_act of u = 1


def _passive_by_hand(sex: str, theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Eq. 5 straight from data/passive.csv and data/joints.csv (theta_max_<sex>_rad), written here
    without lbmsk's equations: k1 exp(-k2 (θ - θmax-)) - k3 exp(k4 (θ - θmax+)) - c ω."""
    import csv

    from lbmsk.model.coordinates import JOINT_DOFS
    from lbmsk.resources import data_dir

    passive = {r["dof"]: r for r in csv.DictReader(open(data_dir() / "passive.csv", encoding="utf-8"))}
    rom = {(r["dof"], r["direction_sign"]): float(r[f"theta_max_{sex}_rad"])
           for r in csv.DictReader(open(data_dir() / "joints.csv", encoding="utf-8")) if r[f"theta_max_{sex}_rad"]}
    out = np.empty(np.broadcast_shapes(theta.shape, omega.shape))
    for j in range(14):
        dof = JOINT_DOFS[j % 7][0]
        k1, k2, k3, k4, c = (float(passive[dof][k]) for k in ("k1_Nm", "k2_per_rad", "k3_Nm", "k4_per_rad", "c_Nms_per_rad"))
        out[..., j] = (k1 * np.exp(-k2 * (theta[..., j] - rom[(dof, "-")])) - k3 * np.exp(k4 * (theta[..., j] - rom[(dof, "+")]))
                       - c * omega[..., j])
    return out


@pytest.mark.parametrize("level", ["activation", "excitation"])
def test_zero_activation_leaves_passive_torques_only(model, params, level):
    q0, qd0 = _moving_state(5)
    knee = BY_NAME["knee_angle_r"].index
    q0[knee], qd0[knee] = -0.5, 1.0
    result = simulate(model, level, lambda t: np.zeros((2, 14)), 0.2, params=params, q0=q0, qd0=qd0,
                      integrator=Integrator(method="DOP853", rtol=1e-9, atol=1e-9, output_dt=0.02))
    assert np.all(result.a == 0.0)
    # One frame by hand: knee_angle_r at θ = -0.5 rad, ω = 1 rad/s, data/passive.csv KFE (k1 = k3 = 2 N·m,
    # k2 = k4 = 5 /rad, c = 0.1 N·m·s/rad), data/joints.csv theta_max_M Knee "-" -2.567, "+" 0.035 rad:
    # 2 e^(-5 (2.067)) - 2 e^(5 (-0.535)) - 0.1 = 6.4953e-5 - 0.137814 - 0.1 = -0.237749 N·m.
    hand = 2 * math.exp(-5 * 2.067) - 2 * math.exp(-5 * 0.535) - 0.1
    assert hand == pytest.approx(-0.237749, abs=1e-6)
    assert result.generalized_forces[0, knee] == pytest.approx(hand, rel=1e-12)
    # Every frame, against Eq. 5 written independently from the data files.
    expected = _passive_by_hand("M", result.q[:, 6:], result.qd[:, 6:])
    np.testing.assert_allclose(result.generalized_forces[:, 6:], expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(result.generalized_forces[:, :6], 0.0)
    assert np.abs(expected).max() > 1.0
    pd = model.pin_model.createData()
    for k in (0, 5, -1):
        np.testing.assert_allclose(result.qdd[k], pin.aba(model.pin_model, pd, result.q[k], result.qd[k],
                                                          result.generalized_forces[k]), rtol=1e-10, atol=1e-8)


def test_activation_level_applies_eq12(model, params):
    rng = np.random.default_rng(7)
    time = np.linspace(0.0, 0.1, 6)
    a = rng.uniform(0.0, 0.3, size=(2, time.size, 14))
    result = simulate(model, "activation", (time, a), 0.1, params=params, locked=PELVIS_NAMES,
                        integrator=Integrator(method="rk4", dt=2e-4, output_dt=0.02))
    np.testing.assert_allclose(result.a, a, atol=1e-12)  # the samples are on the output grid
    expected = joint_torque(params, a[0], a[1], result.q[:, 6:], result.qd[:, 6:])
    np.testing.assert_allclose(result.generalized_forces[:, 6:], expected, rtol=1e-12, atol=1e-10)
    np.testing.assert_array_equal(result.q[:, :6], 0.0)


def test_rk4_and_solve_ivp_agree(model, params):
    u = np.full((2, 14), 0.05)
    runs = [simulate(model, "excitation", lambda t: u, 0.3, params=params, locked=PELVIS_NAMES, integrator=i)
            for i in (Integrator(method="rk4", dt=2.5e-4, output_dt=0.01),
                      Integrator(method="DOP853", rtol=1e-10, atol=1e-10, output_dt=0.01))]
    np.testing.assert_allclose(runs[0].q, runs[1].q, atol=1e-6)
    np.testing.assert_allclose(runs[0].a, runs[1].a, atol=1e-9)


def test_locked_coordinates_are_held_and_the_rest_follows_the_constrained_dynamics(model):
    q0 = np.zeros(20)
    q0[BY_NAME["knee_angle_r"].index] = -0.5
    locked = [name for name in COORDINATE_NAMES if name != "knee_angle_r"]
    result = simulate(model, "torque", _zeros, 0.3, q0=q0, locked=locked,
                        integrator=Integrator(method="DOP853", rtol=1e-10, atol=1e-10, output_dt=0.03))
    j = BY_NAME["knee_angle_r"].index
    others = [i for i in range(20) if i != j]
    np.testing.assert_array_equal(result.q[:, others], np.broadcast_to(q0[others], (result.n_frames, 19)))
    np.testing.assert_array_equal(result.qd[:, others], 0.0)
    pd = model.pin_model.createData()
    for k in range(result.n_frames):  # a pendulum about the knee: M_jj q̈ = -h_j
        h = pin.rnea(model.pin_model, pd, result.q[k], result.qd[k], np.zeros(20))[j]
        assert result.qdd[k, j] == pytest.approx(-h / model.mass_matrix(result.q[k])[j, j], rel=1e-9)
    assert np.ptp(result.q[:, j]) > 0.1  # the leg swings


# -- failures ---------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["rk4", "RK45"])
def test_non_finite_state_stops_with_a_clear_error(model, method):
    def torques(t):
        return np.full(20, np.nan) if t > 0.05 else np.zeros(20)

    with pytest.raises(SimulationError, match=r"non-finite .*at t = 0\.\d+ s"):
        simulate(model, "torque", torques, 0.2, integrator=Integrator(method=method))


def test_bad_arguments_are_one_line_errors(model, params):
    with pytest.raises(LbmskError, match="unknown model level"):
        simulate(model, "muscle", _zeros, 1.0)
    with pytest.raises(LbmskError, match="cover 0 to 0.5 s"):
        simulate(model, "torque", (np.linspace(0, 0.5, 6), np.zeros((6, 14))), 1.0)
    with pytest.raises(LbmskError, match="outside"):
        simulate(model, "excitation", (np.array([0.0, 1.0]), np.full((2, 2, 14), 1.5)), 1.0, params=params)
    with pytest.raises(LbmskError, match="start at rest"):
        simulate(model, "torque", _zeros, 0.1, qd0=np.ones(20), locked=["knee_angle_r"])
    with pytest.raises(LbmskError, match="expected 20"):
        simulate(model, "torque", lambda t: np.zeros(3), 0.1)
    with pytest.raises(LbmskError, match="unknown integration method"):
        Integrator(method="euler")


# -- files ------------------------------------------------------------------------------------


def test_written_motion_reads_back(model, params, tmp_path):
    q0, qd0 = _moving_state(2)
    u = np.full((2, 14), 0.1)
    result = simulate(model, "excitation", lambda t: u, 0.05, params=params, q0=q0, qd0=qd0 * 0.1,
                        integrator=Integrator(method="rk4", dt=1e-3, output_dt=1e-2))
    path = write_simulation(result, tmp_path / "sim.sto")
    close = functools.partial(np.testing.assert_allclose, rtol=1e-14, atol=0)  # 15 digits written
    storage = read_storage(path)
    assert storage.in_degrees is False
    assert list(storage.column_names) == simulation_columns(True)
    close(storage.data[:, :20], result.q)
    close(storage.data[:, 20:40], result.qd)
    close(storage.column("knee_angle_r_neg"), result.a[1, :, JOINT_NAMES.index("knee_angle_r")])
    q, qd, a = initial_state_from_storage(storage, model, time=float(result.time[3]))
    close(q, result.q[3])
    close(qd, result.qd[3])
    close(a, result.a[:, 3])
    # In degrees: lbmsk's motion reader gives back the same radians.
    degrees = read_storage(write_simulation(result, tmp_path / "sim_deg.mot", in_degrees=True))
    assert degrees.in_degrees is True
    np.testing.assert_allclose(motion_from_storage(degrees, model).q, result.q, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(initial_state_from_storage(degrees, model)[1], result.qd[0], rtol=1e-14, atol=1e-15)


def test_inputs_from_storage(tmp_path):
    time = np.array([0.0, 0.5, 1.0])
    table = np.zeros((3, 28))
    table[:, 1] = [0.0, 0.5, 1.0]  # hip_flexion_r_neg
    path = tmp_path / "u.sto"
    write_storage(path, time, mtg_columns() + ["extra"], np.hstack([table, np.ones((3, 1))]))
    signal, notes = inputs_from_storage(read_storage(path), "excitation")
    # a file without the excitation_rows header is read as interpolated, and the notes say so (issue 25)
    assert notes == ["ignored input columns: extra",
                     "excitation rows read as linear_interpolation (no excitation_rows in its header: assumed)"]
    value = signal(0.25)
    assert value[14] == pytest.approx(0.25) and np.count_nonzero(value) == 1  # (2, 14) raveled: row 1 = "-"
    table[2, 5] = 1.2
    write_storage(path, time, mtg_columns(), table)
    with pytest.raises(LbmskError, match=r"column 'hip_rotation_r_neg'.*1\.2 at t = 1 s is outside \[0, 1\]"):
        inputs_from_storage(read_storage(path), "excitation")
    signal, notes = inputs_from_storage(read_storage(path), "excitation", clip=True)
    assert "clipped" in notes[0] and signal(1.0).max() == 1.0
    with pytest.raises(LbmskError, match="missing torque input column"):
        inputs_from_storage(read_storage(path), "torque")


# -- CLI --------------------------------------------------------------------------------------


SUBJECT = ["--sex", "male", "--age", "30", "--height", "1.75", "--mass", "75"]


def test_cli_simulate_then_inverse_dynamics(tmp_path, capsys):
    n = 51
    time = np.linspace(0.0, 0.5, n)
    labels, _ = input_columns("torque")
    torques = np.zeros((n, 14))
    torques[:, [3, 10]] = 2.0 * np.sin(2 * np.pi * time)[:, None]  # N*m on both knees; the rest dangles
    inputs = tmp_path / "tau.sto"
    write_storage(inputs, time, labels, torques)
    out = tmp_path / "sim.sto"
    code = main(["simulate", "--level", "torque", "--inputs", str(inputs), *SUBJECT, "--t-end", "0.5", "--lock", "pelvis",
                 "--method", "rk4", "--dt", "0.001", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    assert "torque level, 501 frames" in capsys.readouterr().out
    storage = read_storage(out)
    np.testing.assert_array_equal(storage.data[:, :6], 0.0)
    id_out = tmp_path / "id.sto"
    assert main(["id", str(out), *SUBJECT, "--lowpass", "0", "-o", str(id_out)]) == 0
    recovered = read_storage(id_out)
    column = list(recovered.column_names).index("knee_angle_r_moment")
    expected = np.interp(recovered.time, time, torques[:, 3])
    assert np.abs(recovered.data[5:-5, column] - expected[5:-5]).max() < 1e-2


def test_cli_bad_input_exits_2_without_output(tmp_path, capsys):
    time = np.array([0.0, 1.0])
    table = np.full((2, 28), 0.2)
    table[1, 0] = 1.5
    bad = tmp_path / "bad.csv"
    write_storage(bad, time, mtg_columns(), table)
    out = tmp_path / "sim.sto"
    assert main(["simulate", "--level", "excitation", "--inputs", str(bad), *SUBJECT, "--t-end", "1", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lbmsk: error: ") and err.count("\n") == 1 and "hip_flexion_r_pos" in err
    assert not out.exists() and sorted(tmp_path.iterdir()) == [bad, bad.with_suffix(".json")]  # the CSV, its sidecar
    inputs = tmp_path / "u.csv"
    write_storage(inputs, time, mtg_columns(), np.clip(table, 0.0, 1.0))
    assert main(["simulate", "--level", "excitation", "--inputs", str(inputs), *SUBJECT, "--t-end", "1", "--lock", "knee",
                 "-o", str(out)]) == 2
    assert "unknown coordinate 'knee'" in capsys.readouterr().err
    assert main(["simulate", "--level", "excitation", "--inputs", str(inputs), *SUBJECT, "--t-end", "5", "-o", str(out)]) == 2
    assert "cover 0 to 1 s" in capsys.readouterr().err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "bad.json", "u.csv", "u.json"]


def test_cli_excitation_with_clip_and_initial_state(tmp_path, capsys):
    time = np.array([0.0, 0.1])
    table = np.full((2, 28), 0.05)
    table[1, 0] = 1.5
    inputs = tmp_path / "u.sto"
    write_storage(inputs, time, mtg_columns(), table)
    first = tmp_path / "a.sto"
    args = ["simulate", "--level", "excitation", "--inputs", str(inputs), *SUBJECT, "--lock", "pelvis", "--clip"]
    assert main([*args, "--t-end", "0.05", "-o", str(first)]) == 0
    second = tmp_path / "b.sto"
    assert main([*args, "--t-start", "0.05", "--t-end", "0.1", "--initial", str(first), "--initial-time", "0.05",
                 "-o", str(second)]) == 0
    a, b = read_storage(first), read_storage(second)
    np.testing.assert_array_equal(b.data[0], a.data[-1])  # the second run starts where the first ended
    assert "clipped" in capsys.readouterr().out


def test_numpy_and_compiled_paths_give_the_same_motion(model, params):
    if not numba_available():
        pytest.skip("numba not installed")
    u = np.full((2, 14), 0.1)
    runs = [simulate(model, "excitation", lambda t: u, 0.1, params=params, kernel=k,
                       integrator=Integrator(method="rk4", dt=1e-3)) for k in ("numba", "numpy")]
    np.testing.assert_allclose(runs[0].q, runs[1].q, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(runs[0].a, runs[1].a, rtol=1e-10, atol=1e-12)
    assert math.isfinite(runs[0].real_time_factor)
