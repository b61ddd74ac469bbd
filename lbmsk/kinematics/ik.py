"""Inverse kinematics: per frame, the 20 coordinates minimising the weighted squared distances between
measured and model markers within Table 4's range of motion (:mod:`lbmsk.kinematics.solver`), each frame
warm-started from the previous one; the first from the pelvis pose fitted to the pelvis markers (Kabsch)
with the joints at 0.

Gaps are reported, not invented: a frame in which a segment has fewer visible markers than its joint
needs (pelvis 3; thigh and foot 2, their joint centre giving the third point; leg 1, the knee being a
hinge) has that segment's joint coordinates NaN in the result and an entry in ``gaps``. A frame with no
visible marker at all is an error naming the file and frame.

A fit that cannot be believed is an error, not a result: a frame whose marker RMS exceeds
``max_marker_rms`` (default 30 mm; a TRC in mm whose header says m gives metres) or a calibrated
landmark marker further than ``max_marker_offset`` (default 50 mm) from its landmark raises
:class:`~lbmsk.errors.MarkerFileError` naming the marker and frame. A coordinate that sits on a range
bound is reported (:class:`BoundContact`: share of frames, which bound, and how far the markers pull
beyond it: the frame re-solved with that bound removed); :func:`adjusted_bounds` widens, frees or fixes
bounds for a run.

The trunk: when the map has at least :data:`~lbmsk.kinematics.trunk.MIN_TORSO_MARKERS` markers on the
upper body that the trial carries, the three lumbar angles are solved after the 20 coordinates, from
the pelvis pose (:mod:`lbmsk.kinematics.trunk`; the legs' result does not depend on them), with the
same checks: the torso markers' RMS per frame against ``max_torso_marker_rms`` (default 80 mm: the
acromion markers ride on the shoulder girdle and the head on the neck, which the lumped upper body does
not model; on OpenSim's Gait2354 example the walk's acromion markers are 77 mm further apart than the
static trial's, so its torso markers fit with 49 mm RMS, the legs' with 10 mm; a ``max_marker_rms``
above it raises it too), a frame with fewer than 2 of
them visible a gap, the angles' bounds (+-90 deg) reported like the joints'. ``trunk_note`` says what
was done, or why the trunk was not solved. ``max_marker_offset`` checks Table 2's landmarks only: the
upper body's (acromions, head vertex) are mean places, 67-126 mm from the registered skin markers on
OpenSim's example.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from lbmsk.errors import ArgumentError, MarkerFileError
from lbmsk.kinematics.marker_kinematics import MarkerKinematics
from lbmsk.kinematics.marker_map import SEGMENTS, MarkerMap, read_marker_map
from lbmsk.kinematics.solver import fit_frame
from lbmsk.kinematics.trunk import MIN_TORSO_MARKERS, MIN_VISIBLE, TORSO_SEGMENT, fit_lumbar, ground_pose_of_pelvis, lumbar_bounds
from lbmsk.model import rotations
from lbmsk.model.coordinates import COORDINATE_NAMES, COORDINATES
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES
from lbmsk.model.markers import MarkerTrajectories
from lbmsk.model.multibody import Model

PELVIS_TRANSLATION_BOUND_M = 100.0
MIN_MARKERS = {"pelvis": 3, "thigh": 2, "leg": 1, "foot": 2}
_JOINT_SEGMENT = {"hip": "thigh", "knee": "leg", "ankle": "foot"}
DEFAULT_MAX_MARKER_RMS_M = 0.030
DEFAULT_MAX_MARKER_OFFSET_M = 0.050
DEFAULT_MAX_TORSO_MARKER_RMS_M = 0.080
BOUND_TOLERANCE_RAD = 1e-7  # the solver clips onto a bound exactly: a coordinate this close sits on it


@dataclasses.dataclass(frozen=True)
class BoundContact:
    """A coordinate that sits on one of its range bounds in some frames. ``bound_rad`` the bound;
    ``frames`` the frame indices; ``share`` of all frames; ``pull_rad`` how far beyond the bound the
    markers pull in the worst frame (that frame re-solved with the bound removed, in rad, >= 0) and
    ``pull_time`` its time (s)."""

    coordinate: str
    side: str  # "lower" or "upper"
    bound_rad: float
    frames: tuple[int, ...]
    share: float
    pull_rad: float
    pull_time: float

    def describe(self) -> str:
        beyond = math.degrees(self.bound_rad) + (-1.0 if self.side == "lower" else 1.0) * math.degrees(self.pull_rad)
        return (f"{self.coordinate} on its {self.side} bound {math.degrees(self.bound_rad):.1f} deg in "
                f"{len(self.frames)} frames ({100 * self.share:.0f} %); the markers pull it to {beyond:.1f} deg "
                f"({math.degrees(self.pull_rad):.1f} deg beyond at {self.pull_time:g} s)")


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
    bound_contacts: list[BoundContact] = dataclasses.field(default_factory=list)
    # The trunk (see the module doc): lumbar angles (n, 3) rad or None when not solved; the torso
    # markers used, their errors (n, k) m (NaN where missing) and RMS (n,) m; what was done.
    lumbar: np.ndarray | None = None
    lumbar_marker_names: tuple[str, ...] = ()
    lumbar_marker_error: np.ndarray | None = None
    lumbar_marker_rms: np.ndarray | None = None
    trunk_note: str = ""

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


def adjusted_bounds(model: Model, widen: dict[str, float] | None = None, free: list[str] | tuple[str, ...] = (),
                    fix: dict[str, float] | None = None, *, options: tuple[str, str, str] = ("widen", "free", "fix"),
                    ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`coordinate_bounds` with some joint bounds changed: ``widen`` {coordinate: rad} moves both
    bounds outward by that much; ``free`` removes them (+-pi); ``fix`` {coordinate: rad} holds the
    coordinate at that value (lower = upper). ArgumentError naming ``options`` (the argument or
    command-line option of each) for an unknown or pelvis coordinate, a negative widening, or one
    coordinate named twice."""
    lower, upper = coordinate_bounds(model)
    seen: dict[str, str] = {}

    def index(name: str, option: str) -> int:
        if name not in COORDINATE_NAMES[6:]:
            raise ArgumentError(option, f"'{name}' is not a joint coordinate ({', '.join(COORDINATE_NAMES[6:9])}, ...)")
        if name in seen:
            raise ArgumentError(option, f"{name} is also given to {seen[name]}")
        seen[name] = option
        return COORDINATE_NAMES.index(name)

    for name, amount in (widen or {}).items():
        i = index(name, options[0])
        if not math.isfinite(amount) or amount < 0.0:
            raise ArgumentError(options[0], f"{name}: widening {math.degrees(amount):g} deg must be >= 0")
        lower[i], upper[i] = max(lower[i] - amount, -math.pi), min(upper[i] + amount, math.pi)
    for name in free:
        i = index(name, options[1])
        lower[i], upper[i] = -math.pi, math.pi
    for name, value in (fix or {}).items():
        i = index(name, options[2])
        if not math.isfinite(value) or abs(value) > math.pi:
            raise ArgumentError(options[2], f"{name}: {math.degrees(value):g} deg is not within +-180 deg")
        lower[i] = upper[i] = value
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
    tilt, list_, rotation = (float(x) for x in rotations.zxy_angles(R))
    return tilt, list_, rotation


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
                       progress: Callable[[int, int], None] | None = None,
                       bounds: tuple[np.ndarray, np.ndarray] | None = None,
                       max_marker_rms: float | None = DEFAULT_MAX_MARKER_RMS_M,
                       max_marker_offset: float | None = DEFAULT_MAX_MARKER_OFFSET_M,
                       max_torso_marker_rms: float | None = DEFAULT_MAX_TORSO_MARKER_RMS_M) -> InverseKinematicsResult:
    """Joint angles of a marker trial with a subject marker map (every marker with a position).

    ``lanes``: 1 solves the frames one after the other through Pinocchio (:mod:`.solver`); more cut
    the trial into that many pieces solved together (:mod:`.lanes`); default one lane per
    ``FRAMES_PER_LANE`` frames (a trial under 12 frames is sequential). ``q0`` starts the first frame
    (sequential only). ``bounds`` (lower, upper) in rad/m replace :func:`coordinate_bounds` (see
    :func:`adjusted_bounds`). ``max_marker_rms`` / ``max_marker_offset`` / ``max_torso_marker_rms`` (m,
    None: no check): see the module docstring; the result's ``bound_contacts`` lists the coordinates
    (and lumbar angles) that sit on a bound."""
    marker_map = marker_map.for_motion()
    if max_marker_offset is not None:
        check_marker_offsets(model, marker_map, max_marker_offset)
    torso = marker_map.torso()
    torso = torso.subset(m for m in torso.markers if m.name in markers.labels)  # the trial's torso markers
    marker_map = marker_map.body()
    kin = kinematics_for_map(model, marker_map)
    measured = measured_for_map(markers, marker_map)
    weights = np.array([m.weight for m in marker_map.markers])
    lower, upper = coordinate_bounds(model) if bounds is None else (np.asarray(bounds[0], dtype=float),
                                                                   np.asarray(bounds[1], dtype=float))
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
    result = InverseKinematicsResult(markers.time.copy(), q_out, marker_map.names, error, rms,
                                     np.nanmax(error, axis=1), iterations, gaps, markers.source)
    if max_marker_rms is not None:
        check_marker_rms(result, max_marker_rms)
    result.bound_contacts = bound_contacts(kin, measured, weights, q_out, lower, upper, result.time)
    if max_torso_marker_rms is not None and max_marker_rms is not None:
        max_torso_marker_rms = max(max_torso_marker_rms, max_marker_rms)  # never stricter than the legs' limit
    solve_trunk(result, markers, torso, max_torso_marker_rms)
    return result


