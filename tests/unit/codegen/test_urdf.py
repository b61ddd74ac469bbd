"""The emitted URDF loads in yourdfpy and Pinocchio and reproduces the directly built model."""

import csv
import re

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from conftest import REPO

from lbmsk.codegen.urdf import PLACEHOLDER_MASS, pinocchio_model_from_urdf_string, urdf_coordinate_order, urdf_string
from lbmsk.model.coordinates import COORDINATE_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.outputs.urdf import write_urdf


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


# Decision 4: right-limb axes; the left limb is a_L = -R_R2L a_R (X and Y flip, Z stays).
_RIGHT_AXES = {"hip_flexion": (0, 0, 1), "hip_adduction": (1, 0, 0), "hip_rotation": (0, 1, 0), "knee_angle": (0, 0, 1),
               "ankle_angle": (0, 0, 1), "ankle_eversion": (-1, 0, 0), "ankle_adduction": (0, 1, 0)}
_DOF = {"hip_flexion": "HFE", "hip_adduction": "HAA", "hip_rotation": "HIER", "knee_angle": "KFE",
        "ankle_angle": "ADPF", "ankle_eversion": "AEI", "ankle_adduction": "AAA"}


def _table4_ranges(column: str) -> dict[tuple[str, str], tuple[float, float]]:
    """(DoF, '+'/'-') -> (theta_max, |omega_max|) read straight from data/joints.csv."""
    with open(REPO / "data" / "joints.csv", newline="", encoding="utf-8") as handle:
        return {(r["dof"], r["direction_sign"]): (float(r[column]), float(r["omega_max_abs_rad_s"]))
                for r in csv.DictReader(handle) if r["joint"] != "Pelvis"}


def test_urdf_round_trip_yourdfpy(emitted):
    """Every number parsed back from the URDF text equals the model's own, exactly (17 digits):
    link masses, COMs and inertias, joint axes, origins and limits, landmark placements."""
    model, path = emitted
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    segments = model.anthropometry.segments
    assert {name for name, link in robot.link_map.items() if link.inertial.mass > PLACEHOLDER_MASS} == set(segments)
    placeholders = {link.inertial.mass for name, link in robot.link_map.items() if name not in segments}
    assert placeholders == {PLACEHOLDER_MASS}  # every other link: MuJoCo and PyBullet need an <inertial>
    for name, segment in segments.items():
        inertial = robot.link_map[name].inertial
        assert inertial.mass == segment.mass, name
        np.testing.assert_array_equal(inertial.origin[:3, 3], segment.com, err_msg=name)
        np.testing.assert_array_equal(inertial.origin[:3, :3], np.eye(3), err_msg=name)
        np.testing.assert_array_equal(inertial.inertia, segment.inertia, err_msg=name)
    ranges = _table4_ranges("theta_max_M_rad")  # the fixture subject is male
    for joint in model.skeleton.joints:
        name = joint.coordinate.name
        parsed = robot.joint_map[name]
        assert (parsed.parent, parsed.child) == (joint.parent, joint.child), name
        assert parsed.type == ("prismatic" if joint.coordinate.translational else "revolute"), name
        np.testing.assert_array_equal(parsed.origin[:3, 3], joint.origin, err_msg=name)
        np.testing.assert_array_equal(parsed.origin[:3, :3], np.eye(3), err_msg=name)
        if joint.coordinate.joint == "pelvis":
            np.testing.assert_array_equal(parsed.axis, joint.coordinate.axis, err_msg=name)
            continue
        stem, side = name.rsplit("_", 1)
        right = np.array(_RIGHT_AXES[stem], dtype=float)
        np.testing.assert_array_equal(parsed.axis, right if side == "r" else -np.diag([1.0, 1.0, -1.0]) @ right, err_msg=name)
        (upper, w_pos), (lower, w_neg) = ranges[(_DOF[stem], "+")], ranges[(_DOF[stem], "-")]
        assert (parsed.limit.lower, parsed.limit.upper, parsed.limit.velocity) == (lower, upper, max(w_pos, w_neg)), name
    # joint origins: the hips at Table 2's HJC, knee and ankle at minus the Table 3 lengths on Y (decision 3)
    np.testing.assert_array_equal(robot.joint_map["hip_flexion_r"].origin[:3, 3], model.anthropometry.hip_joint_centre("r"))
    np.testing.assert_array_equal(robot.joint_map["knee_angle_l"].origin[:3, 3], [0.0, -segments["thigh_l"].length, 0.0])
    np.testing.assert_array_equal(robot.joint_map["ankle_angle_r"].origin[:3, 3], [0.0, -segments["leg_r"].length, 0.0])
    for landmark in model.skeleton.landmarks:
        parsed = robot.joint_map[f"{landmark.name}_joint"]
        assert (parsed.type, parsed.parent) == ("fixed", landmark.parent), landmark.name
        np.testing.assert_array_equal(parsed.origin[:3, 3], landmark.position, err_msg=landmark.name)


