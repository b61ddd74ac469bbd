"""Foot-floor contact (lbmsk.dynamics.contact_force, foot_contact, ground_reactions; simulate --contact).

* the sphere-floor force against its closed form (OpenSim's SmoothSphereHalfSpaceForce), both sides of
  every smooth transition: indentation > 0 / < 0, approach / fast separation, slip below / above the
  transition velocity, static != dynamic friction, and the contact point's lever under rotation;
* the numpy (Pinocchio kinematics) and CasADi (symbolic kinematics) wrenches agree;
* the whole model dropped on the floor comes to rest at the indentation where its weight equals the
  spheres' force (the closed form solved for d), with the forces summing to the weight;
* sphere placement scales with the subject and mirrors on the left foot; GRF columns round-trip;
* ``lbmsk simulate --contact`` writes <stem>_grf.mot with OpenSim's GRF columns; bad parameters and
  options are refused with one line.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import REPO, shared_data

from lbmsk import Subject
from lbmsk.dynamics.contact_force import NUMPY_OPS, ContactParameters, sphere_floor_forces
from lbmsk.dynamics.foot_contact import contact_model, model_contact, standing_pelvis_height
from lbmsk.errors import InputError
from lbmsk.model.coordinates import COORDINATE_NAMES
from lbmsk.model.multibody import build_model

E, C, US, UD, UV, VT, CF, BD, BV = 1e6, 2.0, 1.0, 0.6, 0.5, 0.2, 1e-5, 300.0, 50.0
R = 0.032
PARAMS = ContactParameters(E, C, US, UD, UV, VT, CF, BD, BV)


def closed_normal(d: float, v_in: float) -> float:
    """OpenSim's smooth Hunt-Crossley normal force (SmoothSphereHalfSpaceForce.cpp), written out."""
    k = 0.5 * E ** (2.0 / 3.0)
    hertz = (4.0 / 3.0) * k * math.sqrt(R * k) * math.sqrt(d * d + CF) ** 1.5 * (0.5 + 0.5 * math.tanh(BD * d))
    return hertz * (1.0 + 1.5 * C * v_in) * (0.5 + 0.5 * math.tanh(BV * (v_in + 2.0 / (3.0 * C))))


def closed_friction(fn: float, slip: float) -> float:
    vs = math.sqrt(slip * slip + CF)
    vr = vs / VT
    return fn * (min(vr, 1.0) * (UD + 2.0 * (US - UD) / (1.0 + vr * vr)) + UV * vs)


def one(depth: float, velocity=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)):
    centre = np.array([[0.1], [R - depth], [0.2]])
    force, point = sphere_floor_forces(NUMPY_OPS, centre, np.array(velocity, float)[:, None],
                                       np.array(omega, float)[:, None], np.array([R]), PARAMS)
    return force[:, 0], point[:, 0]


@pytest.mark.parametrize("depth", [0.008, 0.002, -0.002, -0.01])
@pytest.mark.parametrize("v_in", [0.0, 0.3, -0.2, -1.0])  # approach, separation, fast separation (< -2/(3c))
def test_normal_force_is_the_closed_form(depth, v_in):
    force, point = one(depth, (0.0, -v_in, 0.0))
    expected = closed_normal(depth, v_in)
    assert force[1] == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert point[1] == pytest.approx(-0.5 * depth)  # midway through the overlap
    if v_in <= -1.0:  # separating faster than 2/(3c): the Hunt-Crossley factor switches the force off
        assert force[1] < 1e-6 * closed_normal(0.008, 0.0)
    if depth <= -0.01:  # 1 cm above the floor: the smoothing's remainder only (OpenSim's cf = 1e-5)
        assert force[1] < 0.01 * closed_normal(0.008, 0.0)


@pytest.mark.parametrize("slip", [0.02, 0.15, 0.5, 3.0])  # below and above the transition velocity 0.2 m/s
def test_friction_is_the_closed_form_and_opposes_the_slip(slip):
    direction = np.array([0.6, 0.0, -0.8])
    force, _ = one(0.006, tuple(slip * direction))
    fn = closed_normal(0.006, 0.0)
    tangential = np.array([force[0], force[2]])
    vs = math.sqrt(slip * slip + CF)  # OpenSim divides the tangential velocity by the smoothed slip
    assert np.linalg.norm(tangential) == pytest.approx(closed_friction(fn, slip) * slip / vs, rel=1e-12)
    np.testing.assert_allclose(tangential, -closed_friction(fn, slip) * np.array([0.6, -0.8]) * slip / vs, rtol=1e-12)


