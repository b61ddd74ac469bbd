"""The trunk on the prescribed lumbar joint (lbmsk.dynamics.trunk) and its inverse dynamics.

Checked against an independent 23-DoF Pinocchio model built here (the paper's 20-DoF model, no upper
body, plus three revolute joints at the pelvis origin in the Z-X-Y order carrying the HAT's inertia
from lbmsk.model.upper_body): forward simulated with pin.aba under chosen torques, lbmsk's ID must give
those torques back (lumbar and pelvis); against closed forms of the HAT's wrench (welded vs moving);
and the welded result must be unchanged without lumbar data.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from lbmsk.dynamics.inverse import inverse_dynamics, rnea_frames
from lbmsk.dynamics.trunk import lumbar_dynamics
from lbmsk.errors import ArgumentError
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES, pelvis_R_upper_body
from lbmsk.model.motion import Motion
from lbmsk.model.multibody import build_model


@pytest.fixture(scope="module")
def models(male):
    """(model with the upper body, the paper's model) of one subject."""
    return build_model(dataclasses.replace(male, upper_body=True)), build_model(male)


def _model_23(paper_model, hat) -> tuple[pin.Model, pin.Data]:
    """The paper's model + lumbar extension (Z), bending (X), rotation (Y) at the pelvis origin (or at
    ``hat.joint_centre``); the HAT on the last, its frame aligned with the pelvis at zero angles."""
    pm = paper_model.pin_model.copy()
    parent = pm.getJointId("pelvis_rotation")
    centre = np.asarray(hat.joint_centre, dtype=float)
    for name, joint in zip(LUMBAR_COORDINATE_NAMES, (pin.JointModelRZ(), pin.JointModelRX(), pin.JointModelRY())):
        placement = pin.SE3(np.eye(3), centre if name == "lumbar_extension" else np.zeros(3))
        parent = pm.addJoint(parent, joint, placement, name)
        inertia = pin.Inertia(hat.mass, hat.com - centre, hat.inertia) if name == "lumbar_rotation" else pin.Inertia.Zero()
        pm.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    return pm, pm.createData()


def _simulate(pm: pin.Model, pd: pin.Data, frames: int = 80, dt: float = 1e-3):
    """RK4 with pin.aba from a moving start under chosen torques (the start pose's static holding
    torques plus sinusoids, larger on the trunk); the samples' accelerations are aba's at each sample."""
    rng = np.random.default_rng(25)
    q = rng.uniform(-0.3, 0.3, 23)
    q[1] = 0.95
    v = rng.uniform(-0.5, 0.5, 23)
    v[20:] = [1.5, -1.0, 1.2]  # the trunk swings relative to the pelvis
    hold = pin.rnea(pm, pd, q, np.zeros(23), np.zeros(23)).copy()
    amplitude = np.full(23, 0.2)
    amplitude[:6], amplitude[20:] = 20.0, 10.0

    def torques(t: float) -> np.ndarray:
        return hold + amplitude * np.sin(7.0 * t + np.arange(23))

    qs, vs, accs, taus = [], [], [], []
    for k in range(frames):
        t = k * dt
        qs.append(q.copy())
        vs.append(v.copy())
        taus.append(torques(t))
        accs.append(pin.aba(pm, pd, q, v, taus[-1]).copy())

        def f(tt, qq, vv):
            return vv, pin.aba(pm, pd, qq, vv, torques(tt)).copy()

        k1 = f(t, q, v)
        k2 = f(t + dt / 2, q + dt / 2 * k1[0], v + dt / 2 * k1[1])
        k3 = f(t + dt / 2, q + dt / 2 * k2[0], v + dt / 2 * k2[1])
        k4 = f(t + dt, q + dt * k3[0], v + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v = v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return np.array(qs), np.array(vs), np.array(accs), np.array(taus)


def test_forward_simulated_23_dof_torques_recovered(models):
    model, paper = models
    pm, pd = _model_23(paper, model.anthropometry.upper_body)
    q, v, a, tau = _simulate(pm, pd)
    assert np.ptp(q[:, 20:], axis=0).min() > 0.05  # the trunk really moved relative to the pelvis
    trunk = lumbar_dynamics(model, q[:, :20], v[:, :20], a[:, :20], q[:, 20:], v[:, 20:], a[:, 20:])
    ours = rnea_frames(model, q[:, :20], v[:, :20], a[:, :20]) + trunk.correction
    np.testing.assert_allclose(ours, tau[:, :20], rtol=0, atol=1e-6)
    np.testing.assert_allclose(trunk.moments, tau[:, 20:], rtol=0, atol=1e-6)
    # the welded model misses exactly the moving trunk: its pelvis residuals are wrong, the legs' are not
    welded = rnea_frames(model, q[:, :20], v[:, :20], a[:, :20])
    assert np.abs(welded[:, :6] - tau[:, :6]).max() > 1.0
    np.testing.assert_allclose(welded[:, 6:], tau[:, 6:20], rtol=0, atol=1e-6)


def test_other_trunk_about_another_joint_centre_recovered(models):
    """A replacement upper body (another mass, COM, inertia) turning about a point 8 cm above the LJC,
    as ``--trunk-inertia source`` builds it: the 23-DoF model with its lumbar joint there agrees."""
    model, paper = models
    own = model.anthropometry.upper_body
    other = dataclasses.replace(own, mass=33.0, com=np.array([-0.01, 0.42, 0.0]), inertia=np.diag([1.42, 0.73, 1.38]),
                                joint_centre=(0.025, 0.077, 0.0))
    pm, pd = _model_23(paper, other)
    q, v, a, tau = _simulate(pm, pd, frames=40)
    trunk = lumbar_dynamics(model, q[:, :20], v[:, :20], a[:, :20], q[:, 20:], v[:, 20:], a[:, 20:], upper_body=other)
    ours = rnea_frames(model, q[:, :20], v[:, :20], a[:, :20]) + trunk.correction
    np.testing.assert_allclose(ours, tau[:, :20], rtol=0, atol=1e-6)
    np.testing.assert_allclose(trunk.moments, tau[:, 20:], rtol=0, atol=1e-6)  # about the joint centre


def _polynomial_motion(frames: int = 201, rate: float = 200.0):
    """Quartic q(t) of all 23 coordinates with exact derivatives (a quintic spline reproduces it)."""
    rng = np.random.default_rng(7)
    t = np.arange(frames) / rate
    c = rng.uniform(-0.4, 0.4, (5, 23))
    c[0, 1] = 0.95
    powers = np.stack([t**k for k in range(5)], 1)
    q = powers @ c
    qd = np.stack([k * t ** max(k - 1, 0) for k in range(5)], 1) @ c
    qdd = np.stack([k * (k - 1) * t ** max(k - 2, 0) for k in range(5)], 1) @ c
    return t, q, qd, qdd


def test_inverse_dynamics_with_lumbar_motion_matches_23_dof_rnea(models):
    """The library's path: the lumbar angles differentiated by the same splines as q (unfiltered here)."""
    model, paper = models
    pm, pd = _model_23(paper, model.anthropometry.upper_body)
    t, q, qd, qdd = _polynomial_motion()
    expected = np.array([pin.rnea(pm, pd, q[k], qd[k], qdd[k]) for k in range(t.size)])
    result = inverse_dynamics(model, Motion(t, q[:, :20], lumbar=q[:, 20:]), lowpass=None)
    np.testing.assert_allclose(result.generalized_forces, expected[:, :20], rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.lumbar_moments, expected[:, 20:], rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.column("lumbar_bending"), expected[:, 21], rtol=0, atol=1e-6)
    assert result.output_labels[-3:] == ["lumbar_extension_moment", "lumbar_bending_moment", "lumbar_rotation_moment"]
    assert result.output_values.shape == (t.size, 23)
    assert "Motion.lumbar" in result.lumbar_origin


def test_welded_pelvis_error_is_the_trunks_static_moment(models):
    """Pelvis at rest, trunk held at fixed lumbar angles: the forces do not change, and the pelvis
    moments change by (R c0 - c0) x m g (c0: the HAT's COM from the LJC in neutral standing)."""
    model, _ = models
    hat = model.anthropometry.upper_body
    n = 4
    q = np.zeros((n, 20))
    q[:, 1] = 0.95
    angles = np.array([[-0.33, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, -0.1], [-0.3, 0.09, 0.1]])
    zero, rest = np.zeros((n, 3)), np.zeros((n, 20))
    trunk = lumbar_dynamics(model, q, rest, rest, angles, zero, zero)
    weight = np.array([0.0, hat.mass * 9.80665, 0.0])
    delta = np.cross(pelvis_R_upper_body(angles) @ hat.com - hat.com, weight)
    difference = trunk.correction  # what the welded model's rnea_frames misses
    np.testing.assert_allclose(difference[:, :3], 0.0, atol=1e-9)
    np.testing.assert_allclose(difference[:, 3:6], delta[:, [2, 0, 1]], rtol=0, atol=1e-9)  # tilt Z, list X, rotation Y
    np.testing.assert_allclose(difference[:, 6:], 0.0, atol=1e-9)
    assert abs(delta[0, 2]) > 20.0  # 19 deg of trunk flexion: tens of N*m the welded model misses
    np.testing.assert_allclose(trunk.moments[:, 0], np.cross(pelvis_R_upper_body(angles) @ hat.com, weight)[:, 2], atol=1e-9)


def test_welded_pelvis_error_is_the_trunks_centripetal_force(models):
    """Pelvis at rest, trunk extending at a constant rate w: the pelvis force changes by the HAT's
    centripetal m a_com = -m w^2 (R c0) in the sagittal plane."""
    model, _ = models
    hat = model.anthropometry.upper_body
    n, w = 5, 2.0
    q = np.zeros((n, 20))
    angles = np.zeros((n, 3))
    angles[:, 0] = np.linspace(-0.4, 0.2, n)
    rates = np.zeros((n, 3))
    rates[:, 0] = w
    zero = np.zeros((n, 3))
    trunk = lumbar_dynamics(model, q, np.zeros((n, 20)), np.zeros((n, 20)), angles, rates, zero)
    c = pelvis_R_upper_body(angles) @ hat.com
    np.testing.assert_allclose(trunk.correction[:, 0], -hat.mass * w**2 * c[:, 0], atol=1e-9)
    np.testing.assert_allclose(trunk.correction[:, 1], -hat.mass * w**2 * c[:, 1], atol=1e-9)
    np.testing.assert_allclose(trunk.correction[:, 2], 0.0, atol=1e-9)


def test_lumbar_none_or_zero_is_the_welded_result(models, male):
    model, paper = models
    t = np.arange(120) / 100.0
    rng = np.random.default_rng(3)
    q = 0.2 * np.sin(np.outer(t, rng.uniform(1.0, 6.0, 20)) + rng.uniform(0, 6, 20))
    q[:, 1] += 0.95
    welded = inverse_dynamics(model, Motion(t, q), lowpass=6.0)
    assert welded.lumbar_moments is None and welded.output_labels == welded.labels
    assert welded.lumbar_origin.startswith("none: upper body welded")
    neutral = inverse_dynamics(model, Motion(t, q, lumbar=np.zeros((t.size, 3))), lowpass=6.0)
    np.testing.assert_allclose(neutral.generalized_forces, welded.generalized_forces, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(neutral.generalized_forces, welded.generalized_forces)  # the correction is exactly 0
    # the paper's model: lumbar data change nothing (bit-identical) and are noted as ignored
    plain = inverse_dynamics(paper, Motion(t, q), lowpass=6.0)
    with_lumbar = inverse_dynamics(paper, Motion(t, q, lumbar=0.3 * np.ones((t.size, 3))), lowpass=6.0)
    np.testing.assert_array_equal(with_lumbar.generalized_forces, plain.generalized_forces)
    assert with_lumbar.lumbar_moments is None and plain.lumbar_origin == "none"
    assert any("lumbar angles ignored: the model has no upper body" in note for note in with_lumbar.notes)


def test_lumbar_dynamics_refuses_bad_input(models):
    model, paper = models
    n = 3
    q, zero = np.zeros((n, 20)), np.zeros((n, 3))
    with pytest.raises(ArgumentError, match="model: has no upper body"):
        lumbar_dynamics(paper, q, q, q, zero, zero, zero)
    with pytest.raises(ArgumentError, match=r"lumbar_d: has shape \(3, 2\), expected \(3, 3\)"):
        lumbar_dynamics(model, q, q, q, zero, np.zeros((n, 2)), zero)
    bad = zero.copy()
    bad[1, 2] = math.nan
    with pytest.raises(ArgumentError, match="lumbar_dd: nan for lumbar_rotation at frame 1"):
        lumbar_dynamics(model, q, q, q, zero, zero, bad)
    lumbar_dynamics(model, q, q, q, zero, zero, zero)  # the good input passes


def test_inverse_dynamics_refuses_impossible_lumbar_angles(models):
    model, _ = models
    t = np.arange(10) / 100.0
    q = np.zeros((10, 20))
    lumbar = np.zeros((10, 3))
    lumbar[4, 1] = 12.0  # rad: degrees passed as radians, or a corrupt frame
    with pytest.raises(ArgumentError, match=r"motion lumbar: lumbar_bending = 12 rad at frame 4 .* beyond any body's range"):
        inverse_dynamics(model, Motion(t, q, lumbar=lumbar), lowpass=None)
    lumbar[4, 1] = 0.2
    assert inverse_dynamics(model, Motion(t, q, lumbar=lumbar), lowpass=None).lumbar_moments.shape == (10, 3)