def solve_trunk(result: InverseKinematicsResult, markers: MarkerTrajectories, torso: MarkerMap,
                max_marker_rms: float | None) -> None:
    """The lumbar angles of ``result`` from the trial's ``torso`` markers (see the module doc), in place."""
    if len(torso.markers) < MIN_TORSO_MARKERS:
        have = f"{len(torso.markers)} ({', '.join(torso.names)})" if torso.markers else "none"
        result.trunk_note = (f"trunk not solved (lumbar angles not written): the marker map and trial share {have} "
                             f"of the {MIN_TORSO_MARKERS} torso markers (segment {TORSO_SEGMENT}) it needs")
        return
    torso.check_complete("inverse kinematics of the trunk")
    measured = measured_for_map(markers, torso)
    pelvis_known = np.isfinite(result.q[:, :6]).all(axis=1)
    measured[~pelvis_known] = np.nan  # no pelvis, no trunk (the frame is a gap already)
    R, p = ground_pose_of_pelvis(np.nan_to_num(result.q))
    weights = np.array([m.weight for m in torso.markers])
    fit = fit_lumbar(R, p, np.array([m.position for m in torso.markers]), measured, weights)
    for frame in np.flatnonzero(pelvis_known & (fit.visible < MIN_VISIBLE)):
        result.gaps.append(Gap(int(frame), float(result.time[frame]), TORSO_SEGMENT, int(fit.visible[frame]), MIN_VISIBLE))
    result.lumbar, result.lumbar_marker_names = fit.angles, torso.names
    result.lumbar_marker_error, result.lumbar_marker_rms = fit.error, fit.rms
    if max_marker_rms is not None:
        check_rms(result.source, result.time, fit.rms, fit.error, torso.names, max_marker_rms, "torso ",
                  "--max-torso-marker-rms MM', max_torso_marker_rms=")
    result.bound_contacts += lumbar_bound_contacts(R, p, torso, measured, fit.angles, result.time)
    result.trunk_note = (f"trunk solved from {len(torso.markers)} torso markers ({', '.join(torso.names)}): "
                         f"RMS mean {1000 * float(np.nanmean(fit.rms)):.1f} mm, worst frame "
                         f"{1000 * float(np.nanmax(fit.rms)):.1f} mm")


