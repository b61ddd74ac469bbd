"""An OpenSim model's kinematic tree (bodies, joints, coordinates, couplings) and its posing.

:class:`SourceModel` is what :mod:`lbmsk.io.osim_model` reads from a ``.osim`` file: for every
joint its parent and child bodies, the fixed frames F (in the parent body) and M (in the child
body), and the spatial transform X_FM(q) of a CustomJoint (three rotations, body-fixed, each about
its axis by its function of one coordinate, then three translations along their axes in F), or
the equivalent of a PinJoint (Z of F), UniversalJoint (X then Y), WeldJoint, BallJoint/GimbalJoint
(X, Y, Z), FreeJoint, SliderJoint (X) or PlanarJoint (Z, then X, Y). :meth:`SourceModel.pose` gives
the bodies' orientations and origins in ground for coordinate values over n frames, as OpenSim
poses them:

    ground_X_child = ground_X_parent * parent_X_F * X_FM(q) * (child_X_M)^-1

Coordinates a constraint couples (``CoordinateCouplerConstraint``) follow their independent
coordinate; others absent from the values take their default. Angles in rad, lengths in m.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from lbmsk.errors import CoordinateMappingError
from lbmsk.model.osim_functions import OsimFunction

__all__ = ["GROUND", "SourceBody", "SourceCoordinate", "SourceCoupler", "SourceJoint", "SourceModel", "TransformAxis",
           "axis_rotations", "body_fixed_xyz"]

GROUND = "ground"


@dataclasses.dataclass(frozen=True)
class TransformAxis:
    """One axis of a joint's spatial transform: a rotation (rad) or translation (m) along a unit
    ``axis`` of F by ``function`` of ``coordinate`` (None: a constant)."""

    rotation: bool
    axis: np.ndarray
    coordinate: str | None
    function: OsimFunction


@dataclasses.dataclass(frozen=True)
class SourceJoint:
    name: str
    kind: str  # "CustomJoint", "PinJoint", ...
    parent: str  # body names; "ground" for the ground
    child: str
    parent_R_F: np.ndarray  # F's orientation in the parent body
    parent_p_F: np.ndarray  # m, F's origin in the parent body
    child_R_M: np.ndarray
    child_p_M: np.ndarray
    axes: tuple[TransformAxis, ...]  # rotations first (applied in order, body-fixed), then translations


@dataclasses.dataclass(frozen=True)
class SourceCoordinate:
    name: str
    joint: str
    default: float  # rad or m
    lower: float
    upper: float
    locked: bool
    rotational: bool


@dataclasses.dataclass(frozen=True)
class SourceCoupler:
    """A CoordinateCouplerConstraint: dependent = scale * function(independent)."""

    dependent: str
    independent: str
    function: OsimFunction
    scale: float = 1.0


@dataclasses.dataclass(frozen=True)
class SourceBody:
    """A body's inertial parameters: ``mass`` (kg), ``com`` (m, body frame), ``inertia`` (kg*m^2 about the
    COM, body axes)."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclasses.dataclass(frozen=True)
class SourceModel:
    name: str
    source: str  # the file it was read from, for messages
    joints: dict[str, SourceJoint]  # by child body
    coordinates: dict[str, SourceCoordinate]
    couplers: tuple[SourceCoupler, ...] = ()
    bodies: dict[str, SourceBody] = dataclasses.field(default_factory=dict)  # inertial parameters by name

    def path_to_ground(self, body: str) -> list[SourceJoint]:
        """The joints from ``body`` up to the ground, child first."""
        chain: list[SourceJoint] = []
        while body != GROUND:
            joint = self.joints.get(body)
            if joint is None:
                raise CoordinateMappingError(f"{self.source}: body '{body}' has no joint to the ground")
            chain.append(joint)
            body = joint.parent
            if len(chain) > len(self.joints):
                raise CoordinateMappingError(f"{self.source}: the joints form a loop through body '{body}'")
        return chain

    def complete_values(self, values: Mapping[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
        """Every coordinate's values (n,): given ones, coupled ones from their independent
        coordinate, the rest at their default."""
        out = {name: np.broadcast_to(np.asarray(v, dtype=float), (n,)) for name, v in values.items()}
        for coupler in self.couplers:
            if coupler.dependent not in out and coupler.independent in out:
                out[coupler.dependent] = coupler.scale * coupler.function(out[coupler.independent])
        for name, coord in self.coordinates.items():
            if name not in out:
                out[name] = np.full(n, coord.default)
        return out

    def pose(self, values: Mapping[str, np.ndarray], bodies: list[str], n: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """ground_R_body (n, 3, 3) and ground_p_body (n, 3, m) of each of ``bodies`` (and of their
        ancestors) for coordinate values (n,) each (rad, m); see the module doc."""
        full = self.complete_values(values, n)
        posed: dict[str, tuple[np.ndarray, np.ndarray]] = {GROUND: (np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3)))}
        for body in bodies:
            for joint in reversed(self.path_to_ground(body)):
                if joint.child in posed:
                    continue
                ground_R_parent, ground_p_parent = posed[joint.parent]
                F_R_M, F_p_M = self.joint_transform(joint, full, n)
                ground_R_F = ground_R_parent @ joint.parent_R_F
                ground_p_F = ground_p_parent + ground_R_parent @ joint.parent_p_F
                ground_R_M = ground_R_F @ F_R_M
                ground_p_M = ground_p_F + np.einsum("nij,nj->ni", ground_R_F, F_p_M)
                ground_R_child = ground_R_M @ joint.child_R_M.T
                posed[joint.child] = (ground_R_child, ground_p_M - ground_R_child @ joint.child_p_M)
        return {body: posed[body] for body in posed if body != GROUND}

    def joint_origin(self, joint: SourceJoint, posed: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """ground_p of the joint's frame F (m, (n, 3)): the joint centre, with the parent posed."""
        if joint.parent == GROUND:
            return np.broadcast_to(joint.parent_p_F, (1, 3))
        ground_R_parent, ground_p_parent = posed[joint.parent]
        return ground_p_parent + ground_R_parent @ joint.parent_p_F

    @staticmethod
    def joint_transform(joint: SourceJoint, values: Mapping[str, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
        """F_R_M (n, 3, 3) and F_p_M (n, 3) of the joint's spatial transform."""
        rotation = np.broadcast_to(np.eye(3), (n, 3, 3))
        translation = np.zeros((n, 3))
        for axis in joint.axes:
            x = values[axis.coordinate] if axis.coordinate is not None else np.zeros(n)
            amount = np.broadcast_to(axis.function(x), (n,))
            if axis.rotation:
                rotation = rotation @ axis_rotations(axis.axis, amount)
            else:
                translation = translation + amount[:, None] * axis.axis
        return rotation, translation


def axis_rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) by ``angle`` (n,) rad about the unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def body_fixed_xyz(angles: np.ndarray) -> np.ndarray:
    """The 3x3 rotation of OpenSim's frame orientations: body-fixed X, then Y, then Z (rad)."""
    a = np.asarray(angles, dtype=float)
    out = np.eye(3)
    for i in range(3):
        unit = np.zeros(3)
        unit[i] = 1.0
        out = out @ axis_rotations(unit, a[i:i + 1])[0]
    return out
