"""Inverse kinematics: per frame, the 20 coordinates minimising the weighted squared distances between
measured and model markers within Table 4's range of motion (:mod:`lbmsk.kinematics.solver`), each frame
warm-started from the previous one; the first from the pelvis pose fitted to the pelvis markers (Kabsch)
with the joints at 0.

Gaps are reported, not invented: a frame in which a segment has fewer visible markers than its joint
needs (pelvis 3; thigh and foot 2, their joint centre giving the third point; leg 1, the knee being a
hinge) has that segment's joint coordinates NaN in the result and an entry in ``gaps``. A frame with no
visible marker at all is an error naming the file and frame.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from lbmsk.errors import MarkerFileError
from lbmsk.kinematics.marker_kinematics import MarkerKinematics
from lbmsk.kinematics.marker_map import SEGMENTS, MarkerMap, read_marker_map
from lbmsk.kinematics.solver import fit_frame
from lbmsk.model.coordinates import COORDINATE_NAMES, COORDINATES
from lbmsk.model.markers import MarkerTrajectories
from lbmsk.model.multibody import Model

PELVIS_TRANSLATION_BOUND_M = 100.0
MIN_MARKERS = {"pelvis": 3, "thigh": 2, "leg": 1, "foot": 2}
_JOINT_SEGMENT = {"hip": "thigh", "knee": "leg", "ankle": "foot"}


@dataclasses.dataclass
class Gap:
    frame: int
    time: float
    segment: str
    visible: int  # markers seen on the segment
    needed: int


@dataclasses.dataclass
class InverseKinematicsResult:
    """``q`` (n, 20) in model order (m, rad), NaN where a gap leaves a coordinate undetermined;
    ``marker_rms`` / ``marker_max`` (n,) in m over the visible markers; ``marker_error`` (n, m) in m
    (NaN where missing); ``marker_names`` the m markers used."""

    time: np.ndarray
    q: np.ndarray
    marker_names: tuple[str, ...]
    marker_error: np.ndarray
    marker_rms: np.ndarray
    marker_max: np.ndarray
    iterations: np.ndarray
    gaps: list[Gap]
    source: Path | None = None

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return COORDINATE_NAMES


def segment_of_coordinate(index: int) -> str:
    coord = COORDINATES[index]
    return "pelvis" if coord.joint == "pelvis" else f"{_JOINT_SEGMENT[coord.joint]}_{coord.side}"


def coordinate_bounds(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) for q: Table 4's ROM for the joints, +-100 m and +-pi for the pelvis."""
    lower = model.pin_model.lowerPositionLimit.copy()
    upper = model.pin_model.upperPositionLimit.copy()
    lower[:3], upper[:3] = -PELVIS_TRANSLATION_BOUND_M, PELVIS_TRANSLATION_BOUND_M
    lower[3:6], upper[3:6] = -math.pi, math.pi
    return lower, upper


def measured_for_map(markers: MarkerTrajectories, marker_map: MarkerMap) -> np.ndarray:
    """(n, m, 3) measured positions in the map's marker order; MarkerFileError naming a marker the
    file lacks."""
    columns = []
    for spec in marker_map.markers:
        if spec.name not in markers.labels:
            raise MarkerFileError(markers.source or "marker data", f"no marker '{spec.name}' that the marker map "
                                  f"{marker_map.source or ''} names", column=spec.name)
        columns.append(markers.labels.index(spec.name))
    return markers.ground_p_markers[:, columns, :]


def kinematics_for_map(model: Model, marker_map: MarkerMap) -> MarkerKinematics:
    marker_map.check_complete("inverse kinematics")
    return MarkerKinematics(model, [m.segment for m in marker_map.markers],
                            np.array([m.position for m in marker_map.markers]))


def zxy_angles(R: np.ndarray) -> tuple[float, float, float]:
    """(tilt, list, rotation) with R = Rz(tilt) Rx(list) Ry(rotation) (the pelvis's body-fixed order)."""
    list_ = math.asin(max(-1.0, min(1.0, R[2, 1])))
    return math.atan2(-R[0, 1], R[1, 1]), list_, math.atan2(-R[2, 0], R[2, 2])


