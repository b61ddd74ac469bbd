"""Inverse dynamics: exactness against analytic motion, ground reaction forces, real OpenSim data."""

from __future__ import annotations

import filecmp
import math

import numpy as np
import pytest
from conftest import REPO

from lbmsk.cli.main import main
from lbmsk.dynamics.inverse import inverse_dynamics, joint_placements, rnea_frames
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import COORDINATES
from lbmsk.model.motion import Motion
from lbmsk.model.multibody import build_model

SUBJECT_FLAGS = ["--sex", "male", "--age", "25", "--height", "1.80", "--mass", "80"]


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


def _analytic_motion(t: np.ndarray):
    """Smooth sinusoids for all 20 coordinates, with exact derivatives."""
    rng = np.random.default_rng(11)
    amp = rng.uniform(0.1, 0.5, 20)
    amp[:3] = [0.3, 0.05, 0.1]
    freq = rng.uniform(0.5, 2.0, 20)
    phase = rng.uniform(0, 2 * math.pi, 20)
    offset = np.zeros(20)
    offset[1] = 0.95
    w = 2 * math.pi * freq
    arg = np.outer(t, w) + phase
    q = offset + amp * np.sin(arg)
    qd = amp * w * np.cos(arg)
    qdd = -amp * w**2 * np.sin(arg)
    return q, qd, qdd


def test_exactness_analytic_motion_through_cli(tmp_path, model):
    t = np.arange(0, 2.0 + 1e-9, 0.001)
    q, qd, qdd = _analytic_motion(t)
    expected = rnea_frames(model, q, qd, qdd)
    q_file = q.copy()
    rot = [not c.translational for c in COORDINATES]
    q_file[:, rot] = np.degrees(q_file[:, rot])
    motion = tmp_path / "analytic.mot"
    write_storage(motion, t, model.coordinate_names, q_file, in_degrees=True)
    out = tmp_path / "id.sto"
    assert main(["id", str(motion), *SUBJECT_FLAGS, "--lowpass", "0", "-o", str(out)]) == 0
    result = read_storage(out)
    assert result.column_names[0] == "pelvis_tx_force" and result.column_names[6] == "hip_flexion_r_moment"
    edge = int(0.01 * t.size)
    inner = slice(edge, t.size - edge)
    scale = np.abs(expected).max(axis=0)
    error = np.abs(result.data[inner] - expected[inner]).max(axis=0)
    assert np.all(error <= 1e-4 * scale), error / scale
    assert result.header["lowpass_hz"] == "none" and "motion_sha256" in result.header


def test_filter_leaves_slow_motion_nearly_unchanged(model):
    t = np.arange(0, 3.0 + 1e-9, 0.01)
    q, qd, qdd = _analytic_motion(t * 0.3)
    result = inverse_dynamics(model, Motion(t, q), lowpass=6.0)
    np.testing.assert_allclose(result.q, q, atol=2e-4)


@pytest.mark.parametrize("rate", [60.0, 100.0, 1000.0])
def test_filtered_derivatives_at_the_ends(rate):
    """The documented accuracy of the default filter + quintic spline on a 1 Hz sine."""
    from lbmsk.signal.filtering import lowpass, spline_derivatives

    t = np.arange(0, 3, 1 / rate)
    w = 2 * math.pi
    x = np.sin(w * t + 0.3)[:, None]
    _, v, a = spline_derivatives(t, lowpass(x, rate, 6.0))
    v_error = np.abs(v[:, 0] - w * np.cos(w * t + 0.3)) / w
    a_error = np.abs(a[:, 0] + w * w * np.sin(w * t + 0.3)) / w**2
    inner = slice(int(0.1 * rate), -int(0.1 * rate))
    assert v_error.max() < 0.03 and a_error.max() < 0.25  # at the first and last frames
    assert v_error[inner].max() < 0.003 and a_error[inner].max() < 0.03


def _standing_pose(model):
    q = model.neutral()
    q[model.q_index["pelvis_ty"]] = 0.95
    return q


def _grf_file(path, t, forces: dict[str, tuple[np.ndarray, np.ndarray]]):
    labels, columns = [], []
    for prefix, (force, point) in forces.items():
        labels += [f"{prefix}ground_force_v{a}" for a in "xyz"] + [f"{prefix}ground_force_p{a}" for a in "xyz"]
        labels += [f"{prefix}ground_torque_{a}" for a in "xyz"]
        columns += [np.tile(force, (t.size, 1)), np.tile(point, (t.size, 1)), np.zeros((t.size, 3))]
    write_storage(path, t, labels, np.hstack(columns))


