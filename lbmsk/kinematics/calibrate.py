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
iterated with the model rebuilt at the scaled height, estimates it; far from the given height, the
height (or the marker map) is wrong.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pinocchio as pin

from lbmsk.errors import MarkerFileError, PlausibilityWarning
from lbmsk.kinematics.ik import coordinate_bounds, kinematics_for_map, measured_for_map, pelvis_start
from lbmsk.kinematics.marker_map import MarkerMap, MarkerSpec
from lbmsk.kinematics.solver import fit_frame
from lbmsk.model.markers import MarkerTrajectories
from lbmsk.model.multibody import Model, build_model

STATIC_REGULARISATION = 1e-2  # cost of 1 rad^2 of joint angle in weighted m^2: 10 deg ~ 1.7 cm of residual
HEIGHT_TOLERANCE = 0.05  # relative disagreement that is warned about


@dataclasses.dataclass
class MarkerResidual:
    name: str
    kind: str  # "landmark", "a priori" or "technical"
    segment: str
    residual: float  # m (see the module doc)


@dataclasses.dataclass
class CalibrationResult:
    marker_map: MarkerMap  # every marker with its position (m, segment frame)
    q_static: np.ndarray  # the static pose (model order, m and rad)
    residuals: list[MarkerResidual]
    height_estimate: float | None  # m

    @property
    def pose_rms(self) -> float:
        """m, RMS residual of the markers the pose was solved from."""
        values = [r.residual for r in self.residuals if r.kind != "technical"]
        return float(np.sqrt(np.mean(np.square(values)))) if values else 0.0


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


def calibrate(model: Model, static: MarkerTrajectories, marker_map: MarkerMap, *,
              estimate_height: bool = False, height_tolerance: float = HEIGHT_TOLERANCE,
              register_landmarks: bool = True, regularisation: float = STATIC_REGULARISATION) -> CalibrationResult:
    """Register a marker map on a subject's static trial (see the module doc). ``register_landmarks``:
    anatomical markers that the motion trials also carry (not ``static``) get, for inverse kinematics,
    their place measured in the static pose, as OpenSim's marker placement does (the skin marker sits
    off the bony landmark: heel and toe markers by several cm); False keeps the model's landmark.
    ``regularisation``: the pull of the joints towards 0 in the static pose (weighted m^2 per rad^2)."""
    mean, spread = _mean_positions(static, marker_map)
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
    model_p = dict(zip(placed.names, fit.ground_p_model))
    for k, spec in enumerate(marker_map.markers):
        if spec.landmark is not None:
            if register_landmarks and not spec.static_only:
                placement = kin.pin_data.oMi[body_joint[spec.segment]]
                spec = dataclasses.replace(spec, position=placement.rotation.T @ (mean[k] - placement.translation))
            specs.append(spec)
            residuals.append(MarkerResidual(spec.name, "landmark", spec.segment,
                                            float(np.linalg.norm(model_p[spec.name] - mean[k]))))
            continue
        placement = kin.pin_data.oMi[body_joint[spec.segment]]
        position = placement.rotation.T @ (mean[k] - placement.translation)
        specs.append(dataclasses.replace(spec, position=position))
        if spec.position is not None:
            residuals.append(MarkerResidual(spec.name, "a priori", spec.segment,
                                            float(np.linalg.norm(model_p[spec.name] - mean[k]))))
        else:
            residuals.append(MarkerResidual(spec.name, "technical", spec.segment, float(spec_spread(spread, k))))
    height = None
    if estimate_height:
        height = _height_estimate(model, placed, fit.ground_p_model, mean[placed_rows], regularisation)
        given = model.subject.height
        if height is not None and abs(height / given - 1.0) > height_tolerance:
            warnings.warn(f"{static.source or 'static trial'}: the markers suggest a height of {height:.2f} m, "
                          f"{100 * (height / given - 1):+.0f} % from the subject's {given:g} m: check the height "
                          "or the marker map", PlausibilityWarning, stacklevel=2)
    return CalibrationResult(MarkerMap(tuple(specs), marker_map.source), fit.q, residuals, height)


def spec_spread(spread: np.ndarray, k: int) -> float:
    return float(spread[k]) if np.isfinite(spread[k]) else 0.0


def _height_estimate(model: Model, placed: MarkerMap, ground_p_model: np.ndarray, ground_p_measured: np.ndarray,
                     regularisation: float, iterations: int = 6) -> float | None:
    """Height whose model best fits the placed markers: the centroid scale between model and measured
    anatomical markers, iterated with the model rebuilt at the new height and the pose solved again
    (at one height the pose absorbs part of a wrong scale, so a single ratio is biased towards 1)."""

    rows = [k for k, m in enumerate(placed.markers) if m.landmark is not None]
    if len(rows) < 2:
        return None
    height = model.subject.height
    lower, upper = coordinate_bounds(model)
    weights = np.array([m.weight for m in placed.markers])
    q = None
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
        start = pelvis_start(placed, ground_p_measured) if q is None else q
        fit = fit_frame(kin, ground_p_measured, weights, start, lower, upper, regularisation=regularisation)
        q, ground_p_model = fit.q, fit.ground_p_model
    return height