def lumbar_bound_contacts(R: np.ndarray, p: np.ndarray, torso: MarkerMap, measured: np.ndarray, angles: np.ndarray,
                          time: np.ndarray) -> list[BoundContact]:
    """The lumbar angles that sit on a bound (:func:`bound_contacts` for the trunk)."""
    lower, upper = lumbar_bounds()
    u = np.array([m.position for m in torso.markers])
    weights = np.array([m.weight for m in torso.markers])
    contacts = []
    for j, name in enumerate(LUMBAR_COORDINATE_NAMES):
        for side, bound in (("lower", lower), ("upper", upper)):
            frames = np.flatnonzero(np.abs(angles[:, j] - bound[j]) <= BOUND_TOLERANCE_RAD)
            if not frames.size:
                continue
            freed_lower, freed_upper = lower.copy(), upper.copy()
            (freed_lower if side == "lower" else freed_upper)[j] = -math.pi if side == "lower" else math.pi
            free = fit_lumbar(R[frames], p[frames], u, measured[frames], weights, (freed_lower, freed_upper))
            pulls = np.abs(free.angles[:, j] - bound[j])
            worst = int(np.argmax(pulls))
            contacts.append(BoundContact(name, side, float(bound[j]), tuple(int(f) for f in frames),
                                         frames.size / angles.shape[0], float(pulls[worst]), float(time[frames[worst]])))
    return contacts


