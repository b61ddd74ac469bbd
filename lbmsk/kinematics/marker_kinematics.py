"""Model marker positions in ground and their Jacobians with respect to q, from Pinocchio.

A marker k is fixed in segment s_k at ``segment_p_marker[k]`` (m). At configuration q,
``ground_p = ground_R_segment @ segment_p + ground_p_segment`` from Pinocchio's joint placements, and
``d ground_p / d q_j = J_lin[:, j] + J_ang[:, j] x ground_p`` for every joint j that supports s_k, with
(J_lin, J_ang) the columns of Pinocchio's joint Jacobian in the WORLD convention (spatial velocity at
ground's origin) that ``computeJointJacobians`` fills: one C++ call per evaluation, the rest numpy over
all markers at once.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from lbmsk.model.multibody import Model


class MarkerKinematics:
    """Evaluates the markers of (segments, positions) on a model; holds its own Pinocchio data."""

    def __init__(self, model: Model, segments: list[str] | tuple[str, ...], segment_p_markers: np.ndarray):
        self.model = model
        self.pin_model = model.pin_model
        self.pin_data = model.pin_model.createData()
        body_joint = model.body_joint
        self.segment_names = tuple(dict.fromkeys(segments))
        self.joint_ids = [body_joint[name] for name in self.segment_names]
        self.marker_segment = np.array([self.segment_names.index(s) for s in segments], dtype=int)
        self.segment_p_markers = np.asarray(segment_p_markers, dtype=float).reshape(len(segments), 3)
        nv = self.pin_model.nv
        self.support = np.zeros((len(segments), nv))
        for k, name in enumerate(segments):
            for joint_id in self.pin_model.supports[body_joint[name]]:
                if joint_id > 0:
                    self.support[k, self.pin_model.joints[joint_id].idx_v] = 1.0

    @property
    def n_markers(self) -> int:
        return int(self.marker_segment.size)

    def positions(self, q: np.ndarray) -> np.ndarray:
        """(m, 3) marker positions in ground, m."""
        pin.forwardKinematics(self.pin_model, self.pin_data, q)
        return self._positions()

    def _positions(self) -> np.ndarray:
        oMi = self.pin_data.oMi
        homogeneous = np.array([oMi[j].homogeneous for j in self.joint_ids])[self.marker_segment]  # (m, 4, 4)
        return np.einsum("kij,kj->ki", homogeneous[:, :3, :3], self.segment_p_markers) + homogeneous[:, :3, 3]

    def positions_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(m, 3) positions in ground (m) and (m, 3, nv) their derivatives with respect to q."""
        pin.computeJointJacobians(self.pin_model, self.pin_data, q)
        ground_p = self._positions()
        jacobian = self.pin_data.J
        vx, vy, vz, wx, wy, wz = jacobian  # rows of (nv,): linear then angular, WORLD convention
        px, py, pz = (ground_p[:, i:i + 1] for i in range(3))  # (m, 1) each
        columns = np.empty((ground_p.shape[0], 3, jacobian.shape[1]))
        # d p / d q_j = v_j + w_j x p (np.cross is slow for these small arrays)
        columns[:, 0] = vx + wy * pz - wz * py
        columns[:, 1] = vy + wz * px - wx * pz
        columns[:, 2] = vz + wx * py - wy * px
        columns *= self.support[:, None, :]
        return ground_p, columns
