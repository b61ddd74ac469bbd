"""The optional upper body (head, arms and trunk, Dumas 2007) and the bundled example that uses it."""

import dataclasses
import warnings

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from conftest import REPO

import lbmsk
from lbmsk import Subject
from lbmsk.codegen.urdf import pinocchio_model_from_urdf_string, urdf_coordinate_order, urdf_string
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.outputs.urdf import write_urdf

G = 9.80665
EXAMPLE = REPO / "data" / "examples"


def _with_hat(subject: Subject) -> Subject:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return dataclasses.replace(subject, upper_body=True)


@pytest.fixture(scope="module")
def pair(male):
    return build_model(male), build_model(_with_hat(male))


def test_total_mass_is_body_mass_only_with_the_upper_body(male, female):
    for subject, fraction in ((male, 0.508), (female, 0.548)):
        without, with_hat = build_model(subject), build_model(_with_hat(subject))
        assert without.total_mass == pytest.approx(fraction * subject.mass, rel=1e-12)
        assert with_hat.total_mass == pytest.approx(subject.mass, rel=1e-12)
        assert with_hat.anthropometry.total_mass == pytest.approx(subject.mass, rel=1e-12)
        assert with_hat.anthropometry.upper_body.mass == pytest.approx((1 - fraction) * subject.mass, rel=1e-12)


def test_hat_com_by_hand_from_the_dumas_rows(pair, male):
    """Male rows of data/upper_body.csv (Dumas 2007: torso, head_neck, arm, forearm, hand), neutral standing."""
    k = male.height / 1.770  # Dumas' mean male stature, 1770 mm
    lt, lh, la, lf, lhd = 0.477 * k, 0.244 * k, 0.271 * k, 0.283 * k, 0.080 * k
    torso = np.array([-0.036 * lt, lt - 0.420 * lt, -0.002 * lt])
    head = np.array([-0.062 * lh, lt + 0.555 * lh, 0.001 * lh])
    sjc = np.array([0.021 * k, lt - 0.073 * k, 0.209 * k])
    arm = sjc + np.array([0.017 * la, -0.452 * la, -0.026 * la])
    ejc = sjc - np.array([0.0, la, 0.0])
    forearm = ejc + np.array([0.010 * lf, -0.417 * lf, 0.014 * lf])
    wjc = ejc - np.array([0.0, lf, 0.0])
    hand = wjc + np.array([0.082 * lhd, -0.839 * lhd, 0.074 * lhd])
    mirror = np.array([1.0, 1.0, -1.0])
    weighted = 33.3 * torso + 6.7 * head
    for c, pct in ((arm, 2.4), (forearm, 1.7), (hand, 0.6)):
        weighted = weighted + pct * c + pct * mirror * c
    expected = weighted / (33.3 + 6.7 + 2 * (2.4 + 1.7 + 0.6))
    _, model = pair
    hat = model.anthropometry.upper_body
    np.testing.assert_allclose(hat.com, expected, atol=1e-12)
    # above the LJC, close to it in the anterior-posterior and lateral directions
    assert 0.25 < hat.com[1] < 0.35 and abs(hat.com[0]) < 0.02 and abs(hat.com[2]) < 0.005
    np.testing.assert_allclose(model.frame_position("HAT_COM", model.neutral()), expected, atol=1e-12)
    # the whole-body COM at the neutral pose: the 7 segments and the HAT
    without, _ = pair
    whole = (without.total_mass * without.com_position(without.neutral()) + hat.mass * expected) / male.mass
    np.testing.assert_allclose(model.com_position(model.neutral()), whole, atol=1e-12)


def test_mass_matrix_spd_and_the_parallel_axis_increment(pair):
    without, model = pair
    hat = model.anthropometry.upper_body
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.uniform(-1, 1, 20)
        M = model.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, atol=0)
        assert np.linalg.eigvalsh(M).min() > 0
    # at q = 0 the pelvis translations see the HAT as a point mass; the tilt (about Z at the LJC) its
    # inertia about the LJC: I_zz + m (x^2 + y^2)
    dM = model.mass_matrix(model.neutral()) - without.mass_matrix(without.neutral())
    np.testing.assert_allclose(dM[:3, :3], hat.mass * np.eye(3), atol=1e-12)
    x, y, _ = hat.com
    assert dM[3, 3] == pytest.approx(hat.inertia[2, 2] + hat.mass * (x**2 + y**2), rel=1e-12)
    np.testing.assert_allclose(dM[6:, 6:], 0.0, atol=1e-12)  # the legs do not carry it


def test_at_rest_pelvis_carries_the_whole_body_weight(pair, male):
    without, model = pair
    q = model.neutral()
    tau = model.rnea(q, np.zeros(20), np.zeros(20))
    assert tau[1] == pytest.approx(male.mass * G, rel=1e-12)
    com = model.com_position(q)
    assert tau[3] == pytest.approx(male.mass * G * com[0], rel=1e-9)  # tilt moment of the weight about the LJC
    assert without.rnea(q, np.zeros(20), np.zeros(20))[1] == pytest.approx(without.total_mass * G, rel=1e-12)


