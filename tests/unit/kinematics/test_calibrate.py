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
from lbmsk.kinematics.marker_map import MarkerMap, MarkerSpec, read_marker_map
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
    marker_map = read_marker_map(name, model.skeleton, 1.8, sex="male")
    assert len(marker_map.markers) >= 16
    assert {m.segment for m in marker_map.markers} == {"pelvis", "thigh_r", "leg_r", "foot_r", "thigh_l", "leg_l", "foot_l",
                                                       "upper_body"}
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


# -- issue 23: segments scaled from the static trial, the height warning at 3 %, several trials ------

TRUE_SCALE = {"pelvis": 1.06, "thigh_r": 0.95, "thigh_l": 1.04, "leg_r": 1.05, "leg_l": 0.97,
              "foot_r": 1.08, "foot_l": 0.93}
# a-priori pelvis markers (per unit height, pelvis frame): an ASIS pair and a sacral marker, as gait2354's
PELVIS_PER_HEIGHT = {"R.ASIS": [0.082, 0.011, 0.0705], "L.ASIS": [0.082, 0.011, -0.0705], "V.Sacral": [-0.018, 0.0165, 0.0]}


def _quiet_model(subject):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_model(subject)


def _scaled_trial(base_model, scale: dict[str, float], frames: int = 20, noise_m: float = 5e-4, drop: tuple[str, ...] = ()):
    """(static trial of a subject whose segments are ``scale`` times the height-scaled ones, the map a
    lab would give for the height-scaled model). The truth is made without lbmsk.kinematics: the
    scaled subject's own model (its landmarks), the pelvis markers' places times the pelvis factor."""
    truth_model = _quiet_model(dataclasses.replace(base_model.subject, segment_scale=scale))
    h = base_model.subject.height
    truth_limbs = synthetic_map(truth_model)  # landmark markers on the scaled landmarks, random technical ones
    pelvis = [MarkerSpec(name, "pelvis", None, np.array(p) * h * scale.get("pelvis", 1.0), 10.0)
              for name, p in PELVIS_PER_HEIGHT.items()]
    limbs = [m for m in truth_limbs.markers if m.segment != "pelvis" and m.landmark not in drop]
    truth = MarkerMap(tuple(pelvis + limbs))
    static = markers_at(truth_model, truth, np.tile(_static_pose(0.1, model=base_model), (frames, 1)),
                        np.arange(frames) / 60, noise_m=noise_m)
    frames_of = {lm.name: lm.position for lm in base_model.skeleton.landmarks}
    prior = []
    for spec in truth.markers:
        if spec.segment == "pelvis":
            spec = dataclasses.replace(spec, position=np.array(PELVIS_PER_HEIGHT[spec.name]) * h)
        elif spec.landmark is not None:
            spec = dataclasses.replace(spec, position=frames_of[spec.landmark].copy())
        else:
            spec = dataclasses.replace(spec, position=None)
        prior.append(spec)
    return static, MarkerMap(tuple(prior)), truth, truth_model


def test_segment_scale_factors_recovered_within_two_percent(model):
    static, prior, truth, truth_model = _scaled_trial(model, TRUE_SCALE)
    result = calibrate(model, static, prior, scale_segments=True, regularisation=0.0)
    got = {s.segment: s.factor for s in result.segment_scales}
    assert set(got) == set(TRUE_SCALE)
    for segment, factor in TRUE_SCALE.items():
        assert got[segment] == pytest.approx(factor, rel=0.02), (segment, got[segment])
        assert result.subject.segment_factor(segment) == pytest.approx(got[segment])
    # the recovery is far better than 2 % (noise 0.5 mm): a wrong definition would show here
    assert max(abs(got[s] / f - 1) for s, f in TRUE_SCALE.items()) < 0.005
    # the markers are registered on the scaled model: the technical places are the truth's within 1 mm
    truth_places = {m.name: m.position for m in truth.markers}
    errors = [np.linalg.norm(m.position - truth_places[m.name]) for m in result.marker_map.markers
              if m.landmark is None and m.segment != "pelvis"]
    assert max(errors) < 1e-3, max(errors)
    # a height-scaled calibration of the same trial places them cm off (the test can fail)
    plain = calibrate(model, static, prior, regularisation=0.0)
    assert plain.subject.segment_scale == () and not plain.segment_scales
    worst = max(np.linalg.norm(m.position - truth_places[m.name]) for m in plain.marker_map.markers
                if m.landmark is None and m.segment != "pelvis")
    assert worst > 5e-3, worst


def test_segments_without_their_markers_stay_height_scaled(model):
    static, prior, _, _ = _scaled_trial(model, TRUE_SCALE, drop=("r_LFE", "r_MFE", "l_TTII"))
    scales = {s.segment: s for s in calibrate(model, static, prior, scale_segments=True).segment_scales}
    for segment, words in (("thigh_r", "knee epicondyle"), ("leg_r", "knee epicondyle"), ("foot_l", "l_TTII")):
        assert scales[segment].factor is None and words in scales[segment].reason, scales[segment]
    assert scales["thigh_l"].factor == pytest.approx(TRUE_SCALE["thigh_l"], rel=0.02)
    result = calibrate(model, static, prior, scale_segments=["pelvis", "leg"])
    assert {s for s, _ in result.subject.segment_scale} == {"pelvis", "leg_l"}  # leg_r has no knee markers
    assert {s.segment: s.reason for s in result.segment_scales}["thigh_l"] == "not asked for"