def test_static_standing_balances_and_cop_offset_gives_lever_arm_moment(tmp_path, model):
    q0 = _standing_pose(model)
    t = np.arange(0, 1.0 + 1e-9, 0.01)
    q = np.tile(q0, (t.size, 1))
    weight = model.total_mass * 9.80665
    com = model.com_position(q0)
    below_com = np.array([com[0], 0.0, com[2]])
    half = np.array([0.0, weight / 2, 0.0])
    grf = tmp_path / "grf.mot"
    _grf_file(grf, t, {"": (half, below_com), "1_": (half, below_com)})
    motion = tmp_path / "stand.mot"
    write_storage(motion, t, model.coordinate_names, q, in_degrees=False)
    out = tmp_path / "stand_id.sto"
    # the loads balance the lower-body model alone (an exact zero residual): not a whole body's, overruled
    assert main(["id", str(motion), "--grf", str(grf), *SUBJECT_FLAGS, "--allow-grf-vs-weight", "-o", str(out)]) == 0
    tau = read_storage(out).data
    assert np.abs(tau[:, :3]).max() < 1e-6 * weight
    assert np.abs(tau[:, 3:6]).max() < 1e-6 * weight  # moments too: the force acts below the COM

    # Shift the right centre of pressure 5 cm anterior: the ankle moment changes by -F*d.
    offset = 0.05
    grf2 = tmp_path / "grf2.mot"
    _grf_file(grf2, t, {"": (half, below_com + [offset, 0, 0]), "1_": (half, below_com)})
    out2 = tmp_path / "stand_id2.sto"
    assert main(["id", str(motion), "--grf", str(grf2), *SUBJECT_FLAGS, "--allow-grf-vs-weight", "-o", str(out2)]) == 0
    tau2 = read_storage(out2).data
    ankle = model.q_index["ankle_angle_r"]
    np.testing.assert_allclose(tau2[:, ankle] - tau[:, ankle], -weight / 2 * offset, rtol=1e-9)
    np.testing.assert_allclose(tau2[:, model.q_index["ankle_angle_l"]], tau[:, model.q_index["ankle_angle_l"]], atol=1e-9)


def test_vectorised_placements_match_pinocchio(model):
    import pinocchio as pin

    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, (8, 20))
    names = [c.name for c in COORDINATES]
    placements = joint_placements(model, q, names)
    for k in range(q.shape[0]):
        pin.forwardKinematics(model.pin_model, model.pin_data, q[k])
        for name in names:
            oMi = model.pin_data.oMi[model.pin_model.getJointId(name)]
            rotation, position = placements[name]
            np.testing.assert_allclose(rotation[k], oMi.rotation, atol=1e-12)
            np.testing.assert_allclose(position[k], oMi.translation, atol=1e-12)


def test_external_wrench_equals_jacobian_transpose(model):
    """The fext path against an independent computation: tau = rnea - J^T w (world jacobian)."""
    import pinocchio as pin

    from lbmsk.dynamics.inverse import ExternalWrench

    rng = np.random.default_rng(4)
    n = 5
    q, qd, qdd = rng.uniform(-1, 1, (3, n, 20))
    force, moment = rng.normal(size=(2, n, 3)) * 100
    wrench = ExternalWrench("foot_l", force, moment)
    tau = rnea_frames(model, q, qd, qdd, [wrench])
    joint = model.body_joint["foot_l"]
    for k in range(n):
        bare = model.rnea(q[k], qd[k], qdd[k])
        pin.computeJointJacobians(model.pin_model, model.pin_data, q[k])
        jacobian = pin.getJointJacobian(model.pin_model, model.pin_data, joint, pin.ReferenceFrame.WORLD)
        np.testing.assert_allclose(tau[k], bare - jacobian.T @ np.hstack([force[k], moment[k]]), atol=1e-9)


def test_parallel_and_fext_methods_agree(model):
    """rneaInParallel + J^T w against the per-frame loop with Pinocchio's external-force argument."""
    from lbmsk.dynamics.inverse import ExternalWrench

    rng = np.random.default_rng(8)
    n = 300
    q, qd, qdd = rng.uniform(-1, 1, (3, n, 20))
    wrenches = [ExternalWrench(body, *(rng.normal(size=(2, n, 3)) * 200)) for body in ("foot_r", "foot_l", "leg_r")]
    parallel = rnea_frames(model, q, qd, qdd, wrenches)
    fext = rnea_frames(model, q, qd, qdd, wrenches, method="fext")
    np.testing.assert_allclose(parallel, fext, atol=1e-9)
    bare = rnea_frames(model, q, qd, qdd)
    assert np.abs(parallel - bare).max() > 1.0  # the loads matter
    done = []
    rnea_frames(model, q, qd, qdd, wrenches, progress=lambda k, total: done.append((k, total)))
    assert done[-1] == (n, n)