def check_marker_offsets(model: Model, marker_map: MarkerMap, limit_m: float) -> None:
    """MarkerFileError naming the first landmark marker of ``marker_map`` placed further than ``limit_m``
    from its model landmark (a calibration that went wrong, or a marker on the wrong landmark)."""
    frames = {frame.name: frame for frame in model.skeleton.landmarks}
    for spec in marker_map.markers:
        frame = frames.get(spec.landmark or "")
        if frame is None or spec.position is None or frame.parent != spec.segment:
            continue
        offset = float(np.linalg.norm(np.asarray(spec.position) - np.asarray(frame.position)))
        if offset > limit_m:
            raise MarkerFileError(marker_map.source or "marker map", f"calibrated marker {spec.name} is "
                                  f"{1000 * offset:.1f} mm from its landmark {spec.landmark} (limit "
                                  f"{1000 * limit_m:g} mm: check the static trial and the marker map, or accept "
                                  "a larger offset with 'lbmsk ik --max-marker-offset MM', max_marker_offset= in the library)", column=spec.name)


def check_marker_rms(result: InverseKinematicsResult, limit_m: float) -> None:
    """MarkerFileError naming the worst frame (time) and its worst marker when a frame's marker RMS
    exceeds ``limit_m``: such a fit is not a measurement (wrong units, wrong lab axes, another subject)."""
    check_rms(result.source, result.time, result.marker_rms, result.marker_error, result.marker_names, limit_m)


def check_rms(source: Path | None, time: np.ndarray, rms: np.ndarray, error: np.ndarray, names: tuple[str, ...],
              limit_m: float, what: str = "", options: str = "--max-marker-rms MM', max_marker_rms=") -> None:
    """:func:`check_marker_rms` for one set of markers (``what`` names them in the message)."""
    with np.errstate(invalid="ignore"):
        over = np.flatnonzero(rms > limit_m)
    if not over.size:
        return
    worst = int(over[np.argmax(rms[over])])
    marker = names[int(np.nanargmax(error[worst]))]
    raise MarkerFileError(source or "marker data", f"{over.size} of {time.size} frames fit the "
                          f"{what}markers with RMS above {1000 * limit_m:g} mm; worst frame {worst + 1} (t = "
                          f"{time[worst]:g} s): RMS {1000 * rms[worst]:.1f} mm, marker "
                          f"{marker} {1000 * np.nanmax(error[worst]):.1f} mm off (check the units "
                          "(--marker-units), lab axes and subject, or accept a larger RMS with 'lbmsk ik "
                          f"{options} in the library)", column=marker)