def kabsch(local: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) minimising |R local + t - measured|^2 over the rows (proper rotation)."""
    a, b = local.mean(axis=0), measured.mean(axis=0)
    u, _, vt = np.linalg.svd((measured - b).T @ (local - a))
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    R = u @ np.diag([1.0, 1.0, d]) @ vt
    return R, b - R @ a


def pelvis_start(marker_map: MarkerMap, measured: np.ndarray) -> np.ndarray:
    """q with the pelvis placed on the visible pelvis markers (>= 3) and the joints at 0."""
    q = np.zeros(len(COORDINATE_NAMES))
    rows = [k for k, m in enumerate(marker_map.markers) if m.segment == "pelvis" and not np.isnan(measured[k]).any()]
    if len(rows) >= 3:
        R, t = kabsch(np.array([marker_map.markers[k].position for k in rows]), measured[rows])
        q[:3] = t
        q[3:6] = zxy_angles(R)
    else:
        visible = measured[~np.isnan(measured).any(axis=1)]
        q[:3] = visible.mean(axis=0) if visible.size else 0.0
    return q


def segment_marker_counts(marker_map: MarkerMap, visible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, 7) visible markers per segment of :data:`SEGMENTS` in each frame, and (7,) the number needed."""
    onehot = np.array([[m.segment == segment for segment in SEGMENTS] for m in marker_map.markers], dtype=float)
    needed = np.array([MIN_MARKERS[segment.split("_")[0]] for segment in SEGMENTS])
    return (visible.astype(float) @ onehot).astype(int), needed


FRAMES_PER_LANE = 6  # a lane's first frame starts cold (pelvis on its markers, joints at 0): 6 frames amortise it
MAX_LANES = 256


