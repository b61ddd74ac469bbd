"""The .osim reader (lbmsk.io.osim_model): OpenSim 4 and OpenSim 3 joint formats give the same
tree, posed as the closed form ground_R_child = R_F Rz(q) R_M^T, p = p_F - ground_R_child p_M;
PinJoint and MultiplierFunction read; bad files refused naming the file and the element."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lbmsk.errors import MotionFileError
from lbmsk.io.osim_model import read_osim_model
from lbmsk.model.source_model import axis_rotations, body_fixed_xyz

PARENT_ORIENTATION = (0.1, -0.2, 0.3)
CHILD_ORIENTATION = (-0.05, 0.15, 0.02)
PARENT_LOCATION = (-0.07, -0.066, 0.083)
CHILD_LOCATION = (0.01, 0.02, -0.03)

V4 = f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><Model name="tiny">
 <BodySet><objects><Body name="pelvis"><mass>10</mass></Body><Body name="femur_r"><mass>8</mass></Body></objects></BodySet>
 <JointSet><objects>
  <CustomJoint name="hip_r">
   <socket_parent_frame>pelvis_offset</socket_parent_frame><socket_child_frame>femur_r_offset</socket_child_frame>
   <coordinates><Coordinate name="hip_flexion_r"><default_value>0</default_value><range>-1 2</range></Coordinate></coordinates>
   <frames>
    <PhysicalOffsetFrame name="pelvis_offset"><socket_parent>/bodyset/pelvis</socket_parent>
     <translation>{' '.join(map(str, PARENT_LOCATION))}</translation><orientation>{' '.join(map(str, PARENT_ORIENTATION))}</orientation></PhysicalOffsetFrame>
    <PhysicalOffsetFrame name="femur_r_offset"><socket_parent>/bodyset/femur_r</socket_parent>
     <translation>{' '.join(map(str, CHILD_LOCATION))}</translation><orientation>{' '.join(map(str, CHILD_ORIENTATION))}</orientation></PhysicalOffsetFrame>
   </frames>
   <SpatialTransform>
    <TransformAxis name="rotation1"><coordinates>hip_flexion_r</coordinates><axis>0 0 2</axis>
     <MultiplierFunction name="function">
      <function><LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction></function>
      <scale>1</scale></MultiplierFunction></TransformAxis>
    <TransformAxis name="rotation2"><coordinates></coordinates><axis>1 0 0</axis><Constant name="function"><value>0</value></Constant></TransformAxis>
   </SpatialTransform>
  </CustomJoint>
  <PinJoint name="ground_pelvis"><socket_parent_frame>/ground</socket_parent_frame><socket_child_frame>/bodyset/pelvis</socket_child_frame>
   <coordinates><Coordinate name="pelvis_tilt"><default_value>0</default_value></Coordinate></coordinates></PinJoint>
 </objects></JointSet>
</Model></OpenSimDocument>
"""

V3 = f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="20302"><Model name="tiny3">
 <BodySet><objects>
  <Body name="ground"/>
  <Body name="pelvis"><mass>10</mass><Joint><PinJoint name="ground_pelvis"><parent_body>ground</parent_body>
   <CoordinateSet><objects><Coordinate name="pelvis_tilt"><motion_type>rotational</motion_type></Coordinate></objects></CoordinateSet>
  </PinJoint></Joint></Body>
  <Body name="femur_r"><mass>8</mass><Joint><CustomJoint name="hip_r"><parent_body>pelvis</parent_body>
   <location_in_parent>{' '.join(map(str, PARENT_LOCATION))}</location_in_parent>
   <orientation_in_parent>{' '.join(map(str, PARENT_ORIENTATION))}</orientation_in_parent>
   <location>{' '.join(map(str, CHILD_LOCATION))}</location><orientation>{' '.join(map(str, CHILD_ORIENTATION))}</orientation>
   <CoordinateSet><objects><Coordinate name="hip_flexion_r"><motion_type>rotational</motion_type><range>-1 2</range></Coordinate></objects></CoordinateSet>
   <SpatialTransform>
    <TransformAxis name="rotation1"><coordinates>hip_flexion_r</coordinates><axis>0 0 1</axis>
     <function><SimmSpline><x>-2 0 1 2</x><y>-2 0 1 2</y></SimmSpline></function></TransformAxis>
   </SpatialTransform>
  </CustomJoint></Joint></Body>
 </objects></BodySet>
