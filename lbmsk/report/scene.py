"""What ``lbmsk view`` draws, frame by frame, in lbmsk's ground (ISB: X anterior, Y up, Z right; m):
the subject's segments (the URDF's visual shapes, :func:`lbmsk.codegen.urdf.segment_visuals`) posed by
the motion, the measured markers and their model counterparts, the ground reaction vectors at the
centre of pressure, a reference motion's skeleton and the gait cycle of each foot.

Pure computation on lbmsk objects (no file is read here); :mod:`lbmsk.report.viewer_html` turns a
:class:`Scene` into the self-contained page. Every series is sampled at the motion's frames.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from lbmsk.errors import ArgumentError, refuse_path
from lbmsk.model.lumbar import pelvis_R_upper_body
from lbmsk.model.markers import MarkerTrajectories
from lbmsk.model.motion import Motion
from lbmsk.model.multibody import Model
from lbmsk.model.upper_body import UPPER_BODY_LINK

# A ground reaction arrow is drawn only where the vertical force reaches this (N): below it the
# centre of pressure is noise (the gait events' contact threshold, lbmsk.conventions).
MIN_DRAWN_FORCE_N = 20.0
ARROW_M_PER_N = 1e-3  # drawn length of a ground reaction: 1 m per 1000 N


@dataclasses.dataclass
class BodyTrack:
    """One drawn segment: its visual shapes (``segment_visuals`` dicts, link frame) and the link
    frame's pose in ground at every frame (``ground_p`` (n, 3) m, ``ground_R`` (n, 3, 3))."""

    name: str
    shapes: list[dict]
    ground_p: np.ndarray
    ground_R: np.ndarray


@dataclasses.dataclass
class PointTrack:
    """Named points in ground (m), (n, k, 3); NaN where a point is not there (a marker gap)."""

    labels: tuple[str, ...]
    ground_p: np.ndarray


@dataclasses.dataclass
class ForceTrack:
    """A ground reaction on ``body``: force (N, ground) at the centre of pressure (m, ground), (n, 3)
    each; ``drawn`` (n,) False where the vertical force is below :data:`MIN_DRAWN_FORCE_N`."""

    name: str
    body: str
    ground_p_cop: np.ndarray
    ground_force: np.ndarray
    drawn: np.ndarray


@dataclasses.dataclass
class Scene:
    """Everything the viewer plays, at the motion's ``time`` (s, (n,))."""

    title: str
    time: np.ndarray
    bodies: list[BodyTrack]
    subtitle: str = ""  # e.g. the subject
    reference_bodies: list[BodyTrack] = dataclasses.field(default_factory=list)
    reference_shown: np.ndarray | None = None  # (n,) bool: the reference covers this frame
    reference_name: str = ""
    markers: PointTrack | None = None  # measured
    model_markers: PointTrack | None = None  # the same markers placed on the model
    forces: list[ForceTrack] = dataclasses.field(default_factory=list)
    cycle_percent: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)  # side -> (n,), NaN outside
    notes: list[str] = dataclasses.field(default_factory=list)

    @property
    def n_frames(self) -> int:
        return int(self.time.size)


def _lumbar(motion: Motion) -> np.ndarray | None:
    """(n, 3) rad lumbar angles when the motion carries them (``Motion.lumbar``, optional)."""
    lumbar = getattr(motion, "lumbar", None)
    if lumbar is None:
        return None
    angles = np.asarray(lumbar, dtype=float)
    if angles.shape != (motion.n_frames, 3) or not np.all(np.isfinite(angles)):
        raise ArgumentError("motion lumbar", f"must be finite, shape ({motion.n_frames}, 3) rad, got {angles.shape}")
    return angles


