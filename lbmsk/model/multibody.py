"""The Pinocchio model of a subject, wrapped with its coordinate maps (a configuration object).

q: the 20 coordinates in :data:`lbmsk.model.coordinates.COORDINATE_NAMES` order (m for pelvis_t*, rad
otherwise); v = dq/dt, a = d2q/dt2 in the same order (nq == nv, every joint is 1-DoF). Generalized
forces: N for pelvis_t*, N*m otherwise. Gravity (0, -9.80665, 0) m/s^2 in ground (ISB, Y up).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from lbmsk.errors import ArgumentError
from lbmsk.model.anthropometry import Anthropometry, anthropometry
from lbmsk.model.coordinates import BY_NAME, COORDINATE_NAMES, COORDINATES, Coordinate
from lbmsk.model.skeleton import GROUND, Skeleton, build_skeleton
from lbmsk.model.subject import Subject

MAX_THREADS = 8  # for Pinocchio's parallel algorithms

_AXIS_JOINTS: dict[tuple[bool, tuple[float, ...]], Any] = {
    (False, (1.0, 0.0, 0.0)): pin.JointModelRX,
    (False, (0.0, 1.0, 0.0)): pin.JointModelRY,
    (False, (0.0, 0.0, 1.0)): pin.JointModelRZ,
    (True, (1.0, 0.0, 0.0)): pin.JointModelPX,
    (True, (0.0, 1.0, 0.0)): pin.JointModelPY,
    (True, (0.0, 0.0, 1.0)): pin.JointModelPZ,
}


def _joint_model(coord: Coordinate) -> pin.JointModel:
    aligned = _AXIS_JOINTS.get((coord.translational, tuple(float(x) for x in coord.axis)))
    if aligned is not None:
        return aligned()
    axis = np.array(coord.axis, dtype=float)
    return pin.JointModelPrismaticUnaligned(axis) if coord.translational else pin.JointModelRevoluteUnaligned(axis)


def pinocchio_model_from_skeleton(skeleton: Skeleton) -> pin.Model:
    """Build the Pinocchio model directly (no URDF file): joints named after the coordinates,
    body frames named after the links, landmark frames as operational frames."""
    model = pin.Model()
    model.name = "lbmsk"
    model.gravity = pin.Motion(skeleton.gravity, np.zeros(3))
    links = {link.name: link for link in skeleton.links}
    joint_of_link = {GROUND: 0}
    frame_of_link = {GROUND: model.addFrame(pin.Frame(GROUND, 0, 0, pin.SE3.Identity(), pin.FrameType.BODY))}
    for joint in skeleton.joints:
        parent_joint = joint_of_link[joint.parent]
        placement = pin.SE3(np.eye(3), joint.origin)
        # The parent link may itself sit at an offset from its joint (never here: links sit at their joint).
        jid = model.addJoint(parent_joint, _joint_model(joint.coordinate), placement, joint.coordinate.name,
                             np.array([0.0]), np.array([joint.velocity]),
                             np.array([joint.lower]), np.array([joint.upper]))
        link = links[joint.child]
        model.appendBodyToJoint(jid, pin.Inertia(link.mass, link.com, link.inertia), pin.SE3.Identity())
        joint_of_link[link.name] = jid
        frame_of_link[link.name] = model.addBodyFrame(link.name, jid, pin.SE3.Identity(), frame_of_link[joint.parent])
    for body in skeleton.fixed_bodies:
        # inertia already merged into the parent link: only the frame (as Pinocchio's URDF parser makes it)
        jid = joint_of_link[body.parent]
        frame_of_link[body.link.name] = model.addBodyFrame(body.link.name, jid, pin.SE3(np.eye(3), body.origin),
                                                           frame_of_link[body.parent])
        joint_of_link[body.link.name] = jid
    for landmark in skeleton.landmarks:
        jid = joint_of_link[landmark.parent]
        model.addFrame(pin.Frame(landmark.name, jid, frame_of_link[landmark.parent],
                                 pin.SE3(np.eye(3), landmark.position), pin.FrameType.OP_FRAME))
    return model


@dataclasses.dataclass
class Model:
    """A subject's model: the Pinocchio model and data plus name maps.

    ``coordinates[i]`` describes q[i]; ``q_index['knee_angle_r']`` is its index in q and v;
    ``body_joint['foot_r']`` the Pinocchio joint that carries a body (for external forces).
    """

    subject: Subject
    anthropometry: Anthropometry
    skeleton: Skeleton
    pin_model: pin.Model
    pin_data: pin.Data

    coordinates: tuple[Coordinate, ...] = COORDINATES
    coordinate_names: tuple[str, ...] = COORDINATE_NAMES
    _pool: tuple[int, pin.ModelPool] | None = dataclasses.field(default=None, init=False, repr=False, compare=False)

    @property
    def nq(self) -> int:
        return self.pin_model.nq

    @property
    def q_index(self) -> dict[str, int]:
        return {c.name: c.index for c in self.coordinates}

    def coordinate(self, name: str) -> Coordinate:
        return BY_NAME[name]

    @property
    def body_joint(self) -> dict[str, int]:
        """Link name -> id of the Pinocchio joint that moves it."""
        return {j.child: self.pin_model.getJointId(j.coordinate.name) for j in self.skeleton.joints}

    @property
    def total_mass(self) -> float:
        """kg, the sum of the 7 segments (50.8 % / 54.8 % of body mass), or the subject's mass with the upper body."""
        return float(sum(inertia.mass for inertia in self.pin_model.inertias))

    def model_pool(self) -> tuple[int, pin.ModelPool]:
        """(threads, pool) for Pinocchio's *InParallel algorithms: one thread per core, created once."""
        if self._pool is None:
            threads = max(1, min(os.cpu_count() or 1, MAX_THREADS))
            self._pool = (threads, pin.ModelPool(self.pin_model, threads))
        return self._pool

    def neutral(self) -> np.ndarray:
        return np.zeros(self.nq)

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, fext: Sequence[pin.Force] | None = None) -> np.ndarray:
        """Generalized forces (N, N*m) for one state; ``fext`` per joint, in the joint frames."""
        if fext is None:
            return pin.rnea(self.pin_model, self.pin_data, q, v, a).copy()
        return pin.rnea(self.pin_model, self.pin_data, q, v, a, fext).copy()

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, fext: Sequence[pin.Force] | None = None) -> np.ndarray:
        """Accelerations for one state (forward dynamics)."""
        if fext is None:
            return pin.aba(self.pin_model, self.pin_data, q, v, tau).copy()
        return pin.aba(self.pin_model, self.pin_data, q, v, tau, fext).copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """The full symmetric joint-space inertia matrix M(q) (kg, kg*m, kg*m^2)."""
        upper = pin.crba(self.pin_model, self.pin_data, q)
        return np.triu(upper) + np.triu(upper, 1).T

    def frame_placement(self, name: str, q: np.ndarray) -> pin.SE3:
        """ground_T_frame for a link or landmark frame at configuration q."""
        frame_id = self.pin_model.getFrameId(name)
        if frame_id >= self.pin_model.nframes:
            raise KeyError(f"no frame named '{name}' in the model")
        pin.forwardKinematics(self.pin_model, self.pin_data, q)
        return pin.updateFramePlacement(self.pin_model, self.pin_data, frame_id).copy()

    def frame_position(self, name: str, q: np.ndarray) -> np.ndarray:
        """m, position of a frame's origin in ground."""
        return self.frame_placement(name, q).translation.copy()

    def com_position(self, q: np.ndarray) -> np.ndarray:
        """m, whole-model centre of mass in ground."""
        return pin.centerOfMass(self.pin_model, self.pin_data, q).copy()


def build_model(subject: Subject) -> Model:
    """The scaled Pinocchio model of a subject, built in memory (no file on disk)."""
    if not isinstance(subject, Subject):

        raise ArgumentError("subject", f"must be an lbmsk Subject (lbmsk.Subject(sex, age, height, mass)), got {type(subject).__name__}")
    anthro = anthropometry(subject)
    skeleton = build_skeleton(anthro)
    pin_model = pinocchio_model_from_skeleton(skeleton)
    return Model(subject, anthro, skeleton, pin_model, pin_model.createData())

