"""Synthetic marker trials made from lbmsk's own model through Pinocchio's body frames (not through
lbmsk.kinematics), for the IK and calibration tests."""

from __future__ import annotations

import numpy as np

from lbmsk.kinematics.marker_map import MarkerMap, MarkerSpec
from lbmsk.model.markers import MarkerTrajectories

LANDMARKS = {"thigh": ("LFE", "MFE"), "leg": ("LM", "SPH"), "foot": ("CAL", "MHI", "MHV", "TTII")}
N_TECHNICAL = {"pelvis": 4, "thigh": 3, "leg": 3, "foot": 2}


def synthetic_map(model, seed: int = 0) -> MarkerMap:
    """Anatomical markers on Table 2 landmarks and technical markers at random places, every segment."""
    rng = np.random.default_rng(seed)
    frames = {lm.name: lm for lm in model.skeleton.landmarks}
    h = model.subject.height
    specs = []
    for segment in ("pelvis", "thigh_r", "leg_r", "foot_r", "thigh_l", "leg_l", "foot_l"):
        kind, side = (segment.split("_") + [None])[:2]
        for name in LANDMARKS.get(kind, ()):
            label = f"{side}_{name}"
            specs.append(MarkerSpec(f"{label}_marker", segment, label, frames[label].position.copy()))
        centre = {"pelvis": [0.0, 0.0, 0.0], "thigh": [0.0, -0.12, 0.0], "leg": [0.0, -0.12, 0.0],
                  "foot": [0.04, 0.0, 0.0]}[kind]
        for k in range(N_TECHNICAL[kind]):
            position = (np.array(centre) + rng.uniform(-0.05, 0.05, 3)) * h / 1.8
            specs.append(MarkerSpec(f"{segment}_tech{k}", segment, None, position, 1.0 if kind != "pelvis" else 5.0))
    return MarkerMap(tuple(specs))


def markers_at(model, marker_map: MarkerMap, q: np.ndarray, time: np.ndarray, noise_m: float = 0.0,
               seed: int = 1) -> MarkerTrajectories:
    rng = np.random.default_rng(seed)
    out = np.zeros((len(time), len(marker_map.markers), 3))
    for i, qi in enumerate(q):
        placements = {}
        for k, spec in enumerate(marker_map.markers):
            if spec.segment not in placements:
                placements[spec.segment] = model.frame_placement(spec.segment, qi)
            out[i, k] = placements[spec.segment].act(spec.position)
    out += rng.normal(0.0, noise_m, out.shape) if noise_m else 0.0
    return MarkerTrajectories(time, marker_map.names, out)


def random_trajectory(model, n: int, seed: int = 2, margin: float = 0.05) -> np.ndarray:
    """n frames from a standing pose to a random configuration of all 20 coordinates within Table 4's
    range of motion (linearly, so that every frame is within it: each range contains 0)."""
    rng = np.random.default_rng(seed)
    lower, upper = model.pin_model.lowerPositionLimit, model.pin_model.upperPositionLimit
    target = np.zeros(20)
    target[6:] = rng.uniform(lower[6:] + margin, upper[6:] - margin)
    target[:3] = [0.4, 0.1, -0.2]
    target[3:6] = rng.uniform(-0.4, 0.4, 3)
    start = np.zeros(20)
    start[:3] = [0.0, 0.95, 0.0]
    s = np.linspace(0.0, 1.0, n)[:, None]
    target[:3] += start[:3]
    return start + s * (target - start)