def body_tracks(model: Model, q: np.ndarray, lumbar: np.ndarray | None = None) -> list[BodyTrack]:
    """The drawn segments of ``model`` posed at every row of ``q`` ((n, 20), m and rad): each link
    that has visual shapes, the upper body (when the subject has one) turned by the ``lumbar`` angles
    ((n, 3) rad, :func:`lbmsk.model.lumbar.pelvis_R_upper_body`) about the lumbar joint centre."""
    # deferred for start-up: lbmsk.codegen.urdf 40 ms (jinja2)
    from lbmsk.codegen.urdf import segment_visuals

    visuals = segment_visuals(model)
    pin_model = model.pin_model
    data = pin_model.createData()
    names = list(visuals)
    frame_ids = [pin_model.getFrameId(name) for name in names]
    n = q.shape[0]
    ground_p = np.empty((len(names), n, 3))
    ground_R = np.empty((len(names), n, 3, 3))
    for k in range(n):
        pin.framesForwardKinematics(pin_model, data, q[k])
        for i, frame_id in enumerate(frame_ids):
            placement = data.oMf[frame_id]
            ground_p[i, k] = placement.translation
            ground_R[i, k] = placement.rotation
    if lumbar is not None and UPPER_BODY_LINK in names:
        i = names.index(UPPER_BODY_LINK)
        # the upper body's frame sits at the LJC = the pelvis origin (lbmsk.model.upper_body), axes the pelvis's at 0
        ground_R[i] = ground_R[i] @ pelvis_R_upper_body(lumbar)
    return [BodyTrack(name, visuals[name], ground_p[i], ground_R[i]) for i, name in enumerate(names)]