def default_lanes(n_frames: int) -> int:
    return int(max(1, min(MAX_LANES, n_frames // FRAMES_PER_LANE)))


def inverse_kinematics(model: Model, markers: MarkerTrajectories, marker_map: MarkerMap, *,
                       q0: np.ndarray | None = None, lanes: int | None = None,
                       progress: Callable[[int, int], None] | None = None) -> InverseKinematicsResult:
    """Joint angles of a marker trial with a subject marker map (every marker with a position).

    ``lanes``: 1 solves the frames one after the other through Pinocchio (:mod:`.solver`); more cut
    the trial into that many pieces solved together (:mod:`.lanes`); default one lane per
    ``FRAMES_PER_LANE`` frames (a trial under 12 frames is sequential). ``q0`` starts the first frame
    (sequential only)."""
    marker_map = marker_map.for_motion()
    kin = kinematics_for_map(model, marker_map)
    measured = measured_for_map(markers, marker_map)
    weights = np.array([m.weight for m in marker_map.markers])
    lower, upper = coordinate_bounds(model)
    n, m = measured.shape[0], measured.shape[1]
    visible = ~np.isnan(measured).any(axis=2)
    empty = np.flatnonzero(~visible.any(axis=1))
    if empty.size:
        k = int(empty[0])
        raise MarkerFileError(markers.source or "marker data", f"frame {k + 1} (t = {markers.time[k]:g} s): all "
                              f"{m} mapped markers are missing ({empty.size} such frames)")
    q_out = np.zeros((n, len(COORDINATE_NAMES)))
    error = np.full((n, m), np.nan)
    iterations = np.zeros(n, dtype=int)
    gaps: list[Gap] = []
    segment_of = np.array([segment_of_coordinate(i) for i in range(len(COORDINATE_NAMES))])
    counts, needed = segment_marker_counts(marker_map, visible)
    lanes = default_lanes(n) if lanes is None else int(lanes)
    if lanes > 1 and q0 is None:
        # deferred for start-up: lbmsk.kinematics.lanes 3 ms
        from lbmsk.kinematics.lanes import LaneKinematics, solve_in_lanes

        lane_kin = LaneKinematics(model, [s.segment for s in marker_map.markers],
                                  np.array([s.position for s in marker_map.markers]))
        q_all, p_all, iterations = solve_in_lanes(lane_kin, measured, weights, lower, upper,
                                                  lambda f: pelvis_start(marker_map, measured[f]), lanes, progress)
        q_out[:] = q_all
        diff = np.linalg.norm(p_all - measured, axis=2)
        error[visible] = diff[visible]
    else:
        q = np.asarray(q0, dtype=float) if q0 is not None else pelvis_start(marker_map, measured[0])
        previous = None
        for i in range(n):
            # warm start: the previous frame's solution extrapolated linearly (constant velocity)
            start = q if previous is None else np.clip(2.0 * q - previous, lower, upper)
            fit = fit_frame(kin, measured[i], weights, start, lower, upper)
            previous, q = q, fit.q
            q_out[i] = q
            iterations[i] = fit.iterations
            error[i, visible[i]] = np.linalg.norm(fit.ground_p_model[visible[i]] - measured[i, visible[i]], axis=1)
            if progress is not None and (i % 50 == 0 or i == n - 1):
                progress(i + 1, n)
    for frame in np.flatnonzero((counts < needed).any(axis=1)):
        for s in np.flatnonzero(counts[frame] < needed):
            segment = SEGMENTS[s]
            gaps.append(Gap(int(frame), float(markers.time[frame]), segment, int(counts[frame, s]), int(needed[s])))
            q_out[frame, segment_of == segment] = np.nan
            if segment == "pelvis":
                q_out[frame] = np.nan
    rms = np.sqrt(np.nanmean(error**2, axis=1))
    return InverseKinematicsResult(markers.time.copy(), q_out, marker_map.names, error, rms,
                                   np.nanmax(error, axis=1), iterations, gaps, markers.source)


def gaps_message(result: InverseKinematicsResult, limit: int = 3) -> str:
    """One line describing the first gaps (frame, time, segment, markers seen/needed)."""
    parts = [f"frame {g.frame + 1} (t = {g.time:g} s) {g.segment}: {g.visible} of {g.needed} markers"
             for g in result.gaps[:limit]]
    more = f" and {len(result.gaps) - limit} more" if len(result.gaps) > limit else ""
    return "; ".join(parts) + more


def motion_from_ik(result: InverseKinematicsResult):
    """The IK result as a :class:`lbmsk.model.motion.Motion`; MarkerFileError naming the first frames
    whose segments lacked markers (a gap is not invented)."""
    # deferred for start-up: lbmsk.model.motion 2 ms
    from lbmsk.model.motion import Motion

    if result.gaps:
        raise MarkerFileError(result.source or "marker data", f"too few markers to place a segment: "
                              f"{gaps_message(result)} (choose a time range without gaps)")
    return Motion(result.time.copy(), result.q.copy(), source=result.source,
                  notes=[f"inverse kinematics of {len(result.marker_names)} markers: marker RMS mean "
                         f"{1000 * float(np.mean(result.marker_rms)):.1f} mm, worst frame "
                         f"{1000 * float(np.max(result.marker_rms)):.1f} mm"])


def motion_from_marker_file(model: Model, marker_path: str | Path, subject_markers: str | Path, *,
                            lab_axes: str | None = None, time_range: tuple[float, float] | None = None,
                            progress: Callable[[int, int], None] | None = None):
    """Read a .trc/.c3d marker file and a subject marker file, run inverse kinematics, return the Motion."""
    # deferred for start-up: lbmsk.io.markers 2 ms
    from lbmsk.io.markers import read_marker_file

    markers = read_marker_file(marker_path, lab_axes)
    if time_range is not None:
        markers = markers.between(*time_range)
        if markers.n_frames == 0:
            raise MarkerFileError(marker_path, f"no frames between {time_range[0]:g} and {time_range[1]:g} s")
    return motion_from_markers(model, markers, subject_markers, progress=progress)


def motion_from_markers(model: Model, markers: MarkerTrajectories, subject_markers: str | Path, *,
                        progress: Callable[[int, int], None] | None = None):
    """Inverse kinematics of marker trajectories (:class:`~lbmsk.model.markers.MarkerTrajectories`)
    with a subject marker file; the Motion."""

    marker_map = read_marker_map(subject_markers, model.skeleton, model.subject.height)
    return motion_from_ik(inverse_kinematics(model, markers, marker_map, progress=progress))