@pytest.mark.parametrize("true_height, warns", [(1.74, True), (1.86, True), (1.78, False)])
def test_height_estimate_warns_beyond_three_percent(model, true_height, warns):
    """Issue 23: a 1.83 m subject whose markers say 1.74 m (-4.9 %) was not warned about (5 % then)."""
    other = _quiet_model(Subject("male", 25, true_height, 80.0))
    static = markers_at(other, synthetic_map(other), np.tile(_static_pose(0.0), (3, 1)), np.arange(3) / 60)
    prior = _prior_map(synthetic_map(model), 0.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = calibrate(model, static, prior, estimate_height=True)
    assert result.height_estimate == pytest.approx(true_height, abs=0.01)
    messages = [str(w.message) for w in caught if issubclass(w.category, PlausibilityWarning)]
    if warns:
        assert len(messages) == 1 and f"{result.height_estimate:.3f} m" in messages[0] and "1.8 m" in messages[0], messages
    else:
        assert not messages


def test_several_static_trials_report_marker_movement_and_average(model):
    truth = synthetic_map(model)
    q = np.tile(_static_pose(0.1, model=model), (10, 1))
    first = markers_at(model, truth, q, np.arange(10) / 60, seed=1)
    second = markers_at(model, truth, q, np.arange(10) / 60, seed=2)
    moved = truth.names.index("thigh_r_tech1")
    # the same standing pose 1 m further along the lab, the marker stuck back 20 mm lower on the thigh
    second.ground_p_markers[:] += [1.0, 0.0, 0.0]
    second.ground_p_markers[:, moved] += [0.0, -0.02, 0.0]
    result = calibrate(model, [first, second], _prior_map(truth, 0.0))
    movement = {m.name: m.largest for m in result.movement}
    assert result.trials == 2 and len(movement) == len(truth.markers)
    assert movement["thigh_r_tech1"] == pytest.approx(0.02, abs=5e-4)
    assert max(d for name, d in movement.items() if name != "thigh_r_tech1") < 5e-4
    # the averaged place is half-way
    single = calibrate(model, first, _prior_map(truth, 0.0))
    got = {m.name: m.position for m in result.marker_map.markers}
    one = {m.name: m.position for m in single.marker_map.markers}
    assert np.linalg.norm(got["thigh_r_tech1"] - one["thigh_r_tech1"]) == pytest.approx(0.01, abs=5e-4)


def test_subject_marker_file_carries_the_scaled_subject_and_refuses_another_geometry(tmp_path, model):
    from lbmsk.io.output_paths import TOML_STAMP, written_by_lbmsk
    from lbmsk.kinematics.marker_map import marker_map_toml

    static, prior, _, _ = _scaled_trial(model, TRUE_SCALE)
    result = calibrate(model, static, prior, scale_segments=True)
    path = tmp_path / "subject_markers.toml"
    path.write_text(marker_map_toml(result.marker_map, [f"{TOML_STAMP[2:]}test"], result.subject))
    assert written_by_lbmsk(path)
    assert Subject.from_toml(path) == result.subject  # the file is the scaled subject's file too
    scaled = _quiet_model(result.subject)
    again = read_marker_map(path, scaled.skeleton, scaled.subject.height)
    np.testing.assert_allclose([m.position for m in again.markers], [m.position for m in result.marker_map.markers], atol=1e-6)
    # the height-scaled model (or another height) does not fit the registered places: refused, naming the file
    with pytest.raises(MarkerFileError, match=r"subject_markers.toml: its markers are registered on a model of height "
                                              r"1.8 m with pelvis scaled 1.06.*--subject .*subject_markers.toml"):
        read_marker_map(path, model.skeleton, model.subject.height)
    read_marker_map(path, model.skeleton, model.subject.height, check_subject=False)  # calibrate's prior
    path.write_text("# my notes\n" + path.read_text())
    assert not written_by_lbmsk(path)


def test_scaled_segments_do_not_depend_on_the_given_height(model):
    """Scaled from the trial, every segment is its measured size whatever height was given (factor x
    height-scaled length = the measured distance): the models for 1.80 m and 1.70 m coincide."""
    static, prior, _, _ = _scaled_trial(model, TRUE_SCALE)
    short = _quiet_model(dataclasses.replace(model.subject, height=1.70))
    prior_short = MarkerMap(tuple(dataclasses.replace(m, position=None if m.position is None else m.position * 1.70 / 1.80)
                                  for m in prior.markers))
    tall, low = (calibrate(m, static, p, scale_segments=True).subject for m, p in ((model, prior), (short, prior_short)))
    a, b = _quiet_model(tall).anthropometry.segments, _quiet_model(low).anthropometry.segments
    for name in a:
        assert b[name].length == pytest.approx(a[name].length, rel=1e-6), name
        for label in a[name].landmarks:
            np.testing.assert_allclose(b[name].landmarks[label], a[name].landmarks[label], atol=1e-6)
    assert dict(low.segment_scale)["thigh_r"] == pytest.approx(dict(tall.segment_scale)["thigh_r"] * 1.80 / 1.70)