def test_urdf_round_trip_pinocchio(emitted):
    """Pinocchio's own URDF parser gives the directly built model's joint placements, axes (as
    motion subspaces), limits and body inertias, joint by joint (matched by name)."""
    model, path = emitted
    direct = model.pin_model
    parsed = pin.buildModelFromUrdf(str(path))
    assert parsed.nq == direct.nq == 20 and parsed.njoints == direct.njoints

    def local_subspaces(m):  # column k: the motion subspace of the joint of v[k], in that joint's frame
        data = m.createData()
        pin.computeJointJacobians(m, data, np.zeros(m.nq))
        return np.hstack([pin.getJointJacobian(m, data, j, pin.LOCAL)[:, m.idx_vs[j]:m.idx_vs[j] + 1]
                          for j in range(1, m.njoints)])[:, np.argsort([m.idx_vs[j] for j in range(1, m.njoints)])]

    subspace_parsed, subspace_direct = local_subspaces(parsed), local_subspaces(direct)
    for jid in range(1, direct.njoints):
        name = direct.names[jid]
        pid = parsed.getJointId(name)
        np.testing.assert_array_equal(parsed.jointPlacements[pid].translation, direct.jointPlacements[jid].translation, err_msg=name)
        np.testing.assert_array_equal(parsed.jointPlacements[pid].rotation, direct.jointPlacements[jid].rotation, err_msg=name)
        # the joint's motion subspace in its own frame: the coordinate's unit axis (linear, angular)
        np.testing.assert_array_equal(subspace_parsed[:, parsed.idx_vs[pid]], subspace_direct[:, direct.idx_vs[jid]], err_msg=name)
        expected = np.concatenate([model.coordinate(name).axis, np.zeros(3)] if model.coordinate(name).translational
                                  else [np.zeros(3), model.coordinate(name).axis])
        np.testing.assert_array_equal(subspace_parsed[:, parsed.idx_vs[pid]], expected, err_msg=name)
        i_parsed, i_direct = parsed.idx_qs[pid], direct.idx_qs[jid]
        assert parsed.lowerPositionLimit[i_parsed] == direct.lowerPositionLimit[i_direct], name
        assert parsed.upperPositionLimit[i_parsed] == direct.upperPositionLimit[i_direct], name
        assert parsed.velocityLimit[parsed.idx_vs[pid]] == direct.velocityLimit[direct.idx_vs[jid]], name
        # equal but for the placeholder inertias (1e-14 kg) of the massless links and landmark frames
        a, b = parsed.inertias[pid], direct.inertias[jid]
        assert a.mass == pytest.approx(b.mass, abs=1e-12), name
        np.testing.assert_allclose(a.lever, b.lever, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(a.inertia, b.inertia, atol=1e-12, err_msg=name)
    assert sum(i.mass for i in parsed.inertias) == pytest.approx(model.total_mass, abs=1e-12)


def test_urdf_text_has_no_nan_and_is_deterministic(male):
    model = build_model(male)
    text = urdf_string(model)
    assert text == urdf_string(build_model(male))
    assert not re.search(r"\b(nan|inf)\b", text.lower())
