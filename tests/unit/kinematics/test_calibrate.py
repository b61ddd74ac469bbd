"""Calibration on a static trial: technical-marker offsets recovered, residuals, height estimate,
marker maps (shipped ones load; malformed entries name the marker), missing markers."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from _ik_synthetic import markers_at, synthetic_map
from conftest import REPO

from lbmsk import Subject
from lbmsk.errors import MarkerFileError, PlausibilityWarning
from lbmsk.kinematics.calibrate import calibrate
from lbmsk.kinematics.marker_map import MarkerMap, read_marker_map
from lbmsk.model.multibody import build_model


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


def _static_pose(joint_scale: float = 0.0, seed: int = 4, model=None) -> np.ndarray:
    """A standing pose with joints random within +-joint_scale rad and within the range of motion."""
    rng = np.random.default_rng(seed)
    q = np.zeros(20)
    q[:3] = [0.3, 0.93, -0.1]
    q[3:6] = [0.05, -0.03, 0.6]
    q[6:] = rng.uniform(-joint_scale, joint_scale, 14)
    if model is not None:
        q[6:] = np.clip(q[6:], model.pin_model.lowerPositionLimit[6:] + 0.01, model.pin_model.upperPositionLimit[6:] - 0.01)
    return q


def _prior_map(truth: MarkerMap, perturb: float, seed: int = 7) -> MarkerMap:
    """The map a lab would give: technical markers unplaced, except the pelvis's a-priori places
    (exact, or off by up to ``perturb`` m)."""
    rng = np.random.default_rng(seed)
    specs = []
    for spec in truth.markers:
        if spec.landmark is None and spec.segment != "pelvis":
            spec = dataclasses.replace(spec, position=None)
        elif spec.landmark is None and perturb:
            spec = dataclasses.replace(spec, position=spec.position + rng.uniform(-perturb, perturb, 3))
        specs.append(spec)
    return MarkerMap(tuple(specs))


def _offset_errors(result, truth: MarkerMap) -> np.ndarray:
    got = {m.name: m.position for m in result.marker_map.markers}
    return np.array([np.linalg.norm(got[m.name] - m.position) for m in truth.markers
                     if m.landmark is None and m.segment != "pelvis"])


@pytest.mark.parametrize("joint_scale, regularisation", [(0.0, None), (0.2, 0.0)])
def test_technical_offsets_recovered_within_a_millimetre(model, joint_scale, regularisation):
    truth = synthetic_map(model)
    q = np.tile(_static_pose(joint_scale, model=model), (60, 1))
    static = markers_at(model, truth, q, np.arange(60) / 60, noise_m=1e-3)
    options = {} if regularisation is None else {"regularisation": regularisation}
    result = calibrate(model, static, _prior_map(truth, 0.0), **options)
    errors = _offset_errors(result, truth)
    assert errors.size == 16 and errors.max() < 1e-3, errors
    np.testing.assert_allclose(result.q_static[6:], q[0, 6:], atol=np.radians(1.0))
    kinds = {r.name: r.kind for r in result.residuals}
    assert kinds["r_LFE_marker"] == "landmark" and kinds["thigh_r_tech0"] == "technical"
    assert kinds["pelvis_tech0"] == "a priori"
    # residuals: noise averaged over 60 frames at the pose; the technical ones report the noise's spread
    assert max(r.residual for r in result.residuals if r.kind != "technical") < 1e-3
    spread = [r.residual for r in result.residuals if r.kind == "technical"]
    assert 1.3e-3 < np.mean(spread) < 2.1e-3  # sqrt(3) mm


def test_offsets_move_with_a_wrong_pose(model):
    """The estimate is of the pose's making: a misplaced landmark marker moves the offsets (the test can fail)."""
    truth = synthetic_map(model)
    q = np.tile(_static_pose(0.0), (5, 1))
    static = markers_at(model, truth, q, np.arange(5) / 60)
    lfe = truth.names.index("r_LFE_marker")
    static.ground_p_markers[:, lfe] += [0.0, 0.0, 0.02]
    errors = _offset_errors(calibrate(model, static, _prior_map(truth, 0.0)), truth)
    assert errors.max() > 2e-3


