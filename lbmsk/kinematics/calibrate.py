"""Marker registration from a static trial: the subject marker file that inverse kinematics uses.

1. The static trial is averaged over its frames (missing samples left out).
2. The pose is solved from the markers whose place is known: anatomical markers on Table 2 landmarks
   (the model's landmark is the marker's place) and markers with an a-priori place in the map
   (e.g. the pelvis markers, which no Table 2 landmark carries), with a faint pull of the joints
   towards 0 (``STATIC_REGULARISATION``: a standing trial leaves some rotations weakly determined).
3. Every technical marker (no landmark), and by default every anatomical marker that motion trials
   also carry (``register_landmarks``), gets its place in its segment's frame from that pose:
   ``segment_p = segment_R_ground (ground_p_mean - ground_p_segment)``; anatomical markers keep the model's.
Residuals: for the markers of step 2, the distance between model and measured marker at the pose (m);
for the technical markers, the RMS movement of the marker about its mean over the static trial (m).
The height estimate (optional): the model's geometry is proportional to height (Tables 2-3), so the
least-squares scale between the model's anatomical markers and the measured ones about their centroids,
iterated with the model rebuilt at the scaled height, estimates it; more than ``HEIGHT_TOLERANCE`` (3 %)
from the given height, a PlausibilityWarning says so with both figures: the height (or the marker map)
is wrong, and a model scaled from it alone misplaces the joints.

Segment scaling (``scale_segments``): each segment's scale factor is a distance the static trial gives
divided by the same distance in the height-scaled model (as OpenSim's scale tool does with marker
pairs), the mean markers of each trial being used:

- pelvis: the ASIS distance (the widest left-right pair of pelvis markers with an a-priori place);
- thigh: hip joint centre to the knee epicondyle midpoint (LFE, MFE; one epicondyle alone if the map
  has one). The hip joint centre is the model's (Table 2, times the pelvis factor) placed by the
  pelvis markers' a-priori places (rigid fit, >= 3 markers);
- leg: knee epicondyle midpoint to the malleolus midpoint (LM, SPH; or one of them);
- foot: heel (CAL) to toe tip (TTII), as OpenSim's gait2354 setup measures it. The skin markers sit
  off these landmarks (the heel marker behind the calcaneus), so the foot factor runs high; a factor
  more than ``SCALE_TOLERANCE`` from 1 is warned about, and ``scale_segments`` may name the segments
  to scale (e.g. pelvis, thigh, leg) to keep the others height-scaled.

A segment whose markers the map or the trial lacks is not scaled (its reason is reported) and keeps
the subject's factor (1: height-scaled). The model is then rebuilt with the factors
(``Subject.segment_scale``; :mod:`lbmsk.model.anthropometry` keeps the paper's masses and scales the
inertia with the length squared), the a-priori marker places of each segment are scaled with it, and
the markers are registered on that model.

The trunk (markers on segment ``upper_body``, :mod:`lbmsk.kinematics.trunk`): after the legs' static
pose, the static lumbar angles are solved from the torso markers with a place (the acromion and head
vertex landmarks, or a-priori positions; at least 2, the LJC being the third point) about the pelvis
of that pose, and the torso markers are registered in the upper body's frame at that posture like the
others (technical ones always, landmark ones with ``register_landmarks``). The angles are the
result's ``lumbar_static`` and the subject marker file's ``[lumbar] static_deg``; torso markers that the
static trial lacks are left out (``trunk_note`` says so). The legs' registration does not depend on
them.

Several static trials: each is registered separately (on the same, scaled, model) and the marker
places (segment frames) are averaged; the scale factors and height estimates are the means of the
trials'. Each marker's movement between trials is the distance between its mean place in its
segment's frame (from each trial's static pose) in trial k and in the first trial.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Collection, Sequence

import numpy as np
import pinocchio as pin

from lbmsk.errors import ArgumentError, MarkerFileError, PlausibilityWarning
from lbmsk.kinematics.ik import coordinate_bounds, kabsch, kinematics_for_map, measured_for_map, pelvis_start
from lbmsk.kinematics.marker_map import MarkerMap, MarkerSpec
from lbmsk.kinematics.solver import fit_frame
from lbmsk.kinematics.trunk import MIN_VISIBLE, TORSO_SEGMENT, fit_lumbar, ground_pose_of_pelvis
from lbmsk.model.lumbar import pelvis_R_upper_body
from lbmsk.model.markers import MarkerTrajectories
from lbmsk.model.multibody import Model, build_model
from lbmsk.model.subject import SCALED_SEGMENTS, Subject

STATIC_REGULARISATION = 1e-2  # cost of 1 rad^2 of joint angle in weighted m^2: 10 deg ~ 1.7 cm of residual
# Relative disagreement of the estimated height that is warned about: 3 % (5 cm at 1.75 m) already
# puts the segments several cm off and the pelvis tens of degrees off in tilt (issue 23).
HEIGHT_TOLERANCE = 0.03
# Landmark sets whose marker midpoint is a segment end, best first (one epicondyle/malleolus alone
# when the map has only the lateral marker, as Plug-in Gait does).
_KNEE = (("LFE", "MFE"), ("LFE",), ("MFE",))
_ANKLE = (("LM", "SPH"), ("LM",), ("SPH",))
_MIRROR_TOLERANCE_M = 0.01  # a left-right pelvis pair: a-priori places mirror images within 1 cm
# A factor this far from 1 is warned about: segment length / height varies by a few % between adults,
# so it more likely says that the markers sit off the landmarks they are mapped to (on the real
# OpenSim subject the heel and toe-tip markers give a foot ~25 % longer than Table 2's CAL to TTII).
SCALE_TOLERANCE = 0.15


@dataclasses.dataclass(frozen=True)
class SegmentScale:
    """One segment's scale factor: ``measured`` / ``model`` (m), the distance ``definition`` names in
    the static trial(s) and in the height-scaled model; ``factor`` None when it could not be measured
    (``reason``), the segment then keeping the subject's factor."""

    segment: str
    factor: float | None
    definition: str
    measured: float | None = None  # m, mean over the trials
    model: float | None = None  # m, height-scaled model
    reason: str = ""


