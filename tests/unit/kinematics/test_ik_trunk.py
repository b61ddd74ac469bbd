"""The lumbar angles from torso markers (issue 25): inverse kinematics and calibration recover known
lumbar angles from synthetic markers made independently of lbmsk.kinematics (the pelvis through
Pinocchio's body frame, the lumbar rotation through scipy's intrinsic Z-X-Y Euler angles, OpenSim's
back-joint order); the legs' result is the same with or without torso markers; bounds, the torso RMS
check, gaps, the subject marker file's [lumbar] table and the static hold of a motion without lumbar
angles; the bounded refinement against scipy's least_squares."""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np
import pytest
from _ik_synthetic import markers_at, random_trajectory, synthetic_map
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from lbmsk.cli._common import hold_static_trunk
from lbmsk.errors import MarkerFileError
from lbmsk.io.trc import write_trc
from lbmsk.kinematics.calibrate import calibrate
from lbmsk.kinematics.ik import inverse_kinematics, motion_from_ik, motion_from_markers
from lbmsk.kinematics.marker_map import MarkerMap, MarkerSpec, marker_map_toml, read_marker_map, read_static_lumbar
from lbmsk.kinematics.trunk import fit_lumbar, ground_pose_of_pelvis, hold_static_lumbar, model_markers
from lbmsk.model.markers import MarkerTrajectories
from lbmsk.model.motion import Motion
from lbmsk.model.multibody import build_model
from lbmsk.model.upper_body import upper_body, upper_body_landmarks

TORSO_TECHNICAL = ((0.10, 0.30, 0.0), (-0.08, 0.38, 0.0), (0.09, 0.42, 0.04), (-0.07, 0.20, -0.06))


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


def torso_specs(model, technical_known: bool = True) -> tuple[MarkerSpec, ...]:
    """The three upper-body landmarks and four technical torso markers (their places known or not)."""
    landmarks = upper_body_landmarks(model.subject.sex, model.subject.height)
    specs = [MarkerSpec(f"{name}_marker", "upper_body", name, np.array(landmarks[name])) for name in ("r_AC", "l_AC", "HV")]
    specs += [MarkerSpec(f"torso{k}", "upper_body", None, np.array(p) if technical_known else None)
              for k, p in enumerate(TORSO_TECHNICAL)]
    return tuple(specs)


def with_torso(model, marker_map: MarkerMap, markers: MarkerTrajectories, q: np.ndarray, lumbar: np.ndarray,
               specs: tuple[MarkerSpec, ...], truth: tuple[MarkerSpec, ...] | None = None) -> tuple[MarkerMap, MarkerTrajectories]:
    """The map and trial with torso markers made from the pelvis's Pinocchio frame and scipy's rotation."""
    truth = specs if truth is None else truth
    extra = np.zeros((q.shape[0], len(specs), 3))
    for i, (qi, ai) in enumerate(zip(q, lumbar)):
        pelvis = model.frame_placement("pelvis", qi)
        R = pelvis.rotation @ Rotation.from_euler("ZXY", ai).as_matrix()
        extra[i] = (R @ np.array([s.position for s in truth]).T).T + pelvis.translation
    trial = MarkerTrajectories(markers.time, markers.labels + tuple(s.name for s in specs),
                               np.concatenate([markers.ground_p_markers, extra], axis=1))
    return MarkerMap(marker_map.markers + specs), trial


