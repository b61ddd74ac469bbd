"""lbmsk's coordinates from an OpenSim model's, through the segments both models share.

Names do not say what a coordinate does: ``knee_angle_r`` is + in flexion in Rajagopal-family
models and + in extension in Gait2354/2392 (and lbmsk). So the source model poses its own
segments with its own joints (:meth:`lbmsk.model.source_model.SourceModel.pose`): pelvis, femur,
tibia and calcaneus (talus in between), and lbmsk's coordinates are the relative rotations of the
matching lbmsk segments (pelvis, thigh, leg, foot), decomposed in lbmsk's sequences (body-fixed
Z-X-Y for the pelvis, hips and ankles with the README's axis signs; the knee's one Z rotation):

    ground_R_lbmsk_b(t) = ground_R_source_b(t) @ ground_R_source_b(reference)^T

The reference is the pose where both models have every coordinate at zero, except the source
coordinates that are constant over the trial: those are a fixed offset of their segment (OpenSim's
IK of Gait2354 holds ``subtalar_angle`` at 5-15 deg), taken into the reference so that they are
never rotated into another lbmsk axis; their lbmsk counterpart is locked (``unmeasured``). Each
source coordinate's counterpart and sign come from the model, as the lbmsk coordinate that moves
most per unit of it at the reference pose. An lbmsk coordinate that no varying source coordinate
drives (``ankle_adduction`` for models with a one-axis ankle) is unmeasured as well: static
optimisation locks it and reports its constraint torque. The pelvis translation puts lbmsk's
hip-centre mid-point on the source's.

With ``upper_body`` (lbmsk's model has the head-arms-trunk) the lumbar angles are model-aware too: the
source's torso orientation relative to lbmsk's pelvis orientation, in the lumbar joint's sequence
(:mod:`lbmsk.model.lumbar`), each segment's rotation taken from the same reference pose:

    lumbar = lumbar_angles(ground_R_pelvis_lbmsk^T @ ground_R_torso_source(t) @ ground_R_torso_source(reference)^T)

so a source model's pelvis-frame offsets or lumbar axes that differ from OpenSim's Gait2354 change
nothing. Only the orientation is used: the upper body's position stays lbmsk's (its LJC, the pelvis
origin), whatever the source's back-joint location.

:func:`source_upper_body` is the explicit alternative to lbmsk's own HAT (``lbmsk id --trunk-inertia
source``): the source torso's mass, COM and inertia, and its back joint as the lumbar joint centre,
placed in lbmsk's pelvis frame at the reference pose the way the pelvis translation is mapped (the hip
mid-points coincide).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from lbmsk.errors import CoordinateMappingError
from lbmsk.model import rotations
from lbmsk.model.coordinates import BY_NAME, COORDINATES, N_COORDINATES, SIDES
from lbmsk.model.lumbar import lumbar_angles
from lbmsk.model.source_model import SourceModel
from lbmsk.model.upper_body import UpperBody

__all__ = ["CONSTANT_TOLERANCE_RAD", "SourceMapping", "map_source_coordinates", "source_segment_bodies", "source_upper_body",
           "zxy_angles"]

# A source coordinate whose peak-to-peak over the trial is below this is a fixed offset (IK files
# print 6-8 digits; a locked coordinate repeats one value exactly).
CONSTANT_TOLERANCE_RAD = math.radians(1e-3)
_PERTURBATION = 1e-5  # rad or m, for the counterpart of each source coordinate at the reference pose
TORSO_BODIES = ("torso",)  # the source body lbmsk's upper body follows (OpenSim gait models, Rajagopal)
_SEGMENT_BODIES = {"pelvis": ("pelvis",), "thigh": ("femur_{s}", "femur{s}"), "leg": ("tibia_{s}", "tibia{s}"),
                   "foot": ("calcn_{s}", "calcn{s}", "foot_{s}")}


@dataclasses.dataclass
class SourceMapping:
    """q (n, 20) in lbmsk's order (m, rad), notes for the output header, the lbmsk coordinates no
    varying source coordinate drives, each source coordinate's (lbmsk counterpart, gain), and the
    lbmsk segments' orientations in ground (n, 3, 3) the decomposition came from."""

    q: np.ndarray
    notes: list[str]
    unmeasured: tuple[str, ...]
    counterparts: dict[str, tuple[str, float]]
    constant: dict[str, float]
    segment_rotations: dict[str, np.ndarray]
    # With upper_body: the lumbar angles (n, 3) rad from the source's torso (module doc) and the
    # source coordinates that moved it; None when not asked for or the source model has no torso.
    lumbar: np.ndarray | None = None
    lumbar_coordinates: tuple[str, ...] = ()


