"""The kinematic tree of the scaled model: links, 1-DoF joints and landmark frames.

One description feeds both the direct Pinocchio builder (:mod:`lbmsk.model.multibody`) and the URDF emitter
(:mod:`lbmsk.codegen.urdf`), so the two cannot disagree. Ground -> pelvis is six 1-DoF joints through
massless links (translations X, Y, Z, then rotations Z, X, Y); hips Z-X-Y, knees Z, ankles Z-X-Y.
With the upper body (``Subject.upper_body``) the lumped head, arms and trunk are a fixed body on the
pelvis: its inertia is merged into the pelvis link (parallel-axis theorem), so every consumer of
``Skeleton.links`` (Pinocchio builder, symbolic model) carries it; ``Skeleton.fixed_bodies`` keeps it
apart for the URDF, which shows it as a fixed child link.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from lbmsk.model.anthropometry import Anthropometry
from lbmsk.model.coordinates import COORDINATES, SIDES, Coordinate
from lbmsk.model.upper_body import COM_LANDMARK, UPPER_BODY_LINK, UpperBody, combine
from lbmsk.resources import constants, parse_float, read_table

if TYPE_CHECKING:
    import numpy as np

GROUND = "ground"
# Pelvis DoFs have no range in Table 4; these bounds only satisfy URDF (dynamics never clip).
PELVIS_TRANSLATION_LIMIT_M = 100.0
PELVIS_ROTATION_LIMIT_RAD = math.pi


@dataclasses.dataclass(frozen=True)
class Link:
    name: str
    mass: float  # kg (0 for the massless links between the DoFs of one joint)
    com: np.ndarray  # m, in the link frame
    inertia: np.ndarray  # kg*m^2 about the COM, link axes


@dataclasses.dataclass(frozen=True)
class Joint:
    coordinate: Coordinate  # name, axis (in the parent link frame), unit
    parent: str  # parent link
    child: str  # child link
    origin: np.ndarray  # m, child frame origin in the parent frame (no rotation: all frames ISB-aligned at q=0)
    lower: float  # range of motion, rad or m (URDF only: the dynamics never clip)
    upper: float
    velocity: float  # |omega_max| in rad/s (Table 4), m/s for translations


@dataclasses.dataclass(frozen=True)
class LandmarkFrame:
    name: str  # "r_LFE", "l_CAL", "r_HJC", ...
    parent: str  # link
    position: np.ndarray  # m, in the parent link frame


@dataclasses.dataclass(frozen=True)
class FixedBody:
    """A rigid body welded to a link. Its inertia is already merged into ``links``' entry for the parent."""

    link: Link  # its own inertial, COM in its own frame
    parent: str  # the link it is fixed to
    origin: np.ndarray  # m, its frame origin in the parent frame (axes aligned)
    parent_own: Link  # the parent link's inertial before merging (what the URDF writes for the parent)


@dataclasses.dataclass(frozen=True)
class Skeleton:
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]  # in coordinate order (q/v order)
    landmarks: tuple[LandmarkFrame, ...]
    gravity: np.ndarray  # m/s^2 in ground
    fixed_bodies: tuple[FixedBody, ...] = ()


# The last DoF of each joint carries the segment (coordinate -> segment link); the others end in massless links.
SEGMENT_CARRIERS: dict[str, str] = {"pelvis_rotation": "pelvis", **{
    f"{coordinate}_{side}": f"{segment}_{side}" for side in SIDES
    for coordinate, segment in (("hip_rotation", "thigh"), ("knee_angle", "leg"), ("ankle_adduction", "foot"))}}


def joint_range(ranges: dict[tuple[str, str], tuple[float, float]], coord: Coordinate) -> tuple[float, float, float]:
    """(lower, upper, |velocity| bound) of a coordinate: Table 4 for the joints (``ranges`` from
    :func:`joint_ranges`), the URDF-only bounds for the pelvis."""
    if coord.joint == "pelvis":
        bound = PELVIS_TRANSLATION_LIMIT_M if coord.translational else PELVIS_ROTATION_LIMIT_RAD
        return -bound, bound, 100.0
    (upper, w_pos), (lower, w_neg) = ranges[(coord.dof, "+")], ranges[(coord.dof, "-")]
    return lower, upper, max(w_pos, w_neg)