@dataclasses.dataclass(frozen=True)
class MarkerMovement:
    """How far a marker moved between static trials: ``movement[k]`` (m) is the distance between its
    mean place in its segment's frame in trial k + 2 and in the first trial."""

    name: str
    segment: str
    movement: tuple[float, ...]

    @property
    def largest(self) -> float:
        """m, the largest movement from the first trial."""
        return max(self.movement, default=0.0)


@dataclasses.dataclass
class MarkerResidual:
    name: str
    kind: str  # "landmark", "a priori" or "technical"
    segment: str
    residual: float  # m (see the module doc)


@dataclasses.dataclass
class CalibrationResult:
    marker_map: MarkerMap  # every marker with its position (m, segment frame)
    q_static: np.ndarray  # the static pose (model order, m and rad); of the first trial when several
    residuals: list[MarkerResidual]  # mean over the trials
    height_estimate: float | None  # m, mean over the trials
    subject: Subject | None = None  # the subject the markers are registered on (with its segment scale)
    segment_scales: tuple[SegmentScale, ...] = ()  # with scale_segments
    movement: tuple[MarkerMovement, ...] = ()  # with several trials, every marker
    trials: int = 1
    height_estimates: tuple[float, ...] = ()  # m, per trial
    lumbar_static: np.ndarray | None = None  # (3,) rad, the static lumbar angles (mean over the trials); None: no trunk
    trunk_note: str = ""

    @property
    def pose_rms(self) -> float:
        """m, RMS residual of the markers the legs' pose was solved from."""
        values = [r.residual for r in self.residuals if r.kind != "technical" and r.segment != TORSO_SEGMENT]
        return float(np.sqrt(np.mean(np.square(values)))) if values else 0.0

    @property
    def trunk_pose_rms(self) -> float | None:
        """m, RMS residual of the torso markers the static lumbar angles were solved from (None: no trunk)."""
        values = [r.residual for r in self.residuals if r.kind != "technical" and r.segment == TORSO_SEGMENT]
        return float(np.sqrt(np.mean(np.square(values)))) if values else None