def test_rotation_slips_the_contact_point_by_its_lever():
    # centre at rest, the body spinning about +Z: the contact point, lever r - d/2 below, moves along +X
    depth, wz = 0.006, 2.0
    force, _ = one(depth, omega=(0.0, 0.0, wz))
    slip = (R - 0.5 * depth) * wz
    assert force[0] == pytest.approx(-closed_friction(closed_normal(depth, 0.0), slip) * slip / math.sqrt(slip ** 2 + CF))
    assert abs(force[2]) < 1e-12


def test_bad_parameters_are_refused():
    with pytest.raises(InputError, match="dissipation must be > 0"):
        ContactParameters(E, 0.0, US, UD, UV, VT)
    with pytest.raises(InputError, match="static_friction must be >= 0"):
        ContactParameters(E, C, -0.1, UD, UV, VT)
    ContactParameters(E, C, 0.0, 0.0, 0.0, VT)  # frictionless is fine


@pytest.fixture(scope="module")
def model():
    return build_model(Subject(sex="male", age=25.0, height=1.8, mass=75.0))


def test_numpy_and_casadi_wrenches_agree(model):
    pytest.importorskip("casadi")
    from lbmsk.codegen.contact_expr import contact_wrench_function

    contact = model_contact(model)
    f = contact_wrench_function(model.skeleton, contact)
    rng = np.random.default_rng(7)
    h = standing_pelvis_height(model, contact)
    for _ in range(4):
        q, qd = rng.normal(0.0, 0.05, 20), rng.normal(0.0, 0.3, 20)
        q[1], qd[1] = h - 0.012 + rng.normal(0.0, 0.003), -0.05  # in the floor and approaching (not separating fast)
        numeric = contact.wrenches(model, q, qd)
        assert numeric[:, 1].min() > 1.0  # both feet in contact: a real comparison
        np.testing.assert_allclose(np.asarray(f(q, qd)).reshape(2, 6), numeric, rtol=1e-9, atol=1e-9)


def test_placement_scales_with_the_subject_and_mirrors():
    tall, short = (Subject(sex="female", age=30.0, height=h, mass=60.0) for h in (1.8, 1.5))
    a, b = (contact_model(build_model(s).skeleton, s) for s in (tall, short))
    assert a.names[:4] == ("heel_r", "metatarsal_1_r", "metatarsal_5_r", "toe_r")
    np.testing.assert_allclose(a.radii, b.radii)  # Falisse's radii, not scaled
    # centre = landmark (∝ height) + (radii along X, sole (∝ height) + r): the difference scales with height
    np.testing.assert_allclose(a.centres[[0, 2]] - b.centres[[0, 2]], a.centres[[0, 2]] * (1 - 1.5 / 1.8)
                               - np.outer([1, 0], np.array([1.0, 0, 0, -1.0] * 2) * R) * (1 - 1.5 / 1.8), atol=1e-12)
    np.testing.assert_allclose(a.centres[1], -0.039 * 1.8 + R)
    np.testing.assert_allclose(a.centres[:, 4:], a.centres[:, :4] * np.array([[1.0], [1.0], [-1.0]]))


def test_dropped_model_rests_at_the_closed_form_indentation(model):
    from scipy.optimize import brentq

    from lbmsk.dynamics.forward import simulate
    from lbmsk.dynamics.integrators import Integrator

    contact = model_contact(model)
    h = standing_pelvis_height(model, contact)
    q0 = np.zeros(20)
    q0[1] = h + 0.02  # 2 cm above the floor
    free = ("pelvis_tx", "pelvis_ty", "pelvis_tz")
    result = simulate(model, "torque", lambda t: np.zeros(20), 1.0, q0=q0, contact=contact,
                      locked=[n for n in COORDINATE_NAMES if n not in free],
                      integrator=Integrator("LSODA", rtol=1e-8, atol=1e-10, output_dt=0.01))
    weight = model.total_mass * 9.80665
    # at rest every sphere (all at the same height at q = 0) carries weight / 8: solve the closed form for d
    depth = brentq(lambda d: closed_rest(d) - weight / contact.n_spheres, 1e-4, 0.05)
    assert h - result.q[-1, 1] == pytest.approx(depth, abs=2e-6)
    assert result.contact_wrenches[-1, :, 1].sum() == pytest.approx(weight, rel=1e-4)
    assert np.abs(result.qd[-1, :3]).max() < 1e-4  # at rest, and friction held the feet in place
    assert result.q[:, 1].min() < h - depth  # it fell through its rest height and bounced back


