"""NMPC (lbmsk.control.nmpc, plant, lbmsk nmpc): a reference the model can follow -- lbmsk's own
forward simulation of known excitations, pelvis and the untracked joints held -- is tracked in
closed loop; a weaker plant is still tracked where replaying the nominal excitations is not."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from lbmsk.cli.main import main  # noqa: E402
from lbmsk.control.nmpc import NMPCProblem, Reference, solve_nmpc  # noqa: E402
from lbmsk.control.plant import Plant, Push, _PushTorque, scaled_strength  # noqa: E402
from lbmsk.io.storage_writer import write_storage  # noqa: E402
from lbmsk.model.coordinates import COORDINATE_NAMES, JOINT_NAMES, PELVIS_NAMES  # noqa: E402
from lbmsk.model.multibody import build_model  # noqa: E402
from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402

FREE = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
HELD = list(PELVIS_NAMES) + [c for c in JOINT_NAMES if c not in FREE]
DURATION, PERIOD = 0.4, 0.01
SUBJECT_FLAGS = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "80"]


def nominal_excitations(t: float) -> np.ndarray:
    """Known excitations (2, 14): a hip flexion, knee flexion and ankle movement over 0.4 s."""
    u = np.full((2, 14), 0.02)
    hip, knee, ankle = (JOINT_NAMES.index(c) for c in FREE)
    phase = 2.0 * math.pi * t / DURATION
    u[0, hip] = 0.15 + 0.1 * math.sin(phase)
    u[1, knee] = 0.10 + 0.08 * math.sin(phase + 1.0)
    u[0, ankle] = 0.05 + 0.03 * math.sin(phase)
    return u


def open_loop(model, params, strength: float) -> tuple[np.ndarray, np.ndarray]:
    """The plant driven by the nominal excitations, sampled every period: (time, q (n, 20))."""
    plant = Plant(model, params, np.zeros(20), strength=strength, locked=HELD)
    times, q = [plant.time], [plant.state[0]]
    for k in range(int(round(DURATION / PERIOD))):
        plant.step(nominal_excitations(k * PERIOD), PERIOD)
        times.append(plant.time)
        q.append(plant.state[0])
    return np.array(times), np.array(q)


@pytest.fixture(scope="module")
def setup(male):
    model = build_model(male)
    params = mtg_parameters(male)
    t, q = open_loop(model, params, 1.0)
    return model, params, Reference(t, q)


def rms_deg(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    err = np.degrees(a - b)
    return {c: float(np.sqrt(np.mean(err[:, COORDINATE_NAMES.index(c)] ** 2))) for c in FREE}


def test_reference_moves(setup):
    _, _, ref = setup
    ranges = np.degrees(np.ptp(ref.q[:, [COORDINATE_NAMES.index(c) for c in FREE]], axis=0))
    assert (ranges > 5.0).all(), ranges  # a motion worth tracking, not a posture
    held = [COORDINATE_NAMES.index(c) for c in HELD]
    assert np.abs(ref.q[:, held]).max() == 0.0


def test_closed_loop_tracks(setup):
    model, params, ref = setup
    result = solve_nmpc(NMPCProblem(model, params, ref, horizon=0.15, period=PERIOD, nodes=15, coordinates=FREE))
    rms = result.rms_error_deg()
    print("closed loop RMS (deg):", rms, "median solve", np.median(result.solve_s))
    assert all(v < 1.0 for v in rms.values()), rms
    assert result.failures == 0 and result.u.shape == (40, 2, 14)
    assert np.all((result.u >= 0.0) & (result.u <= 1.0))
    untracked = [JOINT_NAMES.index(c) for c in JOINT_NAMES if c not in FREE]
    assert np.abs(result.u[:, :, untracked]).max() == 0.0  # held joints get no excitation


def test_weaker_plant_is_tracked_in_closed_loop_not_open_loop(setup):
    model, params, ref = setup
    result = solve_nmpc(NMPCProblem(model, params, ref, horizon=0.15, period=PERIOD, nodes=15, coordinates=FREE,
                                    plant_strength=0.8))
    closed = result.rms_error_deg()
    _, q_open = open_loop(model, params, 0.8)
    opened = rms_deg(q_open, ref.q)
    print("plant strength 0.8: closed-loop RMS (deg)", closed, "open-loop replay RMS (deg)", opened)
    assert all(v < 1.0 for v in closed.values()), closed
    assert max(opened.values()) > 2.0
    assert max(opened.values()) > 5.0 * max(closed.values())


def test_push_generalized_forces_do_the_work_of_the_force(setup):
    model, _, _ = setup
    import pinocchio as pin

    push = Push("leg_r", (10.0, -20.0, 30.0), 0.0, 1.0)
    torque = _PushTorque(model, push)
    rng = np.random.default_rng(3)
    q, qd = rng.normal(0.0, 0.3, 20), rng.normal(0.0, 1.0, 20)
    pm, pd = model.pin_model, model.pin_model.createData()
    joint = model.body_joint["leg_r"]
    lever = np.array(pm.inertias[joint].lever)

    def com(qq):
        pin.forwardKinematics(pm, pd, qq)
        return pd.oMi[joint].act(lever)

    eps = 1e-6
    v_com = (com(q + eps * qd) - com(q - eps * qd)) / (2 * eps)
    power = float(torque(0.5, q, qd) @ qd)  # generalized forces times speeds
    assert power == pytest.approx(float(np.dot(push.force, v_com)), rel=1e-6, abs=1e-9)
    assert not torque(1.5, q, qd).any()  # after the push ends


def test_push_perturbs_the_loop_and_it_recovers(setup):
    model, params, ref = setup
    push = Push("leg_r", (0.0, 0.0, 0.0), 0.1, 0.15, moment=(0.0, 0.0, 15.0))
    base = dict(horizon=0.15, period=PERIOD, nodes=15, coordinates=FREE, duration=0.3)
    quiet = solve_nmpc(NMPCProblem(model, params, ref, **base))
    pushed = solve_nmpc(NMPCProblem(model, params, ref, push=push, **base))
    knee = COORDINATE_NAMES.index("knee_angle_r")
    gap = np.degrees(np.abs(pushed.q[:, knee] - quiet.q[:, knee]))
    during = gap[(pushed.time > 0.1) & (pushed.time <= 0.16)].max()
    late = gap[pushed.time >= 0.28].max()
    print(f"push: knee deviation {during:.2f} deg during, {late:.3f} deg at the end")
    assert during > 0.3
    assert late < 0.5 * during


def test_noise_is_seeded(setup):
    model, params, _ = setup
    a = Plant(model, params, np.zeros(20), noise_sd=(0.01, 0.1), seed=7, locked=HELD).measure()
    b = Plant(model, params, np.zeros(20), noise_sd=(0.01, 0.1), seed=7, locked=HELD).measure()
    c = Plant(model, params, np.zeros(20), noise_sd=(0.01, 0.1), seed=8, locked=HELD).measure()
    assert np.array_equal(a.q, b.q) and not np.array_equal(a.q, c.q)
    free = [COORDINATE_NAMES.index(c) for c in JOINT_NAMES if c not in HELD]
    assert np.abs(a.q[free]).max() > 0.0
    assert np.abs(a.q[[COORDINATE_NAMES.index(c) for c in PELVIS_NAMES]]).max() == 0.0  # held: no sensor


def test_strength_scales_peak_torques(setup):
    _, params, _ = setup
    weak = scaled_strength(params, 0.8)
    assert np.allclose(weak.tau0, 0.8 * np.asarray(params.tau0))
    assert np.allclose(weak.coefficients.per_mtg[0], 0.8 * params.coefficients.per_mtg[0])
    assert np.array_equal(weak.coefficients.per_mtg[1:], params.coefficients.per_mtg[1:])


def test_problem_checks(setup):
    from lbmsk.errors import InputError

    model, params, ref = setup
    with pytest.raises(InputError, match="shorter than the control period"):
        NMPCProblem(model, params, ref, horizon=0.005, period=0.01).check()
    with pytest.raises(InputError, match="unknown joint coordinate"):
        NMPCProblem(model, params, ref, coordinates=("knee",)).check()


# -- the command line ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def reference_file(setup, tmp_path_factory):
    _, _, ref = setup
    path = tmp_path_factory.mktemp("nmpc") / "swing.mot"
    idx = [COORDINATE_NAMES.index(c) for c in FREE]
    write_storage(path, ref.time, list(FREE), np.degrees(ref.q[:, idx]), in_degrees=True)
    return path


def test_cli_writes_the_outputs(reference_file, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["nmpc", str(reference_file), *SUBJECT_FLAGS, "--horizon", "0.1", "--period", "0.01",
                 "--duration", "0.1", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    names = sorted(p.name for p in out.iterdir())
    # steps.csv carries its metadata in the sidecar steps.json
    assert names == sorted(["trajectory.sto", "controls.sto", "reference.sto", "steps.csv", "steps.json", "summary.json"])
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["rms_error_deg"]) == set(FREE) and summary["steps"] == 10
    assert max(summary["rms_error_deg"].values()) < 1.0
    assert summary["real_time_factor"]["median"] > 0.0
    from lbmsk.io.storage_reader import read_storage

    steps = read_storage(out / "steps.csv")
    assert steps.time.size == 10 and (steps.column("solve_s") > 0).all()
    # A second run replaces lbmsk's own outputs.
    assert main(["nmpc", str(reference_file), *SUBJECT_FLAGS, "--horizon", "0.05", "--period", "0.01",
                 "--duration", "0.03", "-o", str(out)]) == 0


def test_cli_controls_replay_the_plants_activations(reference_file, tmp_path, capsys):
    """controls.sto (issue 25): period k's excitation is written at the period's end, on the
    trajectory's times, with excitation_rows = held_over_preceding_step; replayed that way through
    the forward simulation it gives the plant's activations (the same RK4 on the same Eq. 9), which
    the old reading (the rows at the periods' starts, interpolated) does not."""
    from lbmsk.dynamics.forward import simulate
    from lbmsk.dynamics.integrators import Integrator
    from lbmsk.dynamics.signals import Signal
    from lbmsk.dynamics.simulation_inputs import inputs_from_storage
    from lbmsk.io.storage_reader import read_storage
    from lbmsk.model.subject import Subject
    from lbmsk.muscle.labels import deinterleave, mtg_columns

    out = tmp_path / "out"
    code = main(["nmpc", str(reference_file), *SUBJECT_FLAGS, "--horizon", "0.05", "--period", "0.01",
                 "--duration", "0.05", "--activation-time-constants", "15,50", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    controls, trajectory = read_storage(out / "controls.sto"), read_storage(out / "trajectory.sto")
    assert controls.header["excitation_rows"] == "held_over_preceding_step"
    assert controls.header["activation_time_constants"] == "t_act 15 ms, t_deact 50 ms (--activation-time-constants 15,50)"
    np.testing.assert_array_equal(controls.time, trajectory.time)
    table = np.stack([controls.column(c) for c in mtg_columns()], axis=1)
    np.testing.assert_array_equal(table[0], table[1])  # the first row repeats the second
    a_plant = np.stack([trajectory.column(c) for c in mtg_columns()], axis=1)
    subject = Subject("male", 25, 1.8, 80.0)
    model = build_model(subject)
    params = mtg_parameters(subject, {"t_act": 0.015, "t_deact": 0.05})
    locked = [c for c in COORDINATE_NAMES if c != "ankle_adduction_l"]
    a0 = deinterleave(a_plant[:1])[:, 0]

    def replay(signal, n):  # activations (n, 28), (2, 14) ravel order, at the first n control times
        result = simulate(model, "excitation", signal, float(controls.time[n - 1]), params=params, a0=a0, locked=locked,
                          integrator=Integrator(method="rk4", dt=1e-3, output_dt=0.01))
        return np.stack([np.interp(controls.time[:n], result.time, result.a.transpose(1, 0, 2).reshape(-1, 28)[:, k])
                         for k in range(28)], axis=1)

    signal, notes = inputs_from_storage(controls, "excitation")
    assert signal.hold and "its header's excitation_rows" in notes[-1]
    n = controls.time.size
    plant = deinterleave(a_plant).transpose(1, 0, 2).reshape(-1, 28)
    assert np.abs(replay(signal, n) - plant).max() < 1e-9
    old = Signal(controls.time[:-1], signal.values[1:])  # the old file: rows at the periods' starts, interpolated
    assert np.abs(replay(old, n - 1) - plant[:-1]).max() > 1e-3


def _bad(args, tmp_path, capsys, expect: str):
    out = tmp_path / "bad"
    code = main(["nmpc", *args, *SUBJECT_FLAGS, "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and expect in err, err
    assert not out.exists()


def test_cli_reference_without_the_tracked_columns(reference_file, tmp_path, capsys):
    _bad([str(reference_file), "--horizon", "0.1", "--period", "0.01", "--coordinates", "hip_flexion_l,knee_angle_r"],
         tmp_path, capsys, "no column for hip_flexion_l")


def test_cli_horizon_shorter_than_period(reference_file, tmp_path, capsys):
    _bad([str(reference_file), "--horizon", "0.005", "--period", "0.01"], tmp_path, capsys, "shorter than the control period")


def test_cli_weights_with_unknown_coordinate(reference_file, tmp_path, capsys):
    weights = tmp_path / "w.toml"
    weights.write_text("[weights]\ntracking = 2.0\n[weights.coordinates]\nknee_flexion = 3.0\n")
    _bad([str(reference_file), "--horizon", "0.1", "--period", "0.01", "--weights", str(weights)], tmp_path, capsys,
         "unknown coordinate 'knee_flexion'")


def test_cli_bad_push(reference_file, tmp_path, capsys):
    _bad([str(reference_file), "--horizon", "0.1", "--period", "0.01", "--push", "shin,1,2,3,0,1"], tmp_path, capsys,
         "unknown body 'shin'")


def _failing_at(step_index: int, monkeypatch):
    """Make the horizon solver report failure on one control step (a QP that did not converge)."""
    import lbmsk.control.nmpc_ocp as ocp

    original = ocp.HorizonProblem.solve
    calls = {"n": 0}

    def solve(self, *args, **kwargs):
        result = original(self, *args, **kwargs)
        if calls["n"] == step_index:
            result.success, result.status = False, "forced failure"
        calls["n"] += 1
        return result

    monkeypatch.setattr(ocp.HorizonProblem, "solve", solve)


def test_failed_step_is_counted_and_the_loop_goes_on(setup, monkeypatch):
    model, params, ref = setup
    _failing_at(3, monkeypatch)
    result = solve_nmpc(NMPCProblem(model, params, ref, horizon=0.05, period=PERIOD, nodes=5, coordinates=FREE, duration=0.08))
    assert result.failures == 1 and not result.success[3] and result.status[3] == "forced failure"
    assert result.summary()["solver_statuses"]["forced failure"] == 1
    assert result.u.shape[0] == 8


def test_failed_step_with_on_failure_raise(setup, monkeypatch):
    from lbmsk.errors import SolverError

    model, params, ref = setup
    _failing_at(2, monkeypatch)
    with pytest.raises(SolverError, match="step 2"):
        solve_nmpc(NMPCProblem(model, params, ref, horizon=0.05, period=PERIOD, nodes=5, coordinates=FREE, duration=0.08,
                               on_failure="raise"))


def test_cli_on_failure_stop_exits_3_and_writes_nothing(reference_file, tmp_path, capsys, monkeypatch):
    _failing_at(1, monkeypatch)
    out = tmp_path / "stopped"
    code = main(["nmpc", str(reference_file), *SUBJECT_FLAGS, "--horizon", "0.05", "--period", "0.01", "--duration", "0.05",
                 "--on-failure", "stop", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 3 and "step 1" in err and err.count("\n") == 1, err
    assert not out.exists()