def source_segment_bodies(source: SourceModel) -> dict[str, str]:
    """lbmsk segment name (``pelvis``, ``thigh_r``, ...) -> the source body it matches."""
    out: dict[str, str] = {}
    for segment, patterns in _SEGMENT_BODIES.items():
        for side in ((None,) if segment == "pelvis" else SIDES):
            label = segment if side is None else f"{segment}_{side}"
            names = [p.format(s=side) for p in patterns]
            found = next((n for n in names if n in source.joints), None)
            if found is None:
                raise CoordinateMappingError(f"{source.source}: no body for lbmsk's {label} (looked for {', '.join(names)})")
            out[label] = found
    return out


def zxy_angles(R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, b, c) with R = Rz(a) Rx(b) Ry(c), for R of shape (n, 3, 3); rad."""
    angles = rotations.zxy_angles(R)
    return angles[:, 0], angles[:, 1], angles[:, 2]


def _sign(coordinate: str) -> float:
    axis = BY_NAME[coordinate].axis
    return float(axis[int(np.argmax(np.abs(axis)))])


def _lbmsk_q(rotations: Mapping[str, np.ndarray], hip_mid_source: np.ndarray, hip_mid_lbmsk: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """q (n, 20) from the lbmsk segments' ground orientations and the source hip mid-point (ground, m)."""
    n = rotations["pelvis"].shape[0]
    q = np.zeros((n, N_COORDINATES))
    pelvis = rotations["pelvis"]
    q[:, 3], q[:, 4], q[:, 5] = zxy_angles(pelvis)
    q[:, :3] = hip_mid_source - pelvis @ hip_mid_lbmsk
    knee_off_axis: dict[str, np.ndarray] = {}
    for side in SIDES:
        hip = np.swapaxes(pelvis, 1, 2) @ rotations[f"thigh_{side}"]
        knee = np.swapaxes(rotations[f"thigh_{side}"], 1, 2) @ rotations[f"leg_{side}"]
        ankle = np.swapaxes(rotations[f"leg_{side}"], 1, 2) @ rotations[f"foot_{side}"]
        for joint, R in (("hip", hip), ("ankle", ankle)):
            names = [c.name for c in COORDINATES if c.joint == joint and c.side == side]
            for name, angle in zip(names, zxy_angles(R)):
                q[:, BY_NAME[name].index] = angle / _sign(name)
        knee_name = f"knee_angle_{side}"
        theta = np.arctan2(knee[:, 1, 0] - knee[:, 0, 1], knee[:, 0, 0] + knee[:, 1, 1])  # best rotation about Z
        q[:, BY_NAME[knee_name].index] = theta / _sign(knee_name)
        c, s = np.cos(theta), np.sin(theta)
        residual_trace = c * (knee[:, 0, 0] + knee[:, 1, 1]) + s * (knee[:, 1, 0] - knee[:, 0, 1]) + knee[:, 2, 2]
        knee_off_axis[side] = np.arccos(np.clip((residual_trace - 1.0) / 2.0, -1.0, 1.0))
    return q, knee_off_axis


def _map(source: SourceModel, bodies: Mapping[str, str], values: Mapping[str, np.ndarray], n: int,
         reference: Mapping[str, tuple[np.ndarray, np.ndarray]], hip_mid_lbmsk: np.ndarray):
    posed = source.pose(values, list(bodies.values()), n)
    rotations = {segment: posed[body][0] @ reference[body][0][0].T for segment, body in bodies.items()}
    hips = []
    for side in SIDES:
        joint = source.joints[bodies[f"thigh_{side}"]]
        R, p = posed[joint.child]
        hips.append(p + R @ joint.child_p_M)  # the femur's rotation centre (frame M) in ground
    q, off_axis = _lbmsk_q(rotations, 0.5 * (hips[0] + hips[1]), hip_mid_lbmsk)
    return q, off_axis, rotations


