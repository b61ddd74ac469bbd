"""Coordinate mapping (lbmsk.io.motion): names, units, the OpenSim profile, pelvis re-referencing."""

import math

import numpy as np
import pytest

from lbmsk.errors import ArgumentError, CoordinateMappingError, LbmskError, MotionFileError
from lbmsk.io.motion import motion_from_storage, pelvis_rotation_matrices, rereference_pelvis
from lbmsk.io.storage import Storage
from lbmsk.model.motion import Motion
from lbmsk.model.multibody import build_model


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


def _storage(names, data, in_degrees=True):
    data = np.asarray(data, dtype=float)
    return Storage(path=None, name="t", column_names=tuple(names), time=np.arange(data.shape[0]) * 0.01, data=data,
                   in_degrees=in_degrees, header={}, source_labels=tuple(names))


def test_degrees_converted_once_translations_untouched(model):
    names = list(model.coordinate_names)
    row = np.arange(20, dtype=float) + 1.0
    motion = motion_from_storage(_storage(names, [row, row, row]), model)
    np.testing.assert_allclose(motion.q[0, :3], row[:3])  # m stay m
    np.testing.assert_allclose(motion.q[0, 3:], np.radians(row[3:]))


def test_missing_unit_is_an_error_unless_given(model):
    names = list(model.coordinate_names)
    storage = _storage(names, np.zeros((3, 20)), in_degrees=None)
    with pytest.raises(MotionFileError, match="--units"):
        motion_from_storage(storage, model)
    motion_from_storage(storage, model, in_degrees=False)


def test_opensim_profile_maps_subtalar_and_ignores_extras(model):
    names = [n for n in model.coordinate_names if not n.startswith(("ankle_eversion", "ankle_adduction"))]
    names += ["subtalar_angle_r", "subtalar_angle_l", "mtp_angle_r", "lumbar_extension"]
    data = np.zeros((3, len(names)))
    data[:, names.index("subtalar_angle_r")] = 10.0  # degrees of inversion
    with pytest.raises(CoordinateMappingError, match="ankle_eversion_r"):
        motion_from_storage(_storage(names, data), model)
    motion = motion_from_storage(_storage(names, data), model, profile="opensim", source_hip_offset=[0, 0, 0.08])
    assert motion.q[0, model.q_index["ankle_eversion_r"]] == pytest.approx(-math.radians(10.0))
    assert motion.q[0, model.q_index["ankle_adduction_r"]] == 0.0
    assert any("mtp_angle_r" in note and "lumbar_extension" in note for note in motion.notes)


def test_pelvis_rereferencing_aligns_hip_centres(model):
    rng = np.random.default_rng(1)
    q = np.zeros((5, 20))
    q[:, :3] = rng.normal(size=(5, 3))
    q[:, 3:6] = rng.uniform(-0.5, 0.5, (5, 3))
    hip_source = np.array([-0.07, -0.066, 0.0835])
    hip_ours = model.anthropometry.hip_joint_centre("r")
    moved = rereference_pelvis(q, hip_source, hip_ours)
    rotations = pelvis_rotation_matrices(q[:, 3], q[:, 4], q[:, 5])
    mid_source = q[:, :3] + rotations @ np.array([hip_source[0], hip_source[1], 0.0])
    q_ours = q.copy()
    q_ours[:, :3] = moved
    for k in range(5):  # the mid-point of our two hip joint centres, by forward kinematics
        mid_ours = 0.5 * (model.frame_position("r_HJC", q_ours[k]) + model.frame_position("l_HJC", q_ours[k]))
        np.testing.assert_allclose(mid_ours, mid_source[k], atol=1e-12)


def test_pelvis_rotation_matches_the_model(model):
    q = np.zeros(20)
    q[3:6] = [0.3, -0.2, 0.4]
    expected = model.frame_placement("pelvis", q).rotation
    np.testing.assert_allclose(pelvis_rotation_matrices(*(np.array([v]) for v in q[3:6]))[0], expected, atol=1e-12)


def test_nonfinite_hip_offset_rejected(model):
    storage = _storage(list(model.coordinate_names), np.zeros((3, 20)))
    with pytest.raises(LbmskError, match="finite"):
        motion_from_storage(storage, model, source_hip_offset=[float("nan"), 0, 0])


def test_motion_lumbar_is_validated_like_q():
    time, q = np.arange(4) * 0.01, np.zeros((4, 20))
    assert Motion(time, q).lumbar is None  # no lumbar data by default
    good = Motion(time, q, lumbar=[[0.1, -0.05, 0.02]] * 4)
    assert good.lumbar.shape == (4, 3) and good.lumbar.dtype == float
    with pytest.raises(ArgumentError, match=r"motion lumbar: has shape \(4, 2\), expected \(4, 3\)"):
        Motion(time, q, lumbar=np.zeros((4, 2)))
    bad = np.zeros((4, 3))
    bad[2, 1] = np.inf
    with pytest.raises(ArgumentError, match="motion lumbar: inf for lumbar_bending at frame 2"):
        Motion(time, q, lumbar=bad)
    with pytest.raises(ArgumentError, match="motion lumbar: must be an array of numbers"):
        Motion(time, q, lumbar=[["a", "b", "c"]] * 4)


def test_lumbar_columns_read_with_the_upper_body_reported_without(model, male):
    import dataclasses

    upper = build_model(dataclasses.replace(male, upper_body=True))
    names = [*model.coordinate_names, "lumbar_extension", "lumbar_bending", "lumbar_rotation"]
    rows = np.zeros((3, 23))
    rows[:, 1] = 0.95
    rows[:, 20:] = [-19.0, 4.0, 2.5]  # degrees
    motion = motion_from_storage(_storage(names, rows), upper)
    np.testing.assert_allclose(motion.lumbar, np.radians(rows[:, 20:]), rtol=0, atol=1e-15)
    assert motion.lumbar_origin.startswith("motion columns")
    assert not any(note.startswith("ignored columns") for note in motion.notes)
    paper = motion_from_storage(_storage(names, rows), model)
    assert paper.lumbar is None
    assert any("lumbar_extension, lumbar_bending, lumbar_rotation ignored: the model has no upper body" in n for n in paper.notes)
    np.testing.assert_array_equal(paper.q, motion.q)  # the 20 coordinates do not depend on it
    partial = motion_from_storage(_storage(names[:21], rows[:, :21]), upper)
    np.testing.assert_allclose(partial.lumbar[:, 1:], 0.0)
    assert any("absent, set to 0: lumbar_bending, lumbar_rotation" in n for n in partial.notes)
    wild = rows.copy()
    wild[1, 21] = 500.0
    with pytest.raises(MotionFileError, match="lumbar_bending = 500 deg at frame 1"):
        motion_from_storage(_storage(names, wild), upper)
