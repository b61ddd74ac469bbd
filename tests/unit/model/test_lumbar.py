"""The lumbar joint's rotation sequence against scipy's intrinsic Euler angles and a finite difference."""

import numpy as np
from scipy.spatial.transform import Rotation

from lbmsk.model.lumbar import lumbar_angles, lumbar_joint_axes, pelvis_R_upper_body

ANGLES = np.array([[-0.33, 0.09, -0.1], [0.2, -0.4, 0.7], [0.0, 0.0, 0.0]])


def test_sequence_is_intrinsic_z_x_y():
    # scipy's upper-case sequence is intrinsic (body-fixed), OpenSim's CustomJoint order for 'back'
    expected = Rotation.from_euler("ZXY", ANGLES).as_matrix()
    assert np.allclose(pelvis_R_upper_body(ANGLES), expected, atol=1e-14)


def test_angles_invert_the_rotation():
    assert np.allclose(lumbar_angles(pelvis_R_upper_body(ANGLES)), ANGLES, atol=1e-12)


def test_axes_give_the_angular_velocity():
    rates = np.array([0.7, -1.3, 2.1])
    h = 1e-6
    for angles in ANGLES:
        r0 = pelvis_R_upper_body(angles - h * rates)
        r1 = pelvis_R_upper_body(angles + h * rates)
        omega_hat = (r1 - r0) / (2 * h) @ pelvis_R_upper_body(angles).T  # [w]x in the pelvis frame
        omega = np.array([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]])
        assert np.allclose(lumbar_joint_axes(angles) @ rates, omega, atol=1e-8)