def _mean_positions(static: MarkerTrajectories, marker_map: MarkerMap) -> tuple[np.ndarray, np.ndarray]:
    measured = measured_for_map(static, marker_map)
    seen = ~np.isnan(measured).any(axis=2)
    for k, spec in enumerate(marker_map.markers):
        if not seen[:, k].any():
            raise MarkerFileError(static.source or "static trial", "missing in every frame of the static trial",
                                  column=spec.name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(measured, axis=0)
        spread = np.sqrt(np.nanmean(np.sum((measured - mean) ** 2, axis=2), axis=0))
    return mean, spread


def _register(model: Model, mean: np.ndarray, spread: np.ndarray, marker_map: MarkerMap, register_landmarks: bool,
              regularisation: float) -> tuple[CalibrationResult, np.ndarray]:
    """One trial's registration from its mean marker positions (see the module doc); also each
    marker's mean place in its segment's frame at the static pose, (m, 3) in m."""
    placed_rows = [k for k, m in enumerate(marker_map.markers) if m.position is not None]
    placed = MarkerMap(tuple(marker_map.markers[k] for k in placed_rows), marker_map.source)
    if not placed.markers:
        raise MarkerFileError(marker_map.source or "marker map", "no anatomical marker (landmark) and no a-priori "
                              "position: the static pose cannot be solved")
    kin = kinematics_for_map(model, placed)
    lower, upper = coordinate_bounds(model)
    q0 = pelvis_start(placed, mean[placed_rows])
    weights = np.array([m.weight for m in placed.markers])
    fit = fit_frame(kin, mean[placed_rows], weights, q0, lower, upper, regularisation=regularisation)
    pin.forwardKinematics(model.pin_model, kin.pin_data, fit.q)
    body_joint = model.body_joint
    specs: list[MarkerSpec] = []
    residuals: list[MarkerResidual] = []
    local = np.zeros((len(marker_map.markers), 3))
    model_p = dict(zip(placed.names, fit.ground_p_model))
    for k, spec in enumerate(marker_map.markers):
        placement = kin.pin_data.oMi[body_joint[spec.segment]]
        local[k] = placement.rotation.T @ (mean[k] - placement.translation)
        if spec.landmark is not None:
            if register_landmarks and not spec.static_only:
                spec = dataclasses.replace(spec, position=local[k])
            specs.append(spec)
            residuals.append(MarkerResidual(spec.name, "landmark", spec.segment,
                                            float(np.linalg.norm(model_p[spec.name] - mean[k]))))
            continue
        specs.append(dataclasses.replace(spec, position=local[k]))
        if spec.position is not None:
            residuals.append(MarkerResidual(spec.name, "a priori", spec.segment,
                                            float(np.linalg.norm(model_p[spec.name] - mean[k]))))
        else:
            residuals.append(MarkerResidual(spec.name, "technical", spec.segment, float(spec_spread(spread, k))))
    return CalibrationResult(MarkerMap(tuple(specs), marker_map.source), fit.q, residuals, None, model.subject), local


def calibrate(model: Model, static: MarkerTrajectories | Sequence[MarkerTrajectories], marker_map: MarkerMap, *,
              estimate_height: bool = False, height_tolerance: float = HEIGHT_TOLERANCE,
              register_landmarks: bool = True, regularisation: float = STATIC_REGULARISATION,
              scale_segments: bool | Collection[str] = False) -> CalibrationResult:
    """Register a marker map on a subject's static trial, or on several (averaged), see the module doc.
    ``register_landmarks``: anatomical markers that the motion trials also carry (not ``static``) get,
    for inverse kinematics, their place measured in the static pose, as OpenSim's marker placement does
    (the skin marker sits off the bony landmark: heel and toe markers by several cm); False keeps the
    model's landmark. ``regularisation``: the pull of the joints towards 0 in the static pose
    (weighted m^2 per rad^2). ``scale_segments``: scale the segments from the static trial(s) first
    (``result.subject`` carries the factors, ``result.segment_scales`` how each was measured); True for
    all, or the segments to scale ("pelvis", "thigh" for both sides, "thigh_r", ...)."""
    trials = [static] if isinstance(static, MarkerTrajectories) else list(static)
    if not trials:
        raise ArgumentError("static", "no static trial given")
    full_map = marker_map
    marker_map = full_map.body()
    means, spreads = zip(*(_mean_positions(trial, marker_map) for trial in trials))
    subject = model.subject
    heights: list[float] = []
    if estimate_height:
        heights = [h for h in (_height_estimate(model, marker_map, mean, regularisation) for mean in means)
                   if h is not None]
        height = float(np.mean(heights)) if heights else None
        given = subject.height
        where = trials[0].source or "static trial" if len(trials) == 1 else f"{len(trials)} static trials"
        if height is not None and abs(height / given - 1.0) > height_tolerance:
            warnings.warn(f"{where}: the markers suggest a height of {height:.3f} m, {100 * (height / given - 1):+.1f} % "
                          f"from the subject's {given:g} m (more than {100 * height_tolerance:g} %): check the height "
                          "or the marker map (--scale-segments measures the segments instead)",
                          PlausibilityWarning, stacklevel=2)
    scales: tuple[SegmentScale, ...] = ()
    if scale_segments:
        scales = segment_scale_factors(model, marker_map, means, None if scale_segments is True else scale_segments)
        for scale in scales:
            if scale.factor is not None and abs(scale.factor - 1.0) > SCALE_TOLERANCE:
                warnings.warn(f"{scale.segment}: scale factor {scale.factor:.3f} ({scale.definition}: "
                              f"{1000 * (scale.measured or 0.0):.1f} mm measured, {1000 * (scale.model or 0.0):.1f} mm "
                              f"at the height) is more than {100 * SCALE_TOLERANCE:g} % from 1: the markers may sit off "
                              "their landmarks; check the map, or scale only the other segments (--scale-only)", PlausibilityWarning,
                              stacklevel=2)
        factors = dict(subject.segment_scale)
        factors.update({s.segment: s.factor for s in scales if s.factor is not None})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the subject's range warnings were given when it was made
            scaled = build_model(dataclasses.replace(subject, segment_scale=tuple(factors.items())))
        marker_map = rescaled_map(marker_map, model, scaled)
        model = scaled
    results, local = zip(*(_register(model, mean, spread, marker_map, register_landmarks, regularisation)
                           for mean, spread in zip(means, spreads)))
    results, local = _with_trunk(model, trials, full_map.torso(), list(results), list(local), register_landmarks)
    first = results[0]
    if len(results) == 1:
        return dataclasses.replace(first, height_estimate=heights[0] if heights else None,
                                   segment_scales=scales, height_estimates=tuple(heights))
    places = np.mean(np.array([[np.full(3, np.nan) if m.position is None else m.position for m in r.marker_map.markers]
                               for r in results], dtype=float), axis=0)
    specs = tuple(dataclasses.replace(m, position=None if m.position is None else places[k])
                  for k, m in enumerate(first.marker_map.markers))
    residuals = [dataclasses.replace(r, residual=float(np.mean([other.residuals[k].residual for other in results])))
                 for k, r in enumerate(first.residuals)]
    movement = tuple(MarkerMovement(spec.name, spec.segment,
                                    tuple(float(np.linalg.norm(trial[k] - local[0][k])) for trial in local[1:]))
                     for k, spec in enumerate(first.marker_map.markers))
    lumbar = None if first.lumbar_static is None else np.mean(np.array([r.lumbar_static for r in results], dtype=float), axis=0)
    return CalibrationResult(MarkerMap(specs, first.marker_map.source, lumbar), first.q_static, residuals,
                             float(np.mean(heights)) if heights else None, model.subject, scales, movement,
                             len(results), tuple(heights), lumbar, first.trunk_note)


def _with_trunk(model: Model, trials: list[MarkerTrajectories], torso: MarkerMap, results: list[CalibrationResult],
                local: list[np.ndarray], register_landmarks: bool) -> tuple[list[CalibrationResult], list[np.ndarray]]:
    """Each trial's result with its static lumbar angles and torso markers (see the module doc)."""
    if not torso.markers:
        return results, local
    present = torso.subset(m for m in torso.markers if all(m.name in trial.labels for trial in trials))
    left_out = [m.name for m in torso.markers if m.name not in present.names]
    placed = [k for k, m in enumerate(present.markers) if m.position is not None]
    if not present.markers:
        note = f"trunk not calibrated: the static trial has none of the map's torso markers ({', '.join(left_out)})"
        return [dataclasses.replace(r, trunk_note=note) for r in results], local
    if len(placed) < MIN_VISIBLE:
        raise MarkerFileError(torso.source or "marker map", f"{len(placed)} torso marker(s) with a place "
                              f"({', '.join(present.names[k] for k in placed) or 'none'}): the static lumbar angles need "
                              f"{MIN_VISIBLE} (landmark r_AC, l_AC or HV, or a position on segment {TORSO_SEGMENT})",
                              column=present.names[0])
    out, places = [], []
    for trial, result, body_local in zip(trials, results, local):
        mean, spread = _mean_positions(trial, present)
        R, p = ground_pose_of_pelvis(result.q_static[None])
        weights = np.array([present.markers[k].weight for k in placed])
        fit = fit_lumbar(R, p, np.array([present.markers[k].position for k in placed]), mean[None, placed], weights)
        angles = fit.angles[0]
        if not np.all(np.isfinite(angles)):
            raise MarkerFileError(trial.source or "static trial", "too few torso markers with a place are seen to "
                                  "solve the static lumbar angles", column=present.names[placed[0]])
        ground_R_upper = R[0] @ pelvis_R_upper_body(angles)
        trunk_local = (mean - p[0]) @ ground_R_upper  # rows: ground_R_upper^T (mean - p)
        specs, residuals = list(result.marker_map.markers), list(result.residuals)
        errors = dict(zip((present.names[k] for k in placed), fit.error[0]))
        for k, spec in enumerate(present.markers):
            if spec.position is None or (spec.landmark is None) or (register_landmarks and not spec.static_only):
                registered = dataclasses.replace(spec, position=trunk_local[k])
            else:
                registered = spec
            specs.append(registered)
            if spec.name in errors:
                residuals.append(MarkerResidual(spec.name, "landmark" if spec.landmark else "a priori", spec.segment,
                                                float(errors[spec.name])))
            else:
                residuals.append(MarkerResidual(spec.name, "technical", spec.segment, spec_spread(spread, k)))
        note = (f"trunk calibrated from {len(placed)} torso markers with a place "
                f"({', '.join(present.names[k] for k in placed)}), {len(present.markers)} registered"
                + (f"; not in the static trial: {', '.join(left_out)}" if left_out else ""))
        out.append(dataclasses.replace(result, marker_map=MarkerMap(tuple(specs), result.marker_map.source, angles),
                                       residuals=residuals, lumbar_static=angles, trunk_note=note))
        places.append(np.vstack([body_local, trunk_local]))
    return out, places


def rescaled_map(marker_map: MarkerMap, model: Model, scaled: Model) -> MarkerMap:
    """The map for the scaled model: anatomical markers at its landmarks, the a-priori places of the
    other markers scaled with their segment (by the ratio of the two models' factors)."""
    frames = {lm.name: lm.position for lm in scaled.skeleton.landmarks}
    specs = []
    for spec in marker_map.markers:
        if spec.landmark is not None:
            spec = dataclasses.replace(spec, position=np.array(frames[spec.landmark], dtype=float))
        elif spec.position is not None:
            ratio = scaled.subject.segment_factor(spec.segment) / model.subject.segment_factor(spec.segment)
            spec = dataclasses.replace(spec, position=spec.position * ratio)
        specs.append(spec)
    return MarkerMap(tuple(specs), marker_map.source)


def spec_spread(spread: np.ndarray, k: int) -> float:
    return float(spread[k]) if np.isfinite(spread[k]) else 0.0


def _height_estimate(model: Model, marker_map: MarkerMap, mean: np.ndarray, regularisation: float,
                     iterations: int = 6) -> float | None:
    """Height whose model best fits the placed markers: the centroid scale between model and measured
    anatomical markers, iterated with the model rebuilt at the new height and the pose solved again
    (at one height the pose absorbs part of a wrong scale, so a single ratio is biased towards 1)."""
    placed_rows = [k for k, m in enumerate(marker_map.markers) if m.position is not None]
    placed = MarkerMap(tuple(marker_map.markers[k] for k in placed_rows), marker_map.source)
    ground_p_measured = mean[placed_rows]
    rows = [k for k, m in enumerate(placed.markers) if m.landmark is not None]
    if len(rows) < 2:
        return None
    height = model.subject.height
    lower, upper = coordinate_bounds(model)
    weights = np.array([m.weight for m in placed.markers])
    q = pelvis_start(placed, ground_p_measured)
    fit = fit_frame(kinematics_for_map(model, placed), ground_p_measured, weights, q, lower, upper,
                    regularisation=regularisation)
    q, ground_p_model = fit.q, fit.ground_p_model
    for _ in range(iterations):
        p = ground_p_model[rows] - ground_p_model[rows].mean(axis=0)
        y = ground_p_measured[rows] - ground_p_measured[rows].mean(axis=0)
        scale = float(np.sum(p * y) / np.sum(p * p))
        height *= scale
        if abs(scale - 1.0) < 1e-4 or not 0.5 < height < 2.5:
            break
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the trial heights may leave the paper's reference range
            scaled = build_model(dataclasses.replace(model.subject, height=height))
        ratio = height / model.subject.height
        kin = kinematics_for_map(scaled, MarkerMap(tuple(dataclasses.replace(m, position=m.position * ratio)
                                                         for m in placed.markers if m.position is not None)))  # all are
        fit = fit_frame(kin, ground_p_measured, weights, q, lower, upper, regularisation=regularisation)
        q, ground_p_model = fit.q, fit.ground_p_model
    return height


# -- segment scale factors ----------------------------------------------------------------------


def _ground_points(model: Model, marker_map: MarkerMap) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The height-scaled model at q = 0 in ground (m): its landmark frames by name, and the a-priori
    places of the map's other markers by marker name."""
    q = model.neutral()
    landmarks = {lm.name: model.frame_position(lm.name, q) for lm in model.skeleton.landmarks}
    placed = {}
    for spec in marker_map.markers:
        if spec.landmark is None and spec.position is not None:
            placed[spec.name] = model.frame_placement(spec.segment, q).act(spec.position)
    return landmarks, placed


def _landmark_point(by_landmark: dict[str, int], side: str, sets: tuple[tuple[str, ...], ...]
                    ) -> tuple[list[int], list[str]] | None:
    """(marker rows, landmark labels) of the first set of landmarks the map has markers on."""
    for names in sets:
        labels = [f"{side}_{n}" for n in names]
        if all(label in by_landmark for label in labels):
            return [by_landmark[label] for label in labels], labels
    return None


def _asis_pair(marker_map: MarkerMap, placed: dict[str, np.ndarray]) -> tuple[int, int] | None:
    """The rows of the widest left-right pair of pelvis markers with an a-priori place (the ASIS)."""
    rows = [k for k, m in enumerate(marker_map.markers) if m.segment == "pelvis" and m.name in placed]
    best, width = None, 0.0
    for i in rows:
        for j in rows:
            a, b = placed[marker_map.markers[i].name], placed[marker_map.markers[j].name]
            if a[2] > 0 > b[2] and np.all(np.abs((a - b)[:2]) < _MIRROR_TOLERANCE_M) and a[2] - b[2] > width:
                best, width = (i, j), float(a[2] - b[2])
    return best


def selected_segments(names: Collection[str]) -> set[str]:
    """The segments that ``names`` select: a segment ("thigh_r") or a kind ("thigh": both sides)."""
    out: set[str] = set()
    for name in names:
        chosen = {name} if name in SCALED_SEGMENTS else {s for s in SCALED_SEGMENTS if s.rsplit("_", 1)[0] == name}
        if not chosen:
            raise ArgumentError("--scale-only", f"unknown segment '{name}' (expected {', '.join(SCALED_SEGMENTS)}, "
                                "or thigh, leg, foot for both sides)")
        out |= chosen
    return out


def segment_scale_factors(model: Model, marker_map: MarkerMap, means: Sequence[np.ndarray],
                          segments: Collection[str] | None = None) -> tuple[SegmentScale, ...]:
    """Each segment's scale factor relative to the height-scaled model (the module doc's definitions),
    from the mean marker positions of one or more static trials ((m, 3) each, map order, m, ground).
    ``segments`` (default all): the ones to scale (see :func:`selected_segments`); the others are
    reported as not asked for."""
    wanted = set(SCALED_SEGMENTS) if segments is None else selected_segments(segments)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the subject's range warnings were given when it was made
        base = model if not model.subject.segment_scale else build_model(dataclasses.replace(model.subject, segment_scale=()))
    landmarks, placed = _ground_points(base, marker_map)
    by_landmark = {m.landmark: k for k, m in enumerate(marker_map.markers) if m.landmark is not None}
    pelvis_rows = [k for k, m in enumerate(marker_map.markers) if m.segment == "pelvis" and m.name in placed]
    out: list[SegmentScale] = []

    def mid(rows: list[int], mean: np.ndarray) -> np.ndarray:
        return mean[rows].mean(axis=0)

    def model_mid(labels: list[str]) -> np.ndarray:
        return np.mean([landmarks[label] for label in labels], axis=0)

    def labelled(labels: list[str]) -> str:
        return "/".join(labels) if len(labels) > 1 else labels[0]

    def measured_from(distances: list[float], model_distance: float, segment: str, definition: str) -> SegmentScale:
        factors = [d / model_distance for d in distances]
        return SegmentScale(segment, float(np.mean(factors)), definition, float(np.mean(distances)), model_distance)

    asis = _asis_pair(marker_map, placed)
    if asis is None:
        out.append(SegmentScale("pelvis", None, "ASIS distance",
                                reason="no left-right pair of pelvis markers with an a-priori place (ASIS)"))
        pelvis_factor = 1.0
    else:
        names = [marker_map.markers[k].name for k in asis]
        model_width = float(np.linalg.norm(placed[names[0]] - placed[names[1]]))
        pelvis = measured_from([float(np.linalg.norm(m[asis[0]] - m[asis[1]])) for m in means], model_width, "pelvis",
                               f"ASIS distance ({names[0]} to {names[1]})")
        out.append(pelvis)
        # the hip joint centres sit where the model will have them: scaled with the pelvis only if it is
        pelvis_factor = (pelvis.factor or 1.0) if "pelvis" in wanted else 1.0
    # the hip joint centres, from the pelvis markers (their a-priori places and the model's HJC, both
    # in the pelvis frame, times the pelvis factor), per trial
    origin = base.frame_placement("pelvis", base.neutral())
    hjc: list[dict[str, np.ndarray]] | None = None
    if len(pelvis_rows) >= 3:
        local = np.array([origin.actInv(placed[marker_map.markers[k].name]) for k in pelvis_rows]) * pelvis_factor
        hjc = []
        for mean in means:
            R, t = kabsch(local, mean[pelvis_rows])
            hjc.append({side: R @ (origin.actInv(landmarks[f"{side}_HJC"]) * pelvis_factor) + t for side in ("r", "l")})
    for side in ("r", "l"):
        knee = _landmark_point(by_landmark, side, _KNEE)
        ankle = _landmark_point(by_landmark, side, _ANKLE)
        thigh, leg, foot = f"thigh_{side}", f"leg_{side}", f"foot_{side}"
        knee_text = "knee epicondyle" + (" midpoint" if knee and len(knee[1]) > 1 else "")
        if knee is None or hjc is None:
            why = ("no marker on a knee epicondyle (LFE, MFE)" if knee is None
                   else "fewer than 3 pelvis markers with an a-priori place to place the hip joint centre")
            out.append(SegmentScale(thigh, None, "hip joint centre to knee epicondyles", reason=why))
        else:
            rows, labels = knee
            out.append(measured_from([float(np.linalg.norm(mid(rows, m) - h[side])) for m, h in zip(means, hjc)],
                                     float(np.linalg.norm(model_mid(labels) - landmarks[f"{side}_HJC"])), thigh,
                                     f"hip joint centre to {knee_text} ({labelled(labels)})"))
        if knee is None or ankle is None:
            what = "knee epicondyle (LFE, MFE)" if knee is None else "malleolus (LM, SPH)"
            out.append(SegmentScale(leg, None, "knee epicondyles to malleoli", reason=f"no marker on a {what}"))
        else:
            (krows, klabels), (arows, alabels) = knee, ankle
            ankle_text = "malleolus" + (" midpoint" if len(alabels) > 1 else "")
            out.append(measured_from([float(np.linalg.norm(mid(krows, m) - mid(arows, m))) for m in means],
                                     float(np.linalg.norm(model_mid(klabels) - model_mid(alabels))), leg,
                                     f"{knee_text} to {ankle_text} ({labelled(klabels)} to {labelled(alabels)})"))
        heel, toe = by_landmark.get(f"{side}_CAL"), by_landmark.get(f"{side}_TTII")
        if heel is None or toe is None:
            missing = [label for label, row in ((f"{side}_CAL", heel), (f"{side}_TTII", toe)) if row is None]
            out.append(SegmentScale(foot, None, "heel to toe tip",
                                    reason=f"no marker on {' or '.join(missing)} (heel, toe tip)"))
        else:
            out.append(measured_from([float(np.linalg.norm(m[heel] - m[toe])) for m in means],
                                     float(np.linalg.norm(landmarks[f"{side}_CAL"] - landmarks[f"{side}_TTII"])), foot,
                                     f"heel to toe tip ({marker_map.markers[heel].name} to {marker_map.markers[toe].name})"))
    order = {name: k for k, name in enumerate(SCALED_SEGMENTS)}
    out = [s if s.segment in wanted else dataclasses.replace(s, factor=None, reason="not asked for") for s in out]
    return tuple(sorted(out, key=lambda s: order[s.segment]))
