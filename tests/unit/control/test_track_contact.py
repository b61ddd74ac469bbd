"""lbmsk track --contact (lbmsk.control.track with a ContactModel): the ground reactions come from
foot-floor contact instead of being prescribed.

* the implicit dynamics with contact equal Pinocchio's RNEA minus J^T of the numpy contact wrenches;
* a squat lbmsk simulated standing on the floor with contact (torque level, joint servo, pelvis free)
  is tracked with contact and no loads: track's contact forces recover the simulation's within 5 %
  body weight RMS per foot, the pelvis needs no shift and the residuals stay small; with the friction
  taken out of track's contact model the fore-aft forces cannot be recovered (the check can fail);
* the CLI writes grf*.mot with OpenSim's GRF columns (an unconverged run: exit 3, marked files).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO

pytest.importorskip("casadi")

from lbmsk import Subject  # noqa: E402
from lbmsk.cli.main import main  # noqa: E402
from lbmsk.dynamics.foot_contact import model_contact, standing_pelvis_height, weight_bearing_shift  # noqa: E402
from lbmsk.model.coordinates import COORDINATE_NAMES  # noqa: E402
from lbmsk.model.multibody import build_model  # noqa: E402
from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402

EXAMPLE = REPO / "data" / "examples"
DURATION = 0.4  # s
# servo targets' peak change (deg): a small squat, symmetric
SQUAT = (("hip_flexion", 8.0), ("knee_angle", -12.0), ("ankle_angle", 5.0))


def test_implicit_dynamics_with_contact_equal_pinocchio():
    import pinocchio as pin

    from lbmsk.control.transcription import implicit_dynamics_function
    from lbmsk.muscle.torques import joint_torque

    subject = Subject.from_toml(EXAMPLE / "subject.toml")
    model, params = build_model(subject), mtg_parameters(subject)
    contact = model_contact(model)
    f = implicit_dynamics_function(model.skeleton, params, (), scale=1.0, contact=contact)
    rng = np.random.default_rng(5)
    q, qd, qdd = rng.normal(size=20) * 0.05, rng.normal(size=20) * 0.3, rng.normal(size=20)
    q[1], qd[1] = standing_pelvis_height(model, contact) - 0.01, -0.05
    a, r = rng.uniform(size=28), rng.normal(size=6)
    w = contact.wrenches(model, q, qd)
    assert w[:, 1].min() > 10.0  # both feet loaded
    pm, pd = model.pin_model, model.pin_model.createData()
    pin.forwardKinematics(pm, pd, q)
    fext = pin.StdVec_Force()
    for _ in range(pm.njoints):
        fext.append(pin.Force.Zero())
    for b, body in enumerate(contact.bodies):
        jid = model.body_joint[body]
        fext[jid] = pd.oMi[jid].actInv(pin.Force(w[b, :3], w[b, 3:]))
    expected = pin.rnea(pm, pd, q, qd, qdd, fext) - np.concatenate([r, joint_torque(params, a[:14], a[14:], q[6:], qd[6:])])
    np.testing.assert_allclose(np.asarray(f(q, qd, qdd, a, r, np.zeros(0))).ravel(), expected, atol=1e-8)


def standing_squat(model, contact):
    """(time, q, contact wrenches) of a 0.4 s squat on the floor: torque level, a joint servo about
    the standing torques (leaning 3.4 deg forward over the feet), the pelvis free."""
    import pinocchio as pin

    from lbmsk.dynamics.forward import simulate
    from lbmsk.dynamics.integrators import Integrator

    index = COORDINATE_NAMES.index
    q0 = np.zeros(20)
    q0[index("ankle_angle_r")] = q0[index("ankle_angle_l")] = 0.06
    q0[index("pelvis_tilt")] = -0.06  # the feet stay level
    q0[1] = standing_pelvis_height(model, contact)
    q0[1] += weight_bearing_shift(model, contact, np.array([0.0, 1.0]), np.stack([q0, q0]), np.zeros((2, 20)))
    w = contact.wrenches(model, q0, np.zeros(20))
    pm, pd = model.pin_model, model.pin_model.createData()
    pin.forwardKinematics(pm, pd, q0)
    fext = pin.StdVec_Force()
    for _ in range(pm.njoints):
        fext.append(pin.Force.Zero())
    for b, body in enumerate(contact.bodies):
        jid = model.body_joint[body]
        fext[jid] = pd.oMi[jid].actInv(pin.Force(w[b, :3], w[b, 3:]))
    tau0 = pin.rnea(pm, pd, q0, np.zeros(20), np.zeros(20), fext)
    amplitude = np.zeros(20)
    for name, degrees in SQUAT:
        for side in "rl":
            amplitude[index(f"{name}_{side}")] = np.radians(degrees)

    def servo(t, q, qd):
        tau = 2000.0 * (q0 + amplitude * 0.5 * (1.0 - np.cos(2.0 * np.pi * t / DURATION)) - q) - 60.0 * qd + tau0
        tau[:6] = 0.0
        return tau

    sim = simulate(model, "torque", lambda t: np.zeros(20), DURATION, t0=0.0, q0=q0, extra_torque=servo, contact=contact,
                   integrator=Integrator("LSODA", output_dt=0.005))
    return sim.time, sim.q, sim.contact_wrenches


@pytest.fixture(scope="module")
def squat():
    from lbmsk.control.track import solve_tracking, tracking_problem
    from lbmsk.model.motion import Motion

    subject = Subject.from_toml(EXAMPLE / "subject.toml")
    model, params = build_model(subject), mtg_parameters(subject)
    contact = model_contact(model)
    time, q, grf = standing_squat(model, contact)
    problem = tracking_problem(model, Motion(time, q), None, nodes=16, lowpass=None, params=params, contact=contact)
    result = solve_tracking(problem)
    simulated = np.stack([np.column_stack([np.interp(result.time, time, grf[:, b, k]) for k in range(6)])
                          for b in range(2)], axis=1)
    return model, params, problem, result, simulated


def force_rms_percent_bw(result, simulated) -> np.ndarray:
    """(feet,) RMS over the nodes of |f_track - f_simulated| (all three components), % body weight."""
    error = result.ground_reactions[:, :, :3] - simulated[:, :, :3]
    return 100.0 * np.sqrt(np.mean(np.sum(error ** 2, axis=2), axis=0)) / result.problem.body_weight_n


def test_track_with_contact_recovers_the_simulated_ground_reactions(squat):
    model, _, problem, result, simulated = squat
    assert result.success, result.status
    assert abs(problem.pelvis_shift_m) < 1e-3  # a motion made on these feet needs no shift
    rms = force_rms_percent_bw(result, simulated)
    assert rms.max() < 5.0, rms
    assert simulated[:, :, 1].min() > 0.3 * problem.body_weight_n  # both feet carried the body throughout
    rotations = [v for k, v in result.tracking_rms().items() if k not in COORDINATE_NAMES[:3]]
    assert max(rotations) < 0.5
    assert np.abs(result.residuals[:, :3]).max() < 0.01 * problem.body_weight_n
    summary = result.summary()["ground_reactions"]
    assert set(summary["feet"]) == {"foot_r", "foot_l"} and "vertical_r" not in summary["feet"]["foot_r"]  # no loads


def test_frictionless_contact_cannot_recover_them(squat):
    import dataclasses

    from lbmsk.control.track import solve_tracking
    from lbmsk.dynamics.contact_force import ContactParameters

    model, _, problem, result, simulated = squat
    p = problem.contact.parameters
    frictionless = dataclasses.replace(problem.contact, parameters=ContactParameters(
        p.stiffness, p.dissipation, 0.0 * p.static_friction, 0.0 * p.dynamic_friction, 0.0 * p.viscous_friction,
        p.transition_velocity))
    other = solve_tracking(dataclasses.replace(problem, contact=frictionless, bounds=None, max_iter=200))
    assert force_rms_percent_bw(other, simulated).max() > 5.0


def test_cli_writes_grf_in_opensim_columns(tmp_path, capsys):
    from lbmsk.dynamics.ground_reactions import grf_columns
    from lbmsk.io.storage_reader import read_storage

    out = tmp_path / "track"
    code = main(["track", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"), "--subject",
                 str(EXAMPLE / "subject.toml"), "--start", "0.5", "--stop", "0.6", "--nodes", "4", "--max-iter", "2",
                 "--contact", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 3 and "did not converge" in err, err
    grf = read_storage(out / "grf_not_converged.mot")
    assert list(grf.column_names) == grf_columns() and grf.time.size == 5
    assert "pelvis_shift_m" in (out / "grf_not_converged.mot").read_text()