</Model></OpenSimDocument>
"""


def _closed_form(tilt: float, flexion: float) -> tuple[np.ndarray, np.ndarray]:
    z = np.array([0.0, 0.0, 1.0])
    pelvis = axis_rotations(z, np.array([tilt]))[0]
    F, M = body_fixed_xyz(np.array(PARENT_ORIENTATION)), body_fixed_xyz(np.array(CHILD_ORIENTATION))
    R = pelvis @ F @ axis_rotations(z, np.array([flexion]))[0] @ M.T
    return R, pelvis @ np.array(PARENT_LOCATION) - R @ np.array(CHILD_LOCATION)


@pytest.mark.parametrize("text", [V4, V3], ids=["opensim4", "opensim3"])
def test_both_formats_pose_as_the_closed_form(tmp_path, text):
    path = tmp_path / "tiny.osim"
    path.write_text(text)
    source = read_osim_model(path)
    assert source.joints["femur_r"].parent == "pelvis" and source.coordinates["hip_flexion_r"].rotational
    assert source.coordinates["hip_flexion_r"].upper == 2.0
    tilt, flexion = np.array([0.2, -0.4]), np.array([0.7, 1.3])
    posed = source.pose({"pelvis_tilt": tilt, "hip_flexion_r": flexion}, ["femur_r"], 2)
    for k in range(2):
        R, p = _closed_form(tilt[k], flexion[k])
        np.testing.assert_allclose(posed["femur_r"][0][k], R, atol=1e-12)
        np.testing.assert_allclose(posed["femur_r"][1][k], p, atol=1e-12)
    # orientation is body-fixed X-Y-Z: a space-fixed reading would differ by more than a degree
    space_fixed = axis_rotations(np.eye(3)[2], np.array([0.3]))[0] @ axis_rotations(np.eye(3)[1], np.array([-0.2]))[0] @ \
        axis_rotations(np.eye(3)[0], np.array([0.1]))[0]
    angle = math.degrees(math.acos((np.trace(space_fixed.T @ body_fixed_xyz(np.array(PARENT_ORIENTATION))) - 1) / 2))
    assert angle > 1.0


def test_bad_files_are_refused_naming_file_and_element(tmp_path):
    with pytest.raises(MotionFileError, match="not found"):
        read_osim_model(tmp_path / "absent.osim")
    broken = tmp_path / "broken.osim"
    broken.write_text(V4.replace("<axis>0 0 2</axis>", "<axis>0 0 x</axis>"))
    with pytest.raises(MotionFileError, match=r"broken\.osim.*hip_r rotation1 axis"):
        read_osim_model(broken)
    unknown = tmp_path / "unknown.osim"
    unknown.write_text(V4.replace("<Constant name=\"function\"><value>0</value></Constant>",
                                  "<StepFunction name=\"function\"/>"))
    with pytest.raises(MotionFileError, match=r"unknown\.osim.*hip_r rotation2 has no function"):
        read_osim_model(unknown)
    nothing = tmp_path / "nothing.osim"
    nothing.write_text("<OpenSimDocument><Model name='x'/></OpenSimDocument>")
    with pytest.raises(MotionFileError, match="no joints"):
        read_osim_model(nothing)


def test_body_inertial_parameters_read_in_both_formats(tmp_path):
    """SourceModel.bodies: mass, mass centre and inertia (OpenSim 4's six numbers xx yy zz xy xz yz, OpenSim
    3's inertia_xx ... elements) into a symmetric matrix; a malformed inertia refused naming the body."""
    v4 = V4.replace('<Body name="femur_r"><mass>8</mass></Body>',
                    '<Body name="femur_r"><mass>8</mass><mass_center>0 -0.17 0</mass_center>'
                    '<inertia>0.1 0.02 0.11 0.001 -0.002 0.003</inertia></Body>')
    v3 = V3.replace('<Body name="femur_r"><mass>8</mass>',
                    '<Body name="femur_r"><mass>8</mass><mass_center>0 -0.17 0</mass_center><inertia_xx>0.1</inertia_xx>'
                    '<inertia_yy>0.02</inertia_yy><inertia_zz>0.11</inertia_zz><inertia_xy>0.001</inertia_xy>'
                    '<inertia_xz>-0.002</inertia_xz><inertia_yz>0.003</inertia_yz>')
    expected = np.array([[0.1, 0.001, -0.002], [0.001, 0.02, 0.003], [-0.002, 0.003, 0.11]])
    for name, text in (("v4", v4), ("v3", v3)):
        path = tmp_path / f"{name}.osim"
        path.write_text(text)
        bodies = read_osim_model(path).bodies
        assert bodies["pelvis"].mass == 10.0 and not bodies["pelvis"].inertia.any()
        assert bodies["femur_r"].mass == 8.0
        np.testing.assert_array_equal(bodies["femur_r"].com, [0.0, -0.17, 0.0])
        np.testing.assert_array_equal(bodies["femur_r"].inertia, expected)
    bad = tmp_path / "bad.osim"
    bad.write_text(v4.replace("<inertia>0.1 0.02 0.11 0.001 -0.002 0.003</inertia>", "<inertia>0.1 0.02</inertia>"))
    with pytest.raises(MotionFileError, match=r"bad\.osim.*body femur_r inertia"):
        read_osim_model(bad)