def lumbar_trajectory(n: int, seed: int = 5, amplitude: float = 0.7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.linspace(0.0, 1.0, n)[:, None] * rng.uniform(-amplitude, amplitude, 3)


@pytest.mark.parametrize("lanes", [1, None])
def test_ik_recovers_lumbar_angles_and_leaves_the_legs_alone(model, lanes):
    legs = synthetic_map(model)
    q = random_trajectory(model, 30, seed=21)
    plain = markers_at(model, legs, q, np.arange(30) * 0.01)
    lumbar = lumbar_trajectory(30)
    marker_map, trial = with_torso(model, legs, plain, q, lumbar, torso_specs(model))
    result = inverse_kinematics(model, trial, marker_map, lanes=lanes)
    assert result.lumbar is not None
    assert np.abs(result.lumbar - lumbar).max() < 1e-6
    assert np.nanmax(result.lumbar_marker_rms) < 1e-6
    assert result.lumbar_marker_names == tuple(s.name for s in torso_specs(model))
    assert "trunk solved from 7 torso markers" in result.trunk_note
    without = inverse_kinematics(model, plain, legs, lanes=lanes)
    np.testing.assert_array_equal(result.q, without.q)  # the legs do not see the torso markers
    np.testing.assert_array_equal(result.marker_rms, without.marker_rms)
    assert without.lumbar is None and "trunk not solved" in without.trunk_note
    motion = motion_from_ik(result)
    np.testing.assert_array_equal(motion.lumbar, result.lumbar)
    assert motion.lumbar_origin == "inverse kinematics"
    assert motion_from_ik(without).lumbar is None


def test_two_torso_markers_in_the_trial_do_not_solve_the_trunk(model):
    legs = synthetic_map(model)
    q = random_trajectory(model, 12, seed=3)
    plain = markers_at(model, legs, q, np.arange(12) * 0.01)
    marker_map, trial = with_torso(model, legs, plain, q, lumbar_trajectory(12), torso_specs(model)[:2])
    result = inverse_kinematics(model, trial, marker_map, lanes=1)
    assert result.lumbar is None
    assert "2 (r_AC_marker, l_AC_marker) of the 3 torso markers" in result.trunk_note
    # a map's torso markers that the trial lacks are left out, not an error
    full_map, _ = with_torso(model, legs, plain, q, lumbar_trajectory(12), torso_specs(model))
    result = inverse_kinematics(model, trial, full_map, lanes=1)
    assert result.lumbar is None and "trunk not solved" in result.trunk_note


def test_lumbar_bound_is_held_and_reported(model):
    legs = synthetic_map(model)
    q = random_trajectory(model, 12, seed=4)
    plain = markers_at(model, legs, q, np.arange(12) * 0.01)
    lumbar = np.zeros((12, 3))
    lumbar[:, 0] = np.linspace(1.2, 1.75, 12)  # extension past OpenSim's 90 deg in the last frames
    marker_map, trial = with_torso(model, legs, plain, q, lumbar, torso_specs(model))
    # the markers beyond the bound fit badly (by design): the RMS check is another test's
    result = inverse_kinematics(model, trial, marker_map, lanes=1, max_torso_marker_rms=None)
    inside = lumbar[:, 0] < math.pi / 2
    assert np.abs(result.lumbar[inside] - lumbar[inside]).max() < 1e-6
    np.testing.assert_allclose(result.lumbar[~inside, 0], math.pi / 2, atol=1e-8)
    contact = next(c for c in result.bound_contacts if c.coordinate == "lumbar_extension")
    assert contact.side == "upper" and contact.frames == tuple(np.flatnonzero(~inside))
    assert contact.pull_rad == pytest.approx(1.75 - math.pi / 2, abs=1e-6)  # re-solved without the bound


def test_bounded_refinement_matches_scipy_least_squares():
    rng = np.random.default_rng(7)
    n = 12
    q = np.zeros((n, 20))
    q[:, :3] = rng.normal(size=(n, 3))
    q[:, 3:6] = rng.uniform(-0.5, 0.5, (n, 3))
    R, p = ground_pose_of_pelvis(q)
    u = np.array([[0.02, 0.47, 0.2], [0.02, 0.47, -0.2], [0.0, 0.72, 0.0], [0.1, 0.3, 0.0]])
    truth = rng.uniform(-0.8, 0.8, (n, 3))
    measured = model_markers(R, p, truth, u) + rng.normal(0.0, 0.005, (n, 4, 3))
    weights = np.array([1.0, 0.5, 0.1, 2.0])
    bounds = (np.full(3, -0.3), np.full(3, 0.3))
    fit = fit_lumbar(R, p, u, measured, weights, bounds)
    assert fit.iterations.max() > 0
    for i in range(n):
        def residual(a, i=i):
            return (np.sqrt(weights)[:, None] * (model_markers(R[i:i + 1], p[i:i + 1], a[None], u)[0] - measured[i])).ravel()
        best = least_squares(residual, np.clip(truth[i], -0.3, 0.3), bounds=bounds, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        assert 0.5 * np.sum(residual(fit.angles[i]) ** 2) <= best.cost + 1e-12
        np.testing.assert_allclose(fit.angles[i], best.x, atol=1e-6)


def test_torso_rms_check_and_gaps(model):
    legs = synthetic_map(model)
    q = random_trajectory(model, 12, seed=8)
    plain = markers_at(model, legs, q, np.arange(12) * 0.01)
    marker_map, trial = with_torso(model, legs, plain, q, lumbar_trajectory(12), torso_specs(model))
    bad = trial.ground_p_markers.copy()
    bad[5, -3:, 1] += 0.3  # three torso markers 30 cm up in one frame
    shifted = MarkerTrajectories(trial.time, trial.labels, bad)
    with pytest.raises(MarkerFileError, match=r"1 of 12 frames fit the torso markers with RMS above 80 mm; worst frame 6 "
                       r".*--max-torso-marker-rms"):
        inverse_kinematics(model, shifted, marker_map, lanes=1)
    assert inverse_kinematics(model, shifted, marker_map, lanes=1, max_torso_marker_rms=None).lumbar is not None
    assert inverse_kinematics(model, trial, marker_map, lanes=1).lumbar is not None
    # one torso marker seen in a frame: a gap there, and no motion
    gappy = trial.ground_p_markers.copy()
    gappy[4, -6:] = np.nan
    result = inverse_kinematics(model, MarkerTrajectories(trial.time, trial.labels, gappy), marker_map, lanes=1)
    assert [(g.frame, g.segment, g.visible, g.needed) for g in result.gaps] == [(4, "upper_body", 1, 2)]
    assert np.isnan(result.lumbar[4]).all() and np.isfinite(np.delete(result.lumbar, 4, axis=0)).all()
    with pytest.raises(MarkerFileError, match="frame 5 .* upper_body: 1 of 2 markers"):
        motion_from_ik(result)


def test_calibrate_recovers_the_static_lumbar_angles(model, tmp_path):
    legs = synthetic_map(model)
    q_static = np.zeros((3, 20))
    q_static[:, 1] = 0.95
    q_static[:, 3] = 0.05
    static_lumbar = np.tile([-0.12, 0.04, -0.07], (3, 1))
    plain = markers_at(model, legs, q_static, np.arange(3) * 0.01)
    truth = torso_specs(model)
    prior = torso_specs(model, technical_known=False)
    marker_map, static = with_torso(model, legs, plain, q_static, static_lumbar, prior, truth)
    result = calibrate(model, static, marker_map, regularisation=0.0)
    np.testing.assert_allclose(result.lumbar_static, static_lumbar[0], atol=1e-6)
    assert result.trunk_pose_rms < 1e-6
    placed = {m.name: m.position for m in result.marker_map.markers}
    for spec in truth:  # the technical torso markers land where they were made
        np.testing.assert_allclose(placed[spec.name], spec.position, atol=1e-6)
    assert "trunk calibrated from 3 torso markers with a place" in result.trunk_note
    # the subject marker file records them, and a motion without torso markers is held there
    path = tmp_path / "subject_markers.toml"
    path.write_text(marker_map_toml(result.marker_map, ["test"], model.subject))
    assert "[lumbar]\nstatic_deg = [-6.8755, 2.2918, -4.0107]" in path.read_text()
    np.testing.assert_allclose(read_static_lumbar(path), static_lumbar[0], atol=1e-6)
    again = read_marker_map(path, model.skeleton, model.subject.height)
    np.testing.assert_allclose(again.static_lumbar, static_lumbar[0], atol=1e-6)
    q = random_trajectory(model, 12, seed=30)
    walk = markers_at(model, legs, q, np.arange(12) * 0.01)
    assert motion_from_markers(model, walk, path).lumbar is None  # no upper body to hold
    hat = build_model(dataclasses.replace(model.subject, upper_body=True))
    motion = motion_from_markers(hat, walk, path)
    np.testing.assert_allclose(motion.lumbar, np.tile(static_lumbar[0], (12, 1)), atol=1e-6)
    assert motion.lumbar_origin == f"static posture ({path})"
    assert any("held at the static posture" in note and "lumbar_extension -6.88 deg" in note for note in motion.notes)
    # with torso markers, IK's own angles win (to 1e-5 rad: the file prints positions to the micrometre)
    lumbar = lumbar_trajectory(12)
    _, with_markers = with_torso(model, legs, walk, q, lumbar, truth)
    motion = motion_from_markers(hat, with_markers, path)
    assert np.abs(motion.lumbar - lumbar).max() < 1e-5 and motion.lumbar_origin == "inverse kinematics"
    # a coordinate file without lumbar columns, the calibrated file as --subject: held there too
    args = argparse.Namespace(subject=path)
    plain = Motion(np.arange(3) * 0.01, np.zeros((3, 20)))
    held = hold_static_trunk(args, hat, plain)
    np.testing.assert_allclose(held.lumbar, np.tile(static_lumbar[0], (3, 1)), atol=1e-6)
    assert hold_static_trunk(args, model, Motion(np.arange(3) * 0.01, np.zeros((3, 20)))).lumbar is None
    assert hold_static_trunk(argparse.Namespace(subject=None), hat, Motion(np.arange(3) * 0.01, np.zeros((3, 20)))).lumbar is None


def test_static_lumbar_table_is_checked(model, tmp_path):
    path = tmp_path / "subject_markers.toml"
    path.write_text('[lumbar]\nstatic_deg = [1, 2]\n\n[markers."a"]\nsegment = "pelvis"\nposition = [0, 0, 0]\n')
    with pytest.raises(MarkerFileError, match=r"\[lumbar\] static_deg must be three angles within \+-90 deg"):
        read_static_lumbar(path)
    with pytest.raises(MarkerFileError, match="static_deg"):
        read_marker_map(path, model.skeleton, model.subject.height)
    path.write_text('[lumbar]\nstatic_deg = [1, 2, 3]\n\n[markers."a"]\nsegment = "pelvis"\nposition = [0, 0, 0]\n')
    np.testing.assert_allclose(np.degrees(read_static_lumbar(path)), [1, 2, 3])
    path.write_text('[markers."a"]\nsegment = "pelvis"\nposition = [0, 0, 0]\n')
    assert read_static_lumbar(path) is None


def test_hold_static_lumbar_keeps_measured_angles():
    motion = Motion(np.arange(4) * 0.01, np.zeros((4, 20)))
    held = hold_static_lumbar(motion, np.array([0.1, 0.0, -0.1]), "file.toml")
    np.testing.assert_array_equal(held.lumbar, np.tile([0.1, 0.0, -0.1], (4, 1)))
    measured = Motion(np.arange(4) * 0.01, np.zeros((4, 20)), lumbar=np.full((4, 3), 0.2))
    assert np.all(hold_static_lumbar(measured, np.zeros(3), "file.toml").lumbar == 0.2)


def test_map_torso_landmarks_need_the_sex(model, tmp_path):
    with pytest.raises(MarkerFileError, match="column 'R.Acromium': landmark 'r_AC' of the upper body depends on the "
                       "subject's sex"):
        read_marker_map("gait2354", model.skeleton, model.subject.height)
    marker_map = read_marker_map("gait2354", model.skeleton, model.subject.height, sex="male")
    acromion = next(m for m in marker_map.markers if m.name == "R.Acromium")
    assert acromion.segment == "upper_body"
    np.testing.assert_allclose(acromion.position, upper_body_landmarks("male", model.subject.height)["r_AC"])
    bad = tmp_path / "map.toml"
    bad.write_text('[markers."X"]\nsegment = "trunk"\n')
    with pytest.raises(MarkerFileError, match="segment 'trunk' is not one of pelvis, .*, upper_body"):
        read_marker_map(bad, model.skeleton, 1.8, sex="male")


@pytest.mark.parametrize("sex", ["male", "female"])
def test_upper_body_landmarks_sit_on_the_lumped_body_parts(sex):
    """The acromion is 17 % of the interacromial distance above the shoulder joint centre of the HAT's
    own arm (Rab et al. 2002), the head vertex one head-neck length above the CJC (Dumas 2007)."""
    height = 1.8
    parts = {p.name: p for p in upper_body(sex, height, 80.0, 40.0).parts}
    landmarks = upper_body_landmarks(sex, height)
    for side, name in (("r", "r_AC"), ("l", "l_AC")):
        sjc = parts[f"arm_{side}"].origin
        np.testing.assert_allclose(landmarks[name], sjc + [0.0, 0.17 * 2 * abs(sjc[2]), 0.0], atol=1e-4)
    head = parts["head_neck"]
    np.testing.assert_allclose(landmarks["HV"], head.origin + [0.0, head.length, 0.0], atol=1e-9)


def test_shipped_maps_carry_the_torso_markers(model):
    names = {"gait2354": {"Sternum", "R.Acromium", "L.Acromium", "Top.Head", "R.Temple", "L.Temple"},
             "plug_in_gait": {"C7", "T10", "CLAV", "STRN", "RBAK", "RSHO", "LSHO"}}
    for shipped, expected in names.items():
        marker_map = read_marker_map(shipped, model.skeleton, model.subject.height, sex="male")
        assert {m.name for m in marker_map.torso().markers} == expected
        placed = [m.name for m in marker_map.torso().markers if m.position is not None]
        assert len(placed) >= 2  # enough for the static posture (the LJC is the third point)


def test_synthetic_trial_file_round_trip(model, tmp_path):
    """Through the TRC writer and the command line: lumbar_* columns in degrees, the trunk note printed."""
    # deferred: the CLI is only needed here
    from lbmsk.cli.main import main
    from lbmsk.io.storage_reader import read_storage

    legs = synthetic_map(model)
    q = random_trajectory(model, 15, seed=40)
    lumbar = lumbar_trajectory(15)
    marker_map, trial = with_torso(model, legs, markers_at(model, legs, q, np.arange(15) * 0.01), q, lumbar,
                                   torso_specs(model))
    trc = tmp_path / "walk.trc"
    write_trc(trc, trial)
    subject_markers = tmp_path / "subject_markers.toml"
    subject_markers.write_text(marker_map_toml(dataclasses.replace(marker_map), ["test"], model.subject))
    out = tmp_path / "ik.mot"
    flags = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "80"]
    assert main(["ik", str(trc), *flags, "--markers", str(subject_markers), "-o", str(out)]) == 0
    table = read_storage(out)
    for j, name in enumerate(("lumbar_extension", "lumbar_bending", "lumbar_rotation")):
        # 1e-3 deg: the TRC and the subject marker file print positions to the micrometre
        np.testing.assert_allclose(table.column(name), np.degrees(lumbar[:, j]), atol=1e-3)
    assert "ik_trunk=trunk solved from 7 torso markers" in out.read_text()
    errors = read_storage(tmp_path / "ik_marker_errors.sto")
    assert errors.column("torso_marker_rms").max() < 1e-5
    legs_only = out.with_name("plain.mot")  # the legs alone: no lumbar columns, the trunk not solved
    plain = tmp_path / "plain.trc"
    write_trc(plain, markers_at(model, legs, q, np.arange(15) * 0.01))
    assert main(["ik", str(plain), *flags, "--markers", str(subject_markers), "-o", str(legs_only)]) == 0
    assert "lumbar_extension" not in read_storage(legs_only).column_names
    assert "ik_trunk=trunk not solved (lumbar angles not written)" in legs_only.read_text()


def test_calibrate_without_torso_markers_in_the_static_trial(model):
    legs = synthetic_map(model)
    q_static = np.zeros((2, 20))
    q_static[:, 1] = 0.95
    static = markers_at(model, legs, q_static, np.arange(2) * 0.01)
    marker_map = MarkerMap(legs.markers + torso_specs(model, technical_known=False))
    result = calibrate(model, static, marker_map, regularisation=0.0)
    assert result.lumbar_static is None and result.marker_map.static_lumbar is None
    assert result.trunk_note.startswith("trunk not calibrated: the static trial has none of the map's torso markers")
    assert {m.segment for m in result.marker_map.markers} == {m.segment for m in legs.markers}
    assert "[lumbar]" not in marker_map_toml(result.marker_map, ["test"])
    # the legs' registration is the same as without torso markers in the map
    plain = calibrate(model, static, legs, regularisation=0.0)
    np.testing.assert_array_equal(result.q_static, plain.q_static)
    assert result.pose_rms == plain.pose_rms


def test_calibrate_refuses_a_trunk_without_two_placed_markers(model):
    legs = synthetic_map(model)
    q_static = np.zeros((2, 20))
    q_static[:, 1] = 0.95
    plain = markers_at(model, legs, q_static, np.arange(2) * 0.01)
    specs = torso_specs(model, technical_known=False)
    one_placed = (specs[0],) + specs[3:]
    marker_map, static = with_torso(model, legs, plain, q_static, np.zeros((2, 3)), one_placed,
                                    (specs[0],) + torso_specs(model)[3:])
    with pytest.raises(MarkerFileError, match=r"column 'r_AC_marker': 1 torso marker\(s\) with a place \(r_AC_marker\): "
                       "the static lumbar angles need 2"):
        calibrate(model, static, marker_map)
    two = (specs[0], specs[2]) + specs[3:]
    marker_map, static = with_torso(model, legs, plain, q_static, np.zeros((2, 3)), two,
                                    (specs[0], specs[2]) + torso_specs(model)[3:])
    np.testing.assert_allclose(calibrate(model, static, marker_map, regularisation=0.0).lumbar_static, 0.0, atol=1e-9)
