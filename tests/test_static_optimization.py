"""Static optimisation: solvers against the closed form, reconstruction, excitations, rate limits."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lbmsk import Subject
from lbmsk.cli.main import main
from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.model.multibody import build_model
from lbmsk.io.storage import read_storage
from lbmsk.muscle.activation import activation_rate, excitation_from_activation
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import capacities
from lbmsk.optimisation import Problem, RateLimits, solve
from lbmsk.optimisation.static import activation_rates, mtg_columns, static_optimization

from conftest import REPO, shared_data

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
    return inverse_dynamics(model, EXAMPLE / "squat.mot", EXAMPLE / "squat_loads.xml", lowpass=6.0)


def test_pipeline_reconstructs_id_torques(params):
    subject = Subject.from_toml(EXAMPLE / "subject.toml")
    model = build_model(subject)
    identified = _example_id(model)
    so_params = mtg_parameters(subject)
    result = static_optimization(so_params, identified.time, identified.q, identified.qd, identified.generalized_forces)
    rebuilt = result.mtg_torques.sum(axis=0) + result.passive_torques + result.reserves
    np.testing.assert_allclose(rebuilt, identified.generalized_forces[:, 6:], atol=1e-6)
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
    assert names == ["activations.csv", "excitations.csv", "mtg_torques.csv", "passive_torques.csv", "reserves.csv",
                     "residuals.csv", "summary.json"]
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


@pytest.mark.parametrize("flags, needle", [(["--rate-limits"], "qp-batched"), (["--cocontraction", "-1"], "--solver qp")])
def test_cli_so_bad_option_combinations(tmp_path, capsys, flags, needle):
    out = tmp_path / "so"
    code = main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), *flags, "-o", str(out)])
    assert code == 2 and needle in capsys.readouterr().err and not out.exists()


def test_real_gait2392_static_optimization(tmp_path):
    folder = shared_data("opensim_gait2392_so")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 25, 1.75, 72.6)
    model = build_model(subject)
    identified = inverse_dynamics(model, folder / "subject01_walk1_Kinematics.sto", folder / "foot_floor_loads.xml",
                                  lowpass=6.0, profile="opensim",
                                  source_model=folder / "subject01_simbody_adjusted_StaticOp.osim")
    params = mtg_parameters(subject)
    args = (params, identified.time, identified.q, identified.qd, identified.generalized_forces)
    exact = static_optimization(*args)
    for solver in ("qp", "qp-batched"):
        other = static_optimization(*args, solver=solver)
        np.testing.assert_allclose(other.activations, exact.activations, atol=1e-6)
        np.testing.assert_allclose(other.reserves, exact.reserves, atol=1e-6)
    rebuilt = exact.mtg_torques.sum(axis=0) + exact.passive_torques + exact.reserves
    np.testing.assert_allclose(rebuilt, identified.generalized_forces[:, 6:], atol=1e-6)
    summary = exact.summary()
    print("max reserves (N*m):", {k: round(v, 2) for k, v in summary["max_reserve_Nm"].items()})
    print("max |pelvis residual|:", {k: round(v, 1) for k, v in summary["max_abs_residual"].items()})
    assert exact.n_frames == 1500


def test_cli_so_from_opensim_id_result(tmp_path):
    folder = shared_data("opensim_gait2354_walk1")
    out = tmp_path / "so"
    code = main(["so", str(folder / "subject01_walk1_ik.mot"), "--torques", str(folder / "opensim_id_output.sto"),
                 "--profile", "opensim", "--source-model", str(folder / "subject01_simbody.osim"),
                 "--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6", "--format", "csv", "-o", str(out)])
    assert code == 0
    reserves = read_storage(out / "reserves.csv")
    assert reserves.time.size == 73 and np.all(np.isfinite(reserves.data))
    assert np.all(reserves.column("ankle_adduction_r_reserve") == 0.0)  # no counterpart in OpenSim: torque 0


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


@pytest.mark.parametrize("flags, needle", [(["--reserve-weight", "10"], "--rate-limits"),
                                          (["--torques", "x.sto"], "--torques")])
def test_cli_so_rejects_ignored_options(tmp_path, capsys, flags, needle):
    code = main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), *flags, "-o", str(tmp_path / "so")])
    assert code == 2 and needle in capsys.readouterr().err