def map_source_coordinates(source: SourceModel, values: Mapping[str, np.ndarray], hip_centres_lbmsk: Mapping[str, np.ndarray],
                           missing: str = "error", upper_body: bool = False) -> SourceMapping:
    """Map source coordinate values (name -> (n,), rad or m) onto lbmsk's q (module doc).
    ``hip_centres_lbmsk``: side -> lbmsk's hip joint centre in its pelvis frame (m). A source
    coordinate that moves a mapped segment, is free in the model and absent from ``values`` is an
    error (``missing="error"``) or held at its default (``"zero"``). ``upper_body``: also the lumbar
    angles, from the source's torso (module doc)."""
    bodies = source_segment_bodies(source)
    n = next(iter(values.values())).shape[0] if values else 1
    relevant: list[str] = []
    for body in bodies.values():
        for joint in source.path_to_ground(body):
            for axis in joint.axes:
                if axis.coordinate is not None and axis.coordinate not in relevant:
                    relevant.append(axis.coordinate)
    coupled = {c.dependent: c.independent for c in source.couplers}
    notes: list[str] = []
    absent = [c for c in relevant if c not in values and c not in coupled and not source.coordinates.get(c, _FREE).locked]
    if absent and missing == "error":
        raise CoordinateMappingError(f"{source.source}: the motion has no column for {', '.join(absent)}, which move(s) "
                                     "the segments lbmsk maps (use --missing zero to hold them at the model's default)")
    if absent:
        notes.append(f"absent from the motion, held at the source model's default: {', '.join(absent)}")
    given = {c: np.asarray(values[c], dtype=float) for c in relevant if c in values}
    constant = {c: float(v[0]) for c, v in given.items() if float(np.ptp(v)) <= CONSTANT_TOLERANCE_RAD}
    varying = [c for c in given if c not in constant]
    # The reference pose: zeros, constant coordinates at their value, absent ones at their default.
    base = {c: 0.0 for c in given} | constant
    base |= {c: source.coordinates[c].default for c in absent if c in source.coordinates}
    reference_values = {c: np.array([v]) for c, v in base.items()}
    reference = source.pose(reference_values, list(bodies.values()), 1)
    hip_mid_lbmsk = 0.5 * (np.asarray(hip_centres_lbmsk["r"], dtype=float) + np.asarray(hip_centres_lbmsk["l"], dtype=float))
    # Counterparts: perturb each given coordinate at the reference pose.
    probe = list(given)
    perturbed = {c: np.full(len(probe) + 1, v) for c, v in base.items()}
    for k, c in enumerate(probe):
        perturbed[c][k + 1] += _PERTURBATION
    q_probe, _, _ = _map(source, bodies, perturbed, len(probe) + 1, reference, hip_mid_lbmsk)
    gains = (q_probe[1:] - q_probe[0]) / _PERTURBATION
    counterparts: dict[str, tuple[str, float]] = {}
    for k, c in enumerate(probe):
        rotational = source.coordinates[c].rotational if c in source.coordinates else True
        candidates = [coord for coord in COORDINATES if coord.translational != rotational]
        best = max(candidates, key=lambda coord: abs(gains[k, coord.index]))
        if abs(gains[k, best.index]) > 1e-3:
            counterparts[c] = (best.name, float(gains[k, best.index]))
    driven = {counterparts[c][0] for c in varying if c in counterparts}
    fixed = {counterparts[c][0] for c in constant if c in counterparts}
    unmeasured = tuple(coord.name for coord in COORDINATES
                       if not coord.translational and coord.joint != "pelvis" and coord.name not in driven)
    trial_values = dict(given) | {c: np.full(n, v) for c, v in base.items() if c not in given}
    q, off_axis, rotations = _map(source, bodies, trial_values, n, reference, hip_mid_lbmsk)
    name = source.name
    plain = [c for c in varying if c in counterparts and counterparts[c][0] == c and abs(counterparts[c][1] - 1.0) < 0.01]
    mapped = [f"{c} -> {gain:+.2f} {lbmsk}" for c, (lbmsk, gain) in counterparts.items() if c in varying and c not in plain]
    notes.insert(0, f"coordinates mapped through the segments of source model {name} ({source.source}): "
                 f"{'; '.join(mapped) or 'no renaming or sign change'}"
                 f"{f'; {len(plain)} others one to one' if plain and mapped else ''} (gains at the reference pose)")
    for c, value in constant.items():
        target = counterparts.get(c, ("none", 0.0))[0]
        shown = math.degrees(value) if source.coordinates.get(c, _FREE).rotational else value
        notes.append(f"{c} is constant ({shown:.4g}{' deg' if source.coordinates.get(c, _FREE).rotational else ' m'}): "
                     f"a fixed offset of the source segment, its counterpart {target} locked")
    free = [u for u in unmeasured if u not in fixed]
    if free:
        notes.append(f"no source coordinate drives {', '.join(free)}: locked (their torque is a constraint torque)")
    for side, angle in off_axis.items():
        worst = float(np.max(angle)) if angle.size else 0.0
        if worst > math.radians(0.5):
            notes.append(f"knee_angle_{side}: the source knee turns up to {math.degrees(worst):.1f} deg off lbmsk's "
                         "knee axis (not represented: lbmsk's knee has one DoF)")
    mapping = SourceMapping(q, notes, unmeasured, counterparts, constant, rotations)
    if upper_body:
        _map_torso(source, values, trial_values, base, n, mapping)
    return mapping