def _nearest_frames(source_time: np.ndarray, time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(index into source_time nearest to each time, True where it is within half a source sample)."""
    index = np.clip(np.searchsorted(source_time, time), 1, max(source_time.size - 1, 1))
    if source_time.size == 1:
        index = np.zeros(time.size, dtype=int)
        return index, np.abs(time - source_time[0]) < 1e-9
    left = index - 1
    nearer_left = np.abs(time - source_time[left]) <= np.abs(source_time[index] - time)
    index = np.where(nearer_left, left, index)
    step = float(np.median(np.diff(source_time)))
    inside = (time >= source_time[0] - 0.5 * step) & (time <= source_time[-1] + 0.5 * step)
    return index, inside


def marker_tracks(model: Model, motion: Motion, markers: MarkerTrajectories,
                  placed: Sequence[tuple[str, str, np.ndarray]] = ()) -> tuple[PointTrack, PointTrack | None]:
    """The measured markers at the motion's frames (the nearest marker frame, none interpolated;
    NaN outside the marker file's time or in a gap) and the model counterparts of ``placed``
    ((marker name, segment, position in the segment frame in m), from a marker map)."""
    # deferred for start-up: lbmsk.kinematics.marker_kinematics 2 ms, lbmsk.kinematics.trunk 2 ms
    from lbmsk.kinematics.marker_kinematics import MarkerKinematics
    from lbmsk.kinematics.trunk import TORSO_SEGMENT, ground_pose_of_pelvis, model_markers

    index, inside = _nearest_frames(markers.time, motion.time)
    measured = markers.ground_p_markers[index].copy()
    measured[~inside] = np.nan
    measured_track = PointTrack(tuple(markers.labels), measured)
    on_model = [(name, segment, position) for name, segment, position in placed if name in markers.labels]
    if not on_model:
        return measured_track, None
    # the torso markers ride on the upper body, which turns on the lumbar angles (not a Pinocchio body)
    legs = [m for m in on_model if m[1] != TORSO_SEGMENT]
    torso = [m for m in on_model if m[1] == TORSO_SEGMENT]
    columns = []
    if legs:
        kin = MarkerKinematics(model, [s for _, s, _ in legs], np.array([p for _, _, p in legs]))
        columns.append(np.stack([kin.positions(q) for q in motion.q]))
    if torso:
        angles = getattr(motion, "lumbar", None)
        angles = np.zeros((motion.n_frames, 3)) if angles is None else angles
        columns.append(model_markers(*ground_pose_of_pelvis(motion.q), angles, np.array([p for _, _, p in torso])))
    names = tuple(name for name, _, _ in legs + torso)
    return measured_track, PointTrack(names, np.concatenate(columns, axis=1))


def force_tracks(model: Model, motion: Motion, forces: Sequence) -> list[ForceTrack]:
    """The ground reactions (:class:`lbmsk.model.loads.ExternalForce`) at the motion's frames
    (linear interpolation of the force file's samples; zero outside its time). A load without a
    point acts at its body's origin, as OpenSim and ``lbmsk id`` apply it."""
    out = []
    pin_model = model.pin_model
    data = pin_model.createData()
    for load in forces:
        covered = (motion.time >= load.time[0]) & (motion.time <= load.time[-1])
        force = np.stack([np.interp(motion.time, load.time, load.force[:, i]) for i in range(3)], axis=1)
        force[~covered] = 0.0
        if load.point is not None:
            cop = np.stack([np.interp(motion.time, load.time, load.point[:, i]) for i in range(3)], axis=1)
        else:
            frame_id = pin_model.getFrameId(load.body)
            cop = np.empty((motion.n_frames, 3))
            for k, q in enumerate(motion.q):
                pin.framesForwardKinematics(pin_model, data, q)
                cop[k] = data.oMf[frame_id].translation
        drawn = covered & (force[:, 1] >= MIN_DRAWN_FORCE_N) & np.all(np.isfinite(cop), axis=1)
        out.append(ForceTrack(load.name, load.body, cop, force, drawn))
    return out


def cycle_percent(time: np.ndarray, events: dict) -> dict[str, np.ndarray]:
    """side -> % gait cycle at each time (0 at heel strike, 100 at the next), NaN outside a complete
    cycle; ``events`` from :func:`lbmsk.report.gait_events.gait_events_from_loads`."""
    out = {}
    for side, foot in events.items():
        percent = np.full(time.shape, np.nan)
        for cycle in foot.cycles():
            inside = (time >= cycle.start) & (time < cycle.end)
            percent[inside] = 100.0 * (time[inside] - cycle.start) / cycle.duration
        out[side] = percent
    return out


def reference_tracks(model: Model, motion: Motion, reference: Motion) -> tuple[list[BodyTrack], np.ndarray]:
    """A second motion's skeleton at the first motion's frames (coordinates interpolated linearly
    where the reference covers the frame; (n,) bool says where)."""
    shown = (motion.time >= reference.time[0] - 1e-9) & (motion.time <= reference.time[-1] + 1e-9)
    if reference.n_frames == 1:
        q = np.repeat(reference.q, motion.n_frames, axis=0)
    else:
        q = np.stack([np.interp(motion.time, reference.time, reference.q[:, j]) for j in range(reference.q.shape[1])], axis=1)
    lumbar = _lumbar(reference)
    if lumbar is not None:
        lumbar = np.stack([np.interp(motion.time, reference.time, lumbar[:, j]) for j in range(3)], axis=1)
    return body_tracks(model, q, lumbar), shown


def build_scene(model: Model, motion: Motion, *, title: str = "lbmsk view", subtitle: str = "", forces: Sequence | None = None,
                markers: MarkerTrajectories | None = None, placed_markers: Sequence[tuple[str, str, np.ndarray]] = (),
                reference: Motion | None = None, reference_name: str = "", events: dict | None = None) -> Scene:
    """The scene of a motion on a model: its segments, and what is given of markers (with the
    model places of ``placed_markers``), ground reactions, a reference motion and gait events."""
    refuse_path(motion, "motion", "build_scene", "lbmsk.io.motion.read_motion(path, model)")
    if not isinstance(motion, Motion):
        raise ArgumentError("motion", f"must be an lbmsk Motion, got {type(motion).__name__}")
    scene = Scene(title, motion.time.copy(), body_tracks(model, motion.q, _lumbar(motion)), subtitle)
    if markers is not None:
        scene.markers, scene.model_markers = marker_tracks(model, motion, markers, placed_markers)
        if not np.any(np.isfinite(scene.markers.ground_p)):
            scene.notes.append(f"the markers ({markers.time[0]:g} to {markers.time[-1]:g} s) do not cover the motion")
    if forces:
        scene.forces = force_tracks(model, motion, forces)
    if reference is not None:
        scene.reference_bodies, scene.reference_shown = reference_tracks(model, motion, reference)
        scene.reference_name = reference_name
    if events:
        scene.cycle_percent = cycle_percent(motion.time, events)
    return scene


__all__ = ["ARROW_M_PER_N", "MIN_DRAWN_FORCE_N", "BodyTrack", "ForceTrack", "PointTrack", "Scene", "body_tracks",
           "build_scene", "cycle_percent", "force_tracks", "marker_tracks", "reference_tracks"]
