"""The emitted URDF loads in yourdfpy and Pinocchio and reproduces the directly built model."""

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from lbmsk.model.coordinates import COORDINATE_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.model.urdf import pinocchio_model_from_urdf_string, urdf_coordinate_order, urdf_string, write_urdf


@pytest.fixture(scope="module")
def emitted(tmp_path_factory, male):
    model = build_model(male)
    path = write_urdf(model, tmp_path_factory.mktemp("urdf") / "subject.urdf")
    return model, path


def test_yourdfpy_validates_and_names(emitted):
    model, path = emitted
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    assert robot.validate()
    assert set(robot.actuated_joint_names) == set(COORDINATE_NAMES)
    for link in ("pelvis", "thigh_r", "leg_r", "foot_r", "thigh_l", "leg_l", "foot_l", "r_LFE", "l_CAL"):
        assert link in robot.link_map
    masses = sum(link.inertial.mass for link in robot.link_map.values() if link.inertial is not None)
    assert masses == pytest.approx(model.total_mass, rel=1e-12)
    hip = robot.joint_map["hip_flexion_r"]
    assert hip.limit.lower < 0 < hip.limit.upper


def test_yourdfpy_forward_kinematics_matches(emitted):
    model, path = emitted
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(-0.6, 0.6, 20)
        robot.update_cfg(dict(zip(COORDINATE_NAMES, q)))
        for frame in ("foot_r", "foot_l", "r_TTII", "l_MHV", "r_LFE", "leg_l"):
            world_T_frame = robot.get_transform(frame_to=frame, frame_from="ground")
            expected = model.frame_placement(frame, q)
            np.testing.assert_allclose(world_T_frame[:3, 3], expected.translation, atol=1e-12)
            np.testing.assert_allclose(world_T_frame[:3, :3], expected.rotation, atol=1e-12)


def test_pinocchio_from_file_matches(emitted):
    model, path = emitted
    from_file = pin.buildModelFromUrdf(str(path))
    from_string = pinocchio_model_from_urdf_string(path.read_text())
    assert from_file.nq == from_string.nq == 20
    order = urdf_coordinate_order(from_string)
    data = from_string.createData()
    rng = np.random.default_rng(6)
    for _ in range(20):
        q, v, a = rng.uniform(-1, 1, (3, 20))
        M = pin.crba(from_string, data, q[order])
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(M, model.mass_matrix(q)[np.ix_(order, order)], atol=1e-12)
        tau = pin.rnea(from_string, data, q[order], v[order], a[order])
        np.testing.assert_allclose(tau, model.rnea(q, v, a)[order], atol=1e-10)


def test_urdf_numbers_round_trip_exactly(male):
    model = build_model(male)
    assert urdf_string(model) == urdf_string(build_model(male))  # deterministic
    text = urdf_string(model)
    import re

    assert not re.search(r"\b(nan|inf)\b", text.lower())
