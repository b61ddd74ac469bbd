"""The lumbar joint: three rotations of the upper body (head, arms and trunk) relative to the pelvis.

The joint sits at the lumbar joint centre (LJC), which is the pelvis frame's origin
(:mod:`lbmsk.model.upper_body`). Its coordinates, names, axes and order are OpenSim's ``back`` joint
of Gait2354/Gait2392 (a body-fixed Z-X-Y sequence, the order of the pelvis rotations, decision 2):

    pelvis_R_upper_body = Rz(lumbar_extension) @ Rx(lumbar_bending) @ Ry(lumbar_rotation)

in the ISB pelvis frame (X anterior, Y superior, Z right), so that with every angle zero the upper body
stands as :mod:`lbmsk.model.upper_body` builds it (neutral standing, its axes those of the pelvis).
Signs follow the right-hand rule about those axes: + extension leans the trunk back, + bending tips it
to the right, + rotation turns its front to the left. Angles in rad.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from lbmsk.model.rotations import zxy_angles, zxy_factors, zxy_matrix

if TYPE_CHECKING:
    import numpy as np

LUMBAR_COORDINATE_NAMES: tuple[str, str, str] = ("lumbar_extension", "lumbar_bending", "lumbar_rotation")
# Unit axis of each rotation in the frame it turns about (the pelvis frame for the first), in order.
LUMBAR_AXES: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))


def pelvis_R_upper_body(angles: np.ndarray) -> np.ndarray:
    """(..., 3, 3): the upper body's orientation in the pelvis frame for lumbar ``angles`` (..., 3) rad,
    columns (extension, bending, rotation)."""
    return zxy_matrix(angles)


def lumbar_joint_axes(angles: np.ndarray) -> np.ndarray:
    """(..., 3, 3): column i is rotation i's unit axis in the pelvis frame at ``angles`` (..., 3) rad, so
    that the upper body's angular velocity relative to the pelvis, in the pelvis frame, is
    ``lumbar_joint_axes(angles) @ angle_rates`` (rad/s), and the generalized force of rotation i is that
    axis dotted with the moment (N*m, pelvis frame) the joint transmits."""
    import numpy as np

    rz, rx, _ = zxy_factors(angles)
    shape = np.asarray(angles).shape[:-1]
    e_z = np.broadcast_to(np.array(LUMBAR_AXES[0]), shape + (3,))
    e_x = rz @ np.array(LUMBAR_AXES[1])
    e_y = (rz @ rx) @ np.array(LUMBAR_AXES[2])
    return np.stack([e_z, e_x, e_y], -1)


def lumbar_angles(pelvis_R_upper_body_matrix: np.ndarray) -> np.ndarray:
    """(..., 3) rad: the lumbar angles (extension, bending, rotation) of an upper-body orientation in the
    pelvis frame (..., 3, 3); bending in [-pi/2, pi/2] (the sequence's singular at +-90 deg, which no
    trunk reaches)."""
    return zxy_angles(pelvis_R_upper_body_matrix)