def bound_contacts(kin: MarkerKinematics, measured: np.ndarray, weights: np.ndarray, q: np.ndarray,
                   lower: np.ndarray, upper: np.ndarray, time: np.ndarray) -> list[BoundContact]:
    """The joint coordinates that sit on a bound, with how far the markers pull beyond it: each such
    frame is re-solved from its solution with that one bound removed (the others kept)."""
    contacts = []
    n = q.shape[0]
    for j in range(6, q.shape[1]):
        for side, bound in (("lower", lower), ("upper", upper)):
            if lower[j] == upper[j]:
                continue  # a fixed coordinate is held on purpose
            frames = np.flatnonzero(np.abs(q[:, j] - bound[j]) <= BOUND_TOLERANCE_RAD)
            if not frames.size:
                continue
            freed_lower, freed_upper = lower.copy(), upper.copy()
            (freed_lower if side == "lower" else freed_upper)[j] = -math.pi if side == "lower" else math.pi
            pulls = np.array([abs(fit_frame(kin, measured[f], weights, q[f], freed_lower, freed_upper).q[j] - bound[j])
                              for f in frames])
            worst = int(np.argmax(pulls))
            contacts.append(BoundContact(COORDINATE_NAMES[j], side, float(bound[j]), tuple(int(f) for f in frames),
                                         frames.size / n, float(pulls[worst]), float(time[frames[worst]])))
    return contacts


def bounds_message(result: InverseKinematicsResult) -> str:
    """One line per coordinate on a bound (empty when none is)."""
    return "\n".join(contact.describe() for contact in result.bound_contacts)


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
                         f"{1000 * float(np.max(result.marker_rms)):.1f} mm"]
                  + [f"inverse kinematics: {contact.describe()}" for contact in result.bound_contacts]
                  + ([f"inverse kinematics: {result.trunk_note}"] if result.trunk_note else []),
                  lumbar=None if result.lumbar is None else result.lumbar.copy(),
                  lumbar_origin="" if result.lumbar is None else "inverse kinematics")


def motion_from_marker_file(model: Model, marker_path: str | Path, subject_markers: str | Path, *,
                            lab_axes: str | None = None, time_range: tuple[float, float] | None = None,
                            units: str | None = None,
                            progress: Callable[[int, int], None] | None = None):
    """Read a .trc/.c3d marker file and a subject marker file, run inverse kinematics, return the Motion.
    ``units`` (mm, cm, m) overrides a TRC header's Units."""
    # deferred for start-up: lbmsk.io.markers 2 ms
    from lbmsk.io.markers import read_marker_file

    markers = read_marker_file(marker_path, lab_axes, units)
    if time_range is not None:
        markers = markers.between(*time_range)
        if markers.n_frames == 0:
            raise MarkerFileError(marker_path, f"no frames between {time_range[0]:g} and {time_range[1]:g} s")
    return motion_from_markers(model, markers, subject_markers, progress=progress)


def motion_from_markers(model: Model, markers: MarkerTrajectories, subject_markers: str | Path, *,
                        progress: Callable[[int, int], None] | None = None):
    """Inverse kinematics of marker trajectories (:class:`~lbmsk.model.markers.MarkerTrajectories`)
    with a subject marker file; the Motion. Without torso markers, a model with the upper body holds
    the trunk at the file's static lumbar angles (its [lumbar] table), with a note."""

    # deferred for start-up: lbmsk.kinematics.trunk 0 ms (ik imports it)
    from lbmsk.kinematics.trunk import hold_static_lumbar

    marker_map = read_marker_map(subject_markers, model.skeleton, model.subject.height, sex=model.subject.sex)
    motion = motion_from_ik(inverse_kinematics(model, markers, marker_map, progress=progress))
    if motion.lumbar is None and marker_map.static_lumbar is not None and model.anthropometry.upper_body is not None:
        hold_static_lumbar(motion, marker_map.static_lumbar, subject_markers)
    return motion