def closed_rest(d: float) -> float:
    """The static normal force of the packaged spheres (data/contact.csv: E 1e6, r 0.032, cf 1e-5, b_d 300)."""
    k = 0.5 * 1e6 ** (2.0 / 3.0)
    return (4.0 / 3.0) * k * math.sqrt(0.032 * k) * (d * d + 1e-5) ** 0.75 * (0.5 + 0.5 * math.tanh(300.0 * d)) \
        * (0.5 + 0.5 * math.tanh(50.0 * 2.0 / 3.0 / 2.0))


def test_grf_columns_round_trip_and_the_centre_of_pressure():
    from lbmsk.dynamics.ground_reactions import grf_columns, grf_table, wrenches_from_grf_table

    f, p, torque = np.array([12.0, 700.0, -5.0]), np.array([0.3, 0.0, 0.1]), np.array([0.0, 2.0, 0.0])
    right = np.concatenate([f, np.cross(p, f) + torque])
    left = np.array([0.0, 0.5, 0.0, 0.1, 0.2, 0.3])  # swing: no centre of pressure, the moment kept
    wrenches = np.stack([right, left])[None]
    table = grf_table(wrenches)
    row = dict(zip(grf_columns(), table[0]))
    assert [row[f"ground_force_p{a}"] for a in "xyz"] == pytest.approx(p)
    assert [row[f"ground_torque_{a}"] for a in "xyz"] == pytest.approx(torque)
    assert [row[f"1_ground_force_p{a}"] for a in "xyz"] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(wrenches_from_grf_table(table), wrenches, atol=1e-12)
    walk = shared_data("opensim_gait2354_walk1", "subject01_walk1_grf.mot")
    if walk.is_file():  # the same columns as OpenSim's gait GRF file
        labels = [line for line in walk.read_text().splitlines() if line.startswith("time")][0].split()
        assert labels[1:] == grf_columns()


def test_simulate_cli_stands_on_the_floor(tmp_path, capsys):
    from _cli_probe import refused

    from lbmsk.cli.main import main
    from lbmsk.io.storage_reader import read_storage

    inputs = tmp_path / "zero.sto"
    labels = [f"{name}_moment" for name in COORDINATE_NAMES[6:]]
    inputs.write_text(f"zero\nversion=1\nnRows=2\nnColumns=15\ninDegrees=no\nendheader\ntime\t{chr(9).join(labels)}\n"
                      + "".join(f"{t}" + "\t0" * 14 + "\n" for t in (0, 1)))
    subject = ["--subject", str(REPO / "data" / "examples" / "subject.toml")]
    out = tmp_path / "stand.sto"
    code = main(["simulate", "--level", "torque", "--inputs", str(inputs), *subject, "--t-end", "0.05",
                 "--lock", ",".join(COORDINATE_NAMES[6:]), "--method", "LSODA", "--contact", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    grf = read_storage(tmp_path / "stand_grf.mot")
    from lbmsk.dynamics.ground_reactions import grf_columns

    assert list(grf.column_names) == grf_columns()
    assert "contact_model" in (tmp_path / "stand.sto").read_text()
    col = lambda name: grf.data[:, grf.column_names.index(name)]  # noqa: E731
    vertical = col("ground_force_vy") + col("1_ground_force_vy")
    assert vertical[-1] > 0.5 * 78.0 * 9.80665  # standing on the floor, not in free fall
    refused(capsys, ["track", str(REPO / "data" / "examples" / "squat.mot"), *subject, "--pelvis-shift", "0.01",
                     "--free-floating", "-o", str(tmp_path / "t")], "--pelvis-shift", "--contact")
    refused(capsys, ["track", str(REPO / "data" / "examples" / "squat.mot"), *subject, "--contact", "--free-floating",
                     "-o", str(tmp_path / "t")], "--free-floating", "--contact")