def test_foot_load_gives_the_hand_computed_moments_with_both_methods(model):
    """An independent reference for the sign and lever arms of a ground reaction, through the path a
    trial takes (ExternalForce -> wrenches_from_external_forces -> rnea_frames, both methods): the
    model at rest in the neutral pose (pelvis 0.95 m up), a vertical force F pushing up on the right
    foot at a point p ahead of, below and lateral to the ankle. The load's generalized force on a
    rotation is the moment about its axis, a . ((p - c) x F), with c the joint centre and a its
    axis in ground (Pinocchio's joint placement and motion subspace, not lbmsk's load code); on a
    translation it is a . F; the left leg feels nothing. ID's generalized forces are the dynamics
    minus the loads': tau_loaded - tau_unloaded = -(those). Written out for the sagittal joints
    (hip, knee, ankle flexion, whose axes are ground Z here): -(p_x - c_x) F_y."""
    import pinocchio as pin

    from lbmsk.dynamics.inverse import wrenches_from_external_forces
    from lbmsk.model.loads import ExternalForce

    q0 = _standing_pose(model)
    pm, pd = model.pin_model, model.pin_data
    pin.computeJointJacobians(pm, pd, q0)  # runs forwardKinematics too
    fy = 600.0
    force = np.array([0.0, fy, 0.0])
    ankle = pd.oMi[pm.getJointId("ankle_angle_r")].translation.copy()
    point = ankle + np.array([0.12, -0.04, 0.01])
    expected = np.zeros(20)
    for jid in range(1, pm.njoints):
        name, idx = pm.names[jid], pm.joints[jid].idx_v
        axis = pin.getJointJacobian(pm, pd, jid, pin.ReferenceFrame.WORLD)[:, idx]
        if model.body_joint["foot_r"] not in pm.subtrees[jid]:  # the joint does not carry the foot
            continue
        if np.linalg.norm(axis[3:]) == 0.0:  # a translation: axis[:3] is its direction
            expected[model.q_index[name]] = -axis[:3] @ force
        else:
            centre = pd.oMi[jid].translation
            expected[model.q_index[name]] = -axis[3:] @ np.cross(point - centre, force)
    # by hand: the right leg's joint centres are above one another here, so the three sagittal
    # lever arms are the 12 cm ahead of the ankle; the vertical force is the pelvis_ty load
    for name in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r"):
        jid = pm.getJointId(name)
        np.testing.assert_allclose(pd.oMi[jid].rotation @ [0, 0, 1], [0, 0, 1], atol=1e-12)
        np.testing.assert_allclose(expected[model.q_index[name]], -0.12 * fy, rtol=1e-9)
    assert expected[model.q_index["pelvis_ty"]] == -fy
    assert not expected[[model.q_index[c.name] for c in COORDINATES if c.name.endswith("_l")]].any()

    t = np.linspace(0.0, 0.1, 11)
    n = t.size
    load = ExternalForce("right", "foot_r", t, np.tile(force, (n, 1)), np.tile(point, (n, 1)),
                         np.zeros((n, 3)), "ground_force_v", "ground_force_p", "ground_torque_")
    wrenches = wrenches_from_external_forces([load], t, None)
    q, zero = np.tile(q0, (n, 1)), np.zeros((n, 20))
    bare = rnea_frames(model, q, zero, zero)
    for method in ("parallel", "fext"):
        change = rnea_frames(model, q, zero, zero, wrenches, method=method) - bare
        np.testing.assert_allclose(change, np.tile(expected, (n, 1)), rtol=1e-9, atol=1e-8, err_msg=method)
    # with the model at rest, Newton on the whole model: the pelvis_ty force = m g - F_y
    weight = pin.computeTotalMass(pm) * np.linalg.norm(pm.gravity.linear)
    loaded = rnea_frames(model, q, zero, zero, wrenches)
    np.testing.assert_allclose(loaded[:, model.q_index["pelvis_ty"]], weight - fy, rtol=1e-9)


def test_bundled_example_is_current_and_balances(tmp_path, model):
    from lbmsk.examples import write_squat_example

    write_squat_example(tmp_path)
    for name in ("subject.toml", "squat_loads.xml"):
        assert filecmp.cmp(tmp_path / name, REPO / "data" / "examples" / name, shallow=False), name
    # The tables to 1e-9 of each column's scale, not byte for byte: the last digit of a shortest round-trip float
    # moves with the Pinocchio/numpy build.
    from lbmsk.io.storage_reader import read_storage

    for name in ("squat.mot", "squat_grf.mot"):
        fresh, bundled = read_storage(tmp_path / name), read_storage(REPO / "data" / "examples" / name)
        assert fresh.column_names == bundled.column_names, name
        np.testing.assert_allclose(fresh.time, bundled.time, rtol=1e-12, atol=1e-12, err_msg=name)
        scale = np.abs(bundled.data).max(axis=0)  # per column: a near-zero sample carries the column's rounding
        assert np.all(np.abs(fresh.data - bundled.data) <= 1e-9 * scale + 1e-9), name
    example = build_model(__import__("lbmsk").Subject.from_toml(tmp_path / "subject.toml"))
    weight = example.total_mass * 9.80665
    motion, loads = read_motion(tmp_path / "squat.mot", example), read_external_loads(tmp_path / "squat_loads.xml")
    exact = inverse_dynamics(example, motion, loads, lowpass=0)
    assert np.abs(exact.pelvis_residuals[:, :3]).max() < 2e-3 * weight
    filtered = inverse_dynamics(example, motion, loads, lowpass=6)
    # the squat starts and ends at rest: with the curvature-preserving padding even the end frames balance
    assert np.abs(filtered.pelvis_residuals[:, :3]).max() < 0.005 * weight
    # knees carry the squat: a large extension moment at the bottom
    assert filtered.column("knee_angle_r").max() > 30