def joint_ranges(sex: str) -> dict[tuple[str, str], tuple[float, float]]:
    """(DoF, '+'/'-') -> (theta_max in rad for the sex, |omega_max| in rad/s) from Table 4."""
    column = "theta_max_M_rad" if sex == "male" else "theta_max_F_rad"
    out = {}
    for row in read_table("joints.csv"):
        if row["joint"] == "Pelvis":
            continue
        out[(row["dof"], row["direction_sign"])] = (
            parse_float(row, column, "joints.csv"),
            parse_float(row, "omega_max_abs_rad_s", "joints.csv"),
        )
    return out


def build_skeleton(anthro: Anthropometry) -> Skeleton:
    """The kinematic tree of a subject."""
    import numpy as np

    ranges = joint_ranges(anthro.subject.sex)
    segments = anthro.segments
    zero3 = np.zeros(3)
    links = [Link(GROUND, 0.0, zero3, np.zeros((3, 3)))]
    joints: list[Joint] = []
    joint_parent = {"pelvis": GROUND, "hip": "pelvis", "knee": "thigh", "ankle": "leg"}
    previous_link = GROUND
    previous_joint = None
    for coord in COORDINATES:
        child = SEGMENT_CARRIERS.get(coord.name, f"{coord.name}_link")
        starts_joint = previous_joint is None or coord.joint != previous_joint.joint or coord.side != previous_joint.side
        if starts_joint:
            if coord.joint == "pelvis":
                parent, origin = GROUND, zero3
            elif coord.joint == "hip":
                assert coord.side is not None  # only the pelvis coordinates have no side
                parent, origin = "pelvis", anthro.hip_joint_centre(coord.side)
            else:
                parent = f"{joint_parent[coord.joint]}_{coord.side}"
                origin = anthro.distal_joint_centre(parent)
        else:
            parent, origin = previous_link, zero3
        lower, upper, velocity = joint_range(ranges, coord)
        joints.append(Joint(coord, parent, child, np.asarray(origin, dtype=float), lower, upper, velocity))
        if child in segments:
            seg = segments[child]
            links.append(Link(child, seg.mass, seg.com, seg.inertia))
        else:
            links.append(Link(child, 0.0, zero3, np.zeros((3, 3))))
        previous_link, previous_joint = child, coord
    landmarks = []
    for seg in segments.values():
        for name, position in seg.landmarks.items():
            label = name if seg.side is None else f"{seg.side}_{name}"
            landmarks.append(LandmarkFrame(label, seg.name, position))
    fixed: list[FixedBody] = []
    if anthro.upper_body is not None:
        links, body = _weld_upper_body(links, anthro.upper_body)
        fixed.append(body)
        landmarks.append(LandmarkFrame(COM_LANDMARK, "pelvis", anthro.upper_body.com))
    gravity = np.array([0.0, -constants()["gravity"], 0.0])
    return Skeleton(tuple(links), tuple(joints), tuple(landmarks), gravity, tuple(fixed))


def _weld_upper_body(links: list[Link], hat: UpperBody) -> tuple[list[Link], FixedBody]:
    """The links with the upper body merged into the pelvis, and the upper body as a fixed body
    (its frame at the LJC = the pelvis origin, so its COM is the same vector in both frames)."""
    import numpy as np

    own = next(link for link in links if link.name == "pelvis")
    mass, com, inertia = combine([own.mass, hat.mass], [own.com, hat.com], [own.inertia, hat.inertia])
    merged = [Link("pelvis", mass, com, inertia) if link.name == "pelvis" else link for link in links]
    body = FixedBody(Link(UPPER_BODY_LINK, hat.mass, hat.com, hat.inertia), "pelvis", np.zeros(3), own)
    return merged, body