def test_urdf_round_trip_with_the_upper_body(tmp_path, pair):
    _, model = pair
    path = write_urdf(model, tmp_path / "hat.urdf")
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    assert robot.validate() and "upper_body" in robot.link_map and "HAT_COM" in robot.link_map
    masses = sum(link.inertial.mass for link in robot.link_map.values() if link.inertial is not None)
    assert masses == pytest.approx(model.total_mass, rel=1e-12)
    from_urdf = pinocchio_model_from_urdf_string(path.read_text())
    order = urdf_coordinate_order(from_urdf)
    data = from_urdf.createData()
    rng = np.random.default_rng(12)
    for _ in range(20):
        q, v, a = rng.uniform(-1, 1, (3, 20))
        M = pin.crba(from_urdf, data, q[order])
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(M, model.mass_matrix(q)[np.ix_(order, order)], atol=1e-12)
        tau = pin.rnea(from_urdf, data, q[order], v[order], a[order])
        np.testing.assert_allclose(tau, model.rnea(q, v, a)[order], atol=1e-12 * np.abs(tau).max())
        fid = from_urdf.getFrameId("upper_body")
        pin.framesForwardKinematics(from_urdf, data, q[order])
        np.testing.assert_allclose(data.oMf[fid].translation, model.frame_position("upper_body", q), atol=1e-12)


def test_symbolic_model_carries_the_upper_body(pair):
    pytest.importorskip("casadi")
    from lbmsk.codegen.symbolic import symbolic_model

    without, model = pair
    sym = symbolic_model(model)
    rng = np.random.default_rng(13)
    for _ in range(5):
        q, v, a = rng.uniform(-1, 1, (3, 20))
        tau = sym.inverse_dynamics(q, v, a).full().ravel()
        np.testing.assert_allclose(tau, model.rnea(q, v, a), rtol=1e-9, atol=1e-9)
        assert np.abs(tau - without.rnea(q, v, a)).max() > 10.0  # the HAT matters


def test_without_the_flag_nothing_of_the_upper_body(pair, male):
    without, _ = pair
    assert without.anthropometry.upper_body is None and not without.skeleton.fixed_bodies
    assert "upper_body" not in urdf_string(without) and "HAT_COM" not in urdf_string(without)
    assert "upper_body" not in male.to_toml()


# -- the bundled example -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def example():
    subject = Subject.from_toml(EXAMPLE / "subject.toml")
    model = build_model(subject)
    identified = lbmsk.inverse_dynamics(model, read_motion(EXAMPLE / "squat.mot", model),
                                        read_external_loads(EXAMPLE / "squat_loads.xml"), lowpass=6.0)
    return subject, model, identified


def test_example_subject_carries_the_upper_body(example):
    subject, model, _ = example
    assert subject.upper_body and model.total_mass == pytest.approx(subject.mass, rel=1e-12)


def test_example_grf_carry_the_whole_body_with_the_cop_under_the_foot(example):
    from lbmsk.io.storage_reader import read_storage

    subject, model, identified = example
    grf = read_storage(EXAMPLE / "squat_grf.mot")
    c = {name: grf.column(name) for name in grf.column_names}
    force_y = c["ground_force_vy"] + c["1_ground_force_vy"]
    assert force_y.mean() == pytest.approx(subject.mass * G, rel=0.01)  # starts and ends at rest
    # centre of pressure of both feet: the sagittal moment about the ground origin over the vertical force
    moment_z = sum(c[f"{p}ground_force_px"] * c[f"{p}ground_force_vy"] - c[f"{p}ground_force_py"] * c[f"{p}ground_force_vx"]
                   + c[f"{p}ground_torque_z"] for p in ("", "1_"))
    cop_x = moment_z / force_y
    heel = max(model.frame_position(f"{s}_CAL", q)[0] for q in identified.q for s in "rl")
    toe = min(model.frame_position(f"{s}_{mh}", q)[0] for q in identified.q for s in "rl" for mh in ("MHI", "MHV"))
    assert heel < cop_x.min() and cop_x.max() < toe, (heel, cop_x.min(), cop_x.max(), toe)


def test_example_angles_inside_the_range_of_motion(example):
    _, model, identified = example
    lower, upper = model.pin_model.lowerPositionLimit[6:], model.pin_model.upperPositionLimit[6:]
    assert np.all(identified.q[:, 6:] > lower) and np.all(identified.q[:, 6:] < upper)


def test_example_static_optimisation_needs_no_reserve(example):
    subject, model, identified = example
    assert np.abs(identified.pelvis_residuals[:, :3]).max() < 0.005 * subject.mass * G
    result = lbmsk.static_optimization(mtg_parameters(subject), identified.time, identified.q, identified.qd,
                                       identified.generalized_forces)
    assert result.activations.max() < 1.0
    assert np.abs(result.reserves).max() <= 1e-9
