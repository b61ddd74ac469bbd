"""Static optimisation: solvers against the closed form, reconstruction, excitations, rate limits."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from conftest import REPO
from scipy.integrate import solve_ivp

from lbmsk import Subject
from lbmsk.cli.main import main
from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.io.storage_reader import read_storage
from lbmsk.model.coordinates import JOINT_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.muscle.activation import activation_rate, excitation_from_activation
from lbmsk.muscle.labels import mtg_columns
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import capacities, passive_torque
from lbmsk.optimisation import Problem, RateLimits, solve
from lbmsk.optimisation.static import activation_rates, static_optimization

EXAMPLE = REPO / "data" / "examples"


@pytest.fixture(scope="module")
def params(male):
    return mtg_parameters(male)


def _random_problem(params, n=400, seed=0, scale=1.0, **options):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(params.theta_min, params.theta_max, (n, 14))
    omega = rng.uniform(-3, 3, (n, 14))
    capacity = capacities(params, theta, omega)
    fraction = rng.uniform(-1, 1, (n, 14))
    target = scale * np.where(fraction > 0, fraction * capacity[0], -fraction * capacity[1])
    return Problem(capacity, target, **options)


@pytest.mark.parametrize("solver", ["qp", "qp-batched"])
@pytest.mark.parametrize("scale", [1.0, 1.6])  # within capacity, and partly beyond it
def test_qp_solvers_equal_exact_on_random_torques(params, solver, scale):
    problem = _random_problem(params, scale=scale)
    exact = solve(problem, "exact")
    qp = solve(problem, solver)
    np.testing.assert_allclose(qp.activations, exact.activations, atol=1e-6)
    np.testing.assert_allclose(qp.reserves, exact.reserves, atol=1e-6)


def test_qp_solvers_survive_tiny_and_zero_capacities(params):
    problem = _random_problem(params, n=60, seed=3)
    capacity = problem.capacity.copy()
    capacity[0, :10, 5] = 0.01  # an MTG almost out of its range
    capacity[:, 10:20, 2] = 0.0  # both MTGs of a DoF without capacity
    hard = Problem(capacity, np.clip(problem.target, capacity[1], capacity[0]) * 0.95)
    exact = solve(hard, "exact")
    for solver in ("qp", "qp-batched"):
        np.testing.assert_allclose(solve(hard, solver).activations, exact.activations, atol=1e-6)


def test_closed_form_properties(params):
    problem = _random_problem(params, scale=1.6, seed=1)
    solution = solve(problem, "exact")
    a, r, capacity, target = solution.activations, solution.reserves, problem.capacity, problem.target
    assert np.all((a >= 0) & (a <= 1))
    np.testing.assert_allclose((a * capacity).sum(axis=0) + r, target, atol=1e-9)
    assert np.all(a[0] * a[1] == 0)  # no co-contraction with the plain cost
    within = (target <= capacity[0]) & (target >= capacity[1])
    assert within.any() and (~within).any()
    assert np.all(r[within] == 0)
    beyond_pos = target > capacity[0]
    np.testing.assert_array_equal(a[0][beyond_pos], 1.0)
    np.testing.assert_allclose(r[beyond_pos], (target - capacity[0])[beyond_pos], atol=1e-12)
    beyond_neg = target < capacity[1]
    np.testing.assert_array_equal(a[1][beyond_neg], 1.0)
    np.testing.assert_allclose(r[beyond_neg], (target - capacity[1])[beyond_neg], atol=1e-12)


def test_cocontraction_reward_agrees_between_qp_solvers(params):
    problem = _random_problem(params, n=100, seed=2, scale=0.5, cocontraction=-1.0)
    frames = solve(problem, "qp")
    batched = solve(problem, "qp-batched")
    np.testing.assert_allclose(frames.activations, batched.activations, atol=1e-6)
    assert (frames.activations[0] * frames.activations[1]).max() > 0.01  # it does co-contract
    np.testing.assert_allclose((frames.activations * problem.capacity).sum(axis=0) + frames.reserves, problem.target, atol=1e-9)
    with pytest.raises(Exception, match="separable"):
        solve(problem, "exact")


def test_weights_shift_load_between_mtgs(params):
    base = _random_problem(params, n=50, seed=4, scale=0.5)
    heavy = Problem(base.capacity, base.target, weights=np.array([[4.0] * 14, [1.0] * 14]), cocontraction=-0.5)
    light = Problem(base.capacity, base.target, weights=1.0, cocontraction=-0.5)
    a_heavy, a_light = solve(heavy, "qp").activations, solve(light, "qp").activations
    assert a_heavy[0].sum() < a_light[0].sum()  # the + MTGs cost more, so they do less


def test_rate_limits_respected_and_binding(params):
    n = 180
    time = np.linspace(0, 0.9, n)
    rng = np.random.default_rng(5)
    theta = np.tile(rng.uniform(params.theta_min * 0.5, params.theta_max * 0.5), (n, 1))
    omega = np.zeros((n, 14))
    capacity = capacities(params, theta, omega)
    # torque steps: a sudden demand that Eq. 9 cannot follow
    target = np.where((time > 0.2) & (time < 0.7), 0.8, 0.05)[:, None] * capacity[0]
    limits = RateLimits(np.diff(time), params.t_act, params.t_deact)
    free = solve(Problem(capacity, target), "exact").activations
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        limited = solve(Problem(capacity, target, rate_limits=limits), "qp-batched")
    a = limited.activations
    tol = 1e-5
    for previous, following, dt in zip(a[:, :-1].transpose(1, 0, 2), a[:, 1:].transpose(1, 0, 2), np.diff(time)):
        assert np.all(following <= limits.rise_bound(previous, dt) + tol)
        assert np.all(following >= limits.fall_bound(previous, dt) - tol)
    steps = np.diff(time)[None, :, None]
    assert np.any(free[:, 1:] > limits.rise_bound(free[:, :-1], steps) + 1e-3)  # the limits bind
    assert np.abs(limited.reserves).max() > 1.0  # reserves cover what the MTGs cannot reach in time
    # ... but only after the step: activations catch up and hold the plateau (0.8 of capacity)
    plateau = (time > 0.4) & (time < 0.55)
    np.testing.assert_allclose(a[0, plateau], 0.8, atol=0.03)
    assert np.abs(limited.reserves[plateau]).max() < 0.05 * np.abs(target[plateau]).max()
    np.testing.assert_allclose((a * capacity).sum(axis=0) + limited.reserves, target, atol=1e-9)
    assert limited.status == "solved"


def test_excitations_reproduce_activations(params):
    time = np.linspace(0, 1.0, 1001)
    a = np.empty((2, time.size, 14))
    a[0] = 0.3 + 0.2 * np.sin(2 * np.pi * 2.0 * time)[:, None] * np.linspace(0.2, 1, 14)
    a[1] = 0.1 + 0.05 * np.cos(2 * np.pi * 1.0 * time)[:, None]
    smoothed, rates = activation_rates(time, a)
    np.testing.assert_array_equal(smoothed, a)
    u = excitation_from_activation(a, rates, params.t_act, params.t_deact)

    def excitation_at(t):  # linear between the frames
        k = min(max(np.searchsorted(time, t) - 1, 0), time.size - 2)
        w = (t - time[k]) / (time[k + 1] - time[k])
        return (1 - w) * u[:, k].ravel() + w * u[:, k + 1].ravel()

    def rhs(t, y):
        return activation_rate(excitation_at(t), y, params.t_act, params.t_deact)

    sol = solve_ivp(rhs, (0, 1.0), a[:, 0].ravel(), t_eval=time, rtol=1e-9, atol=1e-11, max_step=1e-3)
    reproduced = sol.y.reshape(2, 14, -1).transpose(0, 2, 1)
    assert np.abs(reproduced - a).max() < 1e-3


def _example_id(model):
    return inverse_dynamics(model, read_motion(EXAMPLE / "squat.mot", model), read_external_loads(EXAMPLE / "squat_loads.xml"),
                            lowpass=6.0)


# -- one frame computed by hand ------------------------------------------------------------------
# The `male` fixture: 25 yr, 1.80 m, 80 kg, right dominant, w = 0, no skin temperature. Numbers
# copied from the data files (row named), Eqs. 5-8 and 12 evaluated here in plain arithmetic.
_AGE, _HEIGHT, _MASS = 25.0, 1.80, 80.0
_SIDE = 1.0 - 0.09 / 2 + 0.09 * 1.0  # Eq. 6 side factor, mu = 0.09 (paper §3.1, Eq. 6 text), d = 1 (decision 9)
_GAMMA, _S, _R = 3.0, 2.0, 1.5  # Eq. 8 defaults (decision 8; constants.csv tv_shape_Gamma, tv_eccentric_*)


def _tau0(b1, b2, b3, b4, b5):  # Eq. 6 linear part for the male subject (s = 1), times the side factor
    return (b1 + b2 * 1.0 + b3 * _AGE + b4 * _HEIGHT + b5 * _MASS) * _SIDE


def _tau_omega(v, omega_max):  # Eq. 8 (intended form) in the MTG's own shortening velocity v
    if v >= 0:
        return max(0.0, (omega_max - v) / (omega_max + _GAMMA * v))
    return ((1 - _R) * omega_max + _S * v * _R * (_GAMMA + 1)) / ((1 - _R) * omega_max + _S * v * (_GAMMA + 1))


def _passive(theta, omega, k1, k2, k3, k4, c, theta_minus, theta_plus):  # Eq. 5
    return k1 * math.exp(-k2 * (theta - theta_minus)) - k3 * math.exp(k4 * (theta - theta_plus)) - c * omega


def _hand_frame():
    """(theta, omega, tau_ID) at three DoFs of the right limb and the expected (C+, C-, tau_p)."""
    frame = {}
    # knee_angle_r, theta -0.8 rad (flexed), omega +1.2 rad/s: the "+" (extensor) MTG shortens.
    # strength.csv KFE+: b1..b5 = -12.13, 37.84, -1.22, 90, 1.025; KFE-: -90.83, 39.09, -1.22, 90, 1.025
    # joints.csv KFE+: p = 0.3385, -1.066, -0.4294, |w_max| 28.40, theta_max_M 0.035
    # joints.csv KFE-: p = 0.5369, -0.8421, -0.3828, |w_max| 18.60, theta_max_M -2.567
    # passive.csv KFE: k1..k4 = 2, 5, 2, 5, c = 0.1
    th, w = -0.8, 1.2
    c_pos = _tau0(-12.13, 37.84, -1.22, 90, 1.025) * (0.3385 - 1.066 * th - 0.4294 * th**2) * _tau_omega(+w, 28.40)
    c_neg = -_tau0(-90.83, 39.09, -1.22, 90, 1.025) * (0.5369 - 0.8421 * th - 0.3828 * th**2) * _tau_omega(-w, 18.60)
    frame["knee_angle_r"] = (th, w, 100.0, c_pos, c_neg, _passive(th, w, 2, 5, 2, 5, 0.1, -2.567, 0.035))
    # ankle_angle_r, theta 0.1 rad, omega -0.5 rad/s (the plantar flexor, "-", shortens); tau_ID
    # -150 N*m lies beyond its capacity (about -106 N*m), so a reserve carries the rest.
    # strength.csv ADPF+: -24.57, -0.21, -0.04, 14, 0.515; ADPF-: 51.03, 17.99, -0.04, 14, 0.515
    # joints.csv ADPF+: p = 0.9403, -0.535, -1.1989, 12.70, theta_max_M 0.389
    # joints.csv ADPF-: p = 0.955, -0.5544, -1.7042, 12.60, theta_max_M -0.874; passive.csv ADPF: 2, 5, 2, 5, 0.1
    th, w = 0.1, -0.5
    c_pos = _tau0(-24.57, -0.21, -0.04, 14, 0.515) * (0.9403 - 0.535 * th - 1.1989 * th**2) * _tau_omega(+w, 12.70)
    c_neg = -_tau0(51.03, 17.99, -0.04, 14, 0.515) * (0.955 - 0.5544 * th - 1.7042 * th**2) * _tau_omega(-w, 12.60)
    frame["ankle_angle_r"] = (th, w, -150.0, c_pos, c_neg, _passive(th, w, 2, 5, 2, 5, 0.1, -0.874, 0.389))
    # hip_flexion_r, theta 0.3 rad, omega 0: the extensor ("-") MTG holds -50 N*m isometrically.
    # strength.csv HFE+: -121.16, 0.68, -0.32, 125, 0.62; HFE-: -41.80, -44.08, -0.32, 125, 0.62
    # joints.csv HFE+: p = 1, -0.0044, -0.1492, theta_max_M 2.120; HFE-: p = 0.4187, 0.7945, -0.2715,
    # theta_max_M -0.312; passive.csv HFE: 2, 5, 2, 5, 0.1
    th, w = 0.3, 0.0
    c_pos = _tau0(-121.16, 0.68, -0.32, 125, 0.62) * (1 - 0.0044 * th - 0.1492 * th**2)
    c_neg = -_tau0(-41.80, -44.08, -0.32, 125, 0.62) * (0.4187 + 0.7945 * th - 0.2715 * th**2)
    frame["hip_flexion_r"] = (th, w, -50.0, c_pos, c_neg, _passive(th, w, 2, 5, 2, 5, 0.1, -0.312, 2.120))
    return frame


def test_one_frame_by_hand(male, params):
    """Capacities, passive torques, activations and reserves of one frame against Eqs. 5-8 and 12
    evaluated by hand (fails if the passive torque or the capacities are off by any factor)."""
    frame = _hand_frame()
    q, qd, forces = np.zeros((1, 20)), np.zeros((1, 20)), np.zeros((1, 20))
    forces[0, :6] = [1.0, -2.0, 3.0, -4.0, 5.0, -6.0]  # pelvis: passed through as residuals
    for name, (th, w, tau, *_) in frame.items():
        j = 6 + JOINT_NAMES.index(name)
        q[0, j], qd[0, j], forces[0, j] = th, w, tau
    result = static_optimization(params, np.array([0.0]), q, qd, forces)
    for name, (th, w, tau, c_pos, c_neg, passive) in frame.items():
        j = JOINT_NAMES.index(name)
        assert result.passive_torques[0, j] == pytest.approx(passive, rel=1e-12, abs=1e-12), name
        capacity = result.solution.problem.capacity[:, 0, j]
        np.testing.assert_allclose(capacity, [c_pos, c_neg], rtol=1e-12, err_msg=name)
        demand = tau - passive  # Eq. 12: what the MTGs and the reserve must produce
        reserve = demand - min(max(demand, c_neg), c_pos)  # the torque beyond capacity (lexicographic reserve)
        a_pos = (demand - reserve) / c_pos if demand > 0 else 0.0  # the MTG on the demand's side carries it alone
        a_neg = (demand - reserve) / c_neg if demand < 0 else 0.0
        np.testing.assert_allclose(result.activations[:, 0, j], [a_pos, a_neg], rtol=1e-12, atol=1e-15, err_msg=name)
        assert result.reserves[0, j] == pytest.approx(reserve, rel=1e-12, abs=1e-12), name
        rebuilt = result.mtg_torques[:, 0, j].sum() + result.passive_torques[0, j] + result.reserves[0, j]
        assert rebuilt == pytest.approx(tau, rel=1e-12), name
    # the three frames cover the three cases: within capacity (+ and -), and beyond it (reserve)
    knee, ankle, hip = (frame[n] for n in ("knee_angle_r", "ankle_angle_r", "hip_flexion_r"))
    assert 0.3 < (knee[2] - knee[5]) / knee[3] < 0.8
    assert ankle[2] - ankle[5] < ankle[4] - 20.0
    assert 0.3 < (hip[2] - hip[5]) / hip[4] < 0.8
    np.testing.assert_array_equal(result.residuals, forces[:, :6])


def test_pipeline_solvers_agree_and_residuals_pass_through(params):
    subject = Subject.from_toml(EXAMPLE / "subject.toml")
    model = build_model(subject)
    identified = _example_id(model)
    so_params = mtg_parameters(subject)
    result = static_optimization(so_params, identified.time, identified.q, identified.qd, identified.generalized_forces)
    # the passive torques are Eq. 5 at the trial's own angles and velocities
    theta, omega = identified.q[:, 6:], identified.qd[:, 6:]
    np.testing.assert_allclose(result.passive_torques, passive_torque(so_params, theta, omega), rtol=1e-12)
    np.testing.assert_array_equal(result.residuals, identified.generalized_forces[:, :6])
    assert np.all((result.activations >= 0) & (result.activations <= 1))
    for solver in ("qp", "qp-batched"):
        other = static_optimization(so_params, identified.time, identified.q, identified.qd,
                                    identified.generalized_forces, solver=solver)
        np.testing.assert_allclose(other.activations, result.activations, atol=1e-6)


def test_cli_so_writes_all_outputs(tmp_path, capsys):
    out = tmp_path / "so"
    assert main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), "--format", "csv", "-o", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    tables = ["activations", "constraint_torques", "excitations", "mtg_torques", "passive_torques", "reserves", "residuals"]
    # each CSV with its JSON sidecar (the metadata pandas cannot read from a comment line)
    assert names == sorted([f"{t}.csv" for t in tables] + [f"{t}.json" for t in tables] + ["summary.json"])
    activations = read_storage(out / "activations.csv")
    assert list(activations.column_names) == mtg_columns()
    assert activations.column_names[:2] == ("hip_flexion_r_pos", "hip_flexion_r_neg")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"] == "exact" and summary["frames"] == 201
    assert set(summary["max_reserve_Nm"]) >= {"knee_angle_r", "ankle_adduction_l"}
    assert "motion_sha256" in summary["inputs"]

    # from a stored ID result: same activations
    id_file = tmp_path / "id.sto"
    assert main(["id", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), "-o", str(id_file)]) == 0
    out2 = tmp_path / "so2"
    assert main(["so", str(EXAMPLE / "squat.mot"), "--torques", str(id_file), "--subject", str(EXAMPLE / "subject.toml"),
                 "--format", "csv", "-o", str(out2)]) == 0
    np.testing.assert_allclose(read_storage(out2 / "activations.csv").data, activations.data, atol=1e-9)


@pytest.mark.parametrize("flags, needle", [(["--cocontraction", "-1"], "--solver qp")])
def test_cli_so_bad_option_combinations(tmp_path, capsys, flags, needle):
    out = tmp_path / "so"
    code = main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), *flags, "-o", str(out)])
    assert code == 2 and needle in capsys.readouterr().err and not out.exists()


def test_cli_so_torques_window_equals_id_window(tmp_path):
    flags = ["--subject", str(EXAMPLE / "subject.toml"), "--time-range", "0.5", "1.5", "--format", "csv"]
    id_file = tmp_path / "id.sto"
    assert main(["id", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), "-o", str(id_file)]) == 0
    assert main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"), *flags, "-o", str(tmp_path / "a")]) == 0
    assert main(["so", str(EXAMPLE / "squat.mot"), "--torques", str(id_file), *flags, "-o", str(tmp_path / "b")]) == 0
    a, b = (read_storage(tmp_path / d / "activations.csv") for d in ("a", "b"))
    np.testing.assert_allclose(a.time, b.time)
    np.testing.assert_allclose(a.data, b.data, atol=1e-9)


def test_cli_so_failure_leaves_no_partial_outputs(tmp_path, capsys):
    out = tmp_path / "so"
    (out / "passive_torques.sto").mkdir(parents=True)  # cannot be replaced by a file
    code = main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), "-o", str(out)])
    assert code == 2 and "error" in capsys.readouterr().err
    leftovers = sorted(p.name for p in out.iterdir())
    assert leftovers in (["passive_torques.sto"], ["activations.sto", "excitations.sto", "mtg_torques.sto", "passive_torques.sto"])
    assert not list(tmp_path.glob(".so.*"))  # the staging folder is gone


@pytest.mark.parametrize("flags, needle", [(["--reserve-weight", "10"], "--solver dynamic"),
                                          (["--torques", "x.sto"], "--torques")])
def test_cli_so_rejects_ignored_options(tmp_path, capsys, flags, needle):
    code = main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), *flags, "-o", str(tmp_path / "so")])
    assert code == 2 and needle in capsys.readouterr().err