def test_landmark_markers_registered_or_kept(model):
    truth = synthetic_map(model)
    static = markers_at(model, truth, np.tile(_static_pose(0.0), (3, 1)), np.arange(3) / 60)
    cal = truth.names.index("r_CAL_marker")
    static.ground_p_markers[:, cal] += [-0.015, 0.0, 0.0]  # the skin marker behind the bony landmark
    registered = {m.name: m for m in calibrate(model, static, _prior_map(truth, 0.0)).marker_map.markers}
    kept = {m.name: m for m in calibrate(model, static, _prior_map(truth, 0.0), register_landmarks=False).marker_map.markers}
    landmark = truth.markers[cal].position
    np.testing.assert_allclose(kept["r_CAL_marker"].position, landmark)
    assert 0.008 < np.linalg.norm(registered["r_CAL_marker"].position - landmark) < 0.02


def test_height_estimate_warns_when_it_contradicts(model):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tall = build_model(Subject("male", 25, 1.95, 80.0))
    truth_tall = synthetic_map(tall)
    static = markers_at(tall, truth_tall, np.tile(_static_pose(0.0), (3, 1)), np.arange(3) / 60)
    short_map = _prior_map(synthetic_map(model), 0.0)  # the same markers on the 1.80 m model
    with pytest.warns(PlausibilityWarning, match="height of 1.9"):
        result = calibrate(model, static, short_map, estimate_height=True)
    assert abs(result.height_estimate - 1.95) < 0.06
    same = markers_at(model, synthetic_map(model), np.tile(_static_pose(0.0), (3, 1)), np.arange(3) / 60)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlausibilityWarning)
        quiet = calibrate(model, same, short_map, estimate_height=True)
    assert abs(quiet.height_estimate - 1.80) < 0.01


def test_marker_missing_in_the_static_trial(model):
    truth = synthetic_map(model)
    static = markers_at(model, truth, np.tile(_static_pose(0.0), (3, 1)), np.arange(3) / 60)
    static.ground_p_markers[:, 5] = np.nan
    with pytest.raises(MarkerFileError, match=f"column '{truth.names[5]}': missing in every frame"):
        calibrate(model, static, _prior_map(truth, 0.0))


@pytest.mark.parametrize("name", ["gait2354", "plug_in_gait"])
def test_shipped_maps_load(model, name):
    marker_map = read_marker_map(name, model.skeleton, 1.8)
    assert len(marker_map.markers) >= 16
    assert {m.segment for m in marker_map.markers} == {"pelvis", "thigh_r", "leg_r", "foot_r", "thigh_l", "leg_l", "foot_l"}
    assert (REPO / "data" / "markers" / f"{name}.toml").exists()


@pytest.mark.parametrize("entry, message", [
    ('landmark = "r_ASIS"', "landmark 'r_ASIS' is not one of"),
    ('segment = "arm_r"', "segment 'arm_r' is not one of"),
    ('segment = "pelvis"\nweight = -1', "weight -1 must be a positive number"),
    ('landmark = "r_LFE"\nsegment = "leg_r"', "landmark 'r_LFE' is on thigh_r, not on segment 'leg_r'"),
    ('segment = "pelvis"\nposition = [1, 2]', "position must be three finite numbers"),
    ('segment = "pelvis"\ncolour = "red"', "unknown key"),
])
def test_malformed_map_names_the_marker(tmp_path, model, entry, message):
    path = tmp_path / "map.toml"
    path.write_text(f'[markers."M1"]\n{entry}\n')
    with pytest.raises(MarkerFileError, match=f"map.toml, column 'M1': {message}"):
        read_marker_map(path, model.skeleton, 1.8)