def _map_torso(source: SourceModel, values: Mapping[str, np.ndarray], trial_values: Mapping[str, np.ndarray],
               base: Mapping[str, float], n: int, mapping: SourceMapping) -> None:
    """Set ``mapping.lumbar`` from the source's torso (module doc), noting what was done."""
    torso = next((b for b in TORSO_BODIES if b in source.joints), None)
    if torso is None:
        mapping.notes.append(f"lumbar: source model {source.name} has no torso body ({', '.join(TORSO_BODIES)}): "
                             "upper body welded in neutral standing")
        return
    own = [axis.coordinate for joint in source.path_to_ground(torso) for axis in joint.axes
           if axis.coordinate is not None and axis.coordinate not in base]
    own = list(dict.fromkeys(own))  # the torso's own coordinates (the pelvis's are in base already)
    given = {c: np.asarray(values[c], dtype=float) for c in own if c in values}
    held = [c for c in own if c not in given]
    # Reference: the torso's coordinates at zero, the rest as for the segments' reference pose.
    reference = source.pose({c: np.array([v]) for c, v in base.items()} | {c: np.zeros(1) for c in own}, [torso], 1)
    posed = source.pose(dict(trial_values) | given, [torso], n)
    ground_R_torso = posed[torso][0] @ reference[torso][0][0].T
    mapping.lumbar = lumbar_angles(np.swapaxes(mapping.segment_rotations["pelvis"], 1, 2) @ ground_R_torso)
    mapping.lumbar_coordinates = tuple(given)
    held_note = f"; held at their default: {', '.join(held)}" if held else ""
    moved = ", ".join(given) or "no coordinate of the motion"
    mapping.notes.append(f"lumbar angles from the source model's {torso} orientation relative to lbmsk's pelvis "
                         f"(moved by {moved}{held_note})")


@dataclasses.dataclass(frozen=True)
class _Free:
    locked: bool = False
    rotational: bool = True


_FREE = _Free()


def source_upper_body(source: SourceModel, hip_centres_lbmsk: Mapping[str, np.ndarray]) -> UpperBody:
    """The source model's torso as lbmsk's upper body (module doc): mass (kg), COM (m) and inertia
    (kg*m^2 about the COM) in lbmsk's pelvis frame, and the back joint's centre as the lumbar joint
    centre (m, pelvis frame), all at the pose with every source coordinate at zero.
    ``hip_centres_lbmsk``: side -> lbmsk's hip joint centre in its pelvis frame (m)."""
    torso = next((b for b in TORSO_BODIES if b in source.joints), None)
    body = source.bodies.get(torso) if torso is not None else None
    if torso is None or body is None or body.mass <= 0.0:
        raise CoordinateMappingError(f"{source.source}: no torso body with a mass ({', '.join(TORSO_BODIES)}): "
                                     "its inertial parameters cannot replace lbmsk's upper body")
    bodies = source_segment_bodies(source)
    wanted = [torso, bodies["pelvis"], bodies["thigh_r"], bodies["thigh_l"]]
    posed = source.pose({c: np.zeros(1) for c in source.coordinates}, wanted, 1)
    hips = []
    for side in SIDES:
        R, p = posed[bodies[f"thigh_{side}"]]
        hips.append(p[0] + R[0] @ source.joints[bodies[f"thigh_{side}"]].child_p_M)
    hip_mid_lbmsk = 0.5 * (np.asarray(hip_centres_lbmsk["r"], dtype=float) + np.asarray(hip_centres_lbmsk["l"], dtype=float))
    ground_R_pelvis = posed[bodies["pelvis"]][0][0]
    # A point of the reference pose in lbmsk's pelvis frame: lbmsk's hip mid-point on the source's, axes
    # the source pelvis's at the reference (lbmsk's pelvis orientation is relative to that pose).
    def in_pelvis(point: np.ndarray) -> np.ndarray:
        return ground_R_pelvis.T @ (point - 0.5 * (hips[0] + hips[1])) + hip_mid_lbmsk

    R, p = posed[torso][0][0], posed[torso][1][0]
    pelvis_R_torso = ground_R_pelvis.T @ R
    com = in_pelvis(p + R @ body.com)
    centre = in_pelvis(source.joint_origin(source.joints[torso], posed)[0])
    inertia = pelvis_R_torso @ body.inertia @ pelvis_R_torso.T
    return UpperBody(body.mass, com, inertia, (), 1.0, joint_centre=(float(centre[0]), float(centre[1]), float(centre[2])),
                     origin=f"source model {source.name} body {torso} ({source.source})")
