"""Inverse kinematics: Jacobians, recovery of known coordinates from synthetic markers (noise-free and
1 mm noise), gaps, the command line's bad input, and the real OpenSim walk against OpenSim's IK and ID."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _ik_synthetic import markers_at, random_trajectory, synthetic_map

from lbmsk.cli.main import main
from lbmsk.errors import ArgumentError, MarkerFileError
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.trc import write_trc
from lbmsk.kinematics.ik import adjusted_bounds, inverse_kinematics
from lbmsk.kinematics.marker_kinematics import MarkerKinematics
from lbmsk.kinematics.marker_map import MarkerMap, marker_map_toml
from lbmsk.model.markers import MarkerTrajectories
from lbmsk.model.multibody import build_model

SUBJECT_FLAGS = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "80"]


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


def test_jacobian_matches_finite_differences(model):
    marker_map = synthetic_map(model)
    kin = MarkerKinematics(model, [m.segment for m in marker_map.markers], np.array([m.position for m in marker_map.markers]))
    q = random_trajectory(model, 2)[-1]
    p, jac = kin.positions_and_jacobian(q)
    direct = markers_at(model, marker_map, q[None], np.zeros(1)).ground_p_markers[0]
    np.testing.assert_allclose(p, direct, atol=1e-12)
    eps = 1e-6
    for j in range(20):
        dq = np.zeros(20)
        dq[j] = eps
        numeric = (kin.positions(q + dq) - kin.positions(q - dq)) / (2 * eps)
        np.testing.assert_allclose(jac[:, :, j], numeric, atol=1e-8)


def test_lane_kinematics_match_pinocchio(model):
    from lbmsk.kinematics.lanes import LaneKinematics

    marker_map = synthetic_map(model)
    segments, positions = [m.segment for m in marker_map.markers], np.array([m.position for m in marker_map.markers])
    q = random_trajectory(model, 6, seed=9)
    p, jac = LaneKinematics(model, segments, positions).positions_and_jacobian(q)
    single = MarkerKinematics(model, segments, positions)
    for i in range(6):
        p_i, jac_i = single.positions_and_jacobian(q[i])
        np.testing.assert_allclose(p[i], p_i, atol=1e-12)
        np.testing.assert_allclose(jac[i], jac_i, atol=1e-12)


@pytest.mark.parametrize("lanes", [1, 4])
def test_lanes_and_sequential_recover_the_same_coordinates(model, lanes):
    marker_map = synthetic_map(model)
    q = np.concatenate([random_trajectory(model, 30, seed=11), random_trajectory(model, 30, seed=12)[::-1]])
    markers = markers_at(model, marker_map, q, np.arange(60) * 0.01)
    result = inverse_kinematics(model, markers, marker_map, lanes=lanes)
    assert np.abs(result.q - q).max() < 1e-6
    noisy = markers_at(model, marker_map, q, np.arange(60) * 0.01, noise_m=1e-3)
    rms_deg = np.degrees(np.sqrt(np.mean((inverse_kinematics(model, noisy, marker_map, lanes=lanes).q[:, 3:] - q[:, 3:]) ** 2)))
    assert rms_deg < 1.0


def test_noise_free_markers_give_the_coordinates(model):
    marker_map = synthetic_map(model)
    q = random_trajectory(model, 25)
    result = inverse_kinematics(model, markers_at(model, marker_map, q, np.arange(25) * 0.01), marker_map)
    assert not result.gaps
    assert np.abs(result.q - q).max() < 1e-6
    assert result.marker_rms.max() < 1e-6


def test_one_millimetre_of_noise_stays_within_one_degree(model):
    marker_map = synthetic_map(model)
    q = random_trajectory(model, 25, seed=5)
    result = inverse_kinematics(model, markers_at(model, marker_map, q, np.arange(25) * 0.01, noise_m=1e-3), marker_map)
    rms_deg = np.degrees(np.sqrt(np.mean((result.q[:, 3:] - q[:, 3:]) ** 2)))
    assert rms_deg < 1.0, rms_deg
    assert np.abs(result.q[:, :3] - q[:, :3]).max() < 5e-3  # m
    # 1 mm per component is sqrt(3) mm of distance; the fit absorbs a little of it, never most of it
    assert 1.2e-3 < result.marker_rms.mean() < np.sqrt(3) * 1e-3


def test_a_segment_without_markers_is_reported_not_invented(model):
    marker_map = synthetic_map(model)
    q = random_trajectory(model, 10)
    markers = markers_at(model, marker_map, q, np.arange(10) * 0.01)
    thigh = [k for k, m in enumerate(marker_map.markers) if m.segment == "thigh_r"]
    markers.ground_p_markers[4, thigh[1:]] = np.nan  # one thigh marker left in frame 4
    result = inverse_kinematics(model, markers, marker_map)
    assert [(g.frame, g.segment, g.visible) for g in result.gaps] == [(4, "thigh_r", 1)]
    hip_r = [model.q_index[f"hip_{dof}_r"] for dof in ("flexion", "adduction", "rotation")]
    assert np.isnan(result.q[4, hip_r]).all()
    assert np.isfinite(np.delete(result.q, 4, axis=0)).all() and np.isfinite(np.delete(result.q[4], hip_r)).all()


def test_a_coordinate_held_on_its_bound_is_reported_with_the_markers_pull(model):
    """Noise-free markers made 0.12 rad beyond hip extension's bound in frames 2-5: IK holds the bound
    there, and the frames re-solved without it return the true angle, so the pull is 0.12 rad."""
    marker_map = synthetic_map(model)
    q = random_trajectory(model, 10, seed=4)
    j = model.q_index["hip_flexion_r"]
    lower = model.pin_model.lowerPositionLimit[j]
    q[2:6, j] = lower - 0.12
    markers = markers_at(model, marker_map, q, np.arange(10) * 0.01)
    result = inverse_kinematics(model, markers, marker_map, lanes=1)
    contacts = {(c.coordinate, c.side): c for c in result.bound_contacts}
    contact = contacts[("hip_flexion_r", "lower")]
    assert contact.frames == (2, 3, 4, 5) and contact.share == pytest.approx(0.4)
    assert contact.bound_rad == pytest.approx(lower) and contact.pull_rad == pytest.approx(0.12, abs=1e-5)
    assert "-17.9 deg in 4 frames (40 %)" in contact.describe()
    # widened by 10 deg (0.17 rad), the bound lets the true angle through and nothing is reported
    bounds = adjusted_bounds(model, widen={"hip_flexion_r": np.radians(10.0)})
    wide = inverse_kinematics(model, markers, marker_map, lanes=1, bounds=bounds)
    assert ("hip_flexion_r", "lower") not in {(c.coordinate, c.side) for c in wide.bound_contacts}
    assert np.abs(wide.q - q).max() < 1e-6
    # a locked coordinate is held on purpose: at its value, never reported
    locked = inverse_kinematics(model, markers, marker_map, lanes=1,
                                bounds=adjusted_bounds(model, fix={"ankle_adduction_l": 0.1}))
    np.testing.assert_array_equal(locked.q[:, model.q_index["ankle_adduction_l"]], 0.1)
    assert "ankle_adduction_l" not in {c.coordinate for c in locked.bound_contacts}
    with pytest.raises(ArgumentError, match="widen: hip_flexion_r: widening -5 deg"):
        adjusted_bounds(model, widen={"hip_flexion_r": np.radians(-5.0)})


def test_a_fit_in_the_wrong_units_is_refused_naming_frame_and_marker(model):
    marker_map = synthetic_map(model)
    q = random_trajectory(model, 6, seed=6)
    markers = markers_at(model, marker_map, q, np.arange(6) * 0.01)
    assert inverse_kinematics(model, markers, marker_map).marker_rms.max() < 1e-6
    metres_as_mm = MarkerTrajectories(markers.time, markers.labels, markers.ground_p_markers * 1000.0)
    with pytest.raises(MarkerFileError, match=r"6 of 6 frames fit the markers with RMS above 30 mm; worst frame \d "
                       r"\(t = [0-9.]+ s\): RMS \d+\.\d mm, marker \S+ \d+\.\d mm off"):
        inverse_kinematics(model, metres_as_mm, marker_map)
    assert inverse_kinematics(model, metres_as_mm, marker_map, max_marker_rms=None).marker_rms.min() > 0.03
    # a calibrated landmark marker 60 mm from its landmark
    moved = MarkerMap(tuple(dataclasses.replace(m, position=m.position + [0.06, 0.0, 0.0])
                            if m.name == "r_CAL_marker" else m for m in marker_map.markers))
    with pytest.raises(MarkerFileError, match=r"column 'r_CAL_marker'.*is 60\.0 mm from its landmark r_CAL"):
        inverse_kinematics(model, markers, moved)
    inverse_kinematics(model, markers, moved, max_marker_offset=0.07)


def _files(tmp_path, model, markers: MarkerTrajectories, marker_map):
    write_trc(tmp_path / "trial.trc", markers)
    (tmp_path / "subject_markers.toml").write_text(marker_map_toml(marker_map, ["lbmsk_version=test"]))
    return tmp_path / "trial.trc", tmp_path / "subject_markers.toml"


def test_cli_writes_a_motion_that_id_reads(tmp_path, model, capsys):
    marker_map = synthetic_map(model)
    q = random_trajectory(model, 20, seed=3)
    trc, subject_markers = _files(tmp_path, model, markers_at(model, marker_map, q, np.arange(20) * 0.01), marker_map)
    out = tmp_path / "ik.mot"
    assert main(["ik", str(trc), *SUBJECT_FLAGS, "--markers", str(subject_markers), "-o", str(out)]) == 0
    motion = read_storage(out)
    assert motion.in_degrees
    np.testing.assert_allclose(np.radians(motion.column("knee_angle_r")), q[:, model.q_index["knee_angle_r"]], atol=1e-5)
    errors = read_storage(tmp_path / "ik_marker_errors.sto")
    assert errors.column("marker_rms").max() < 1e-4  # m (the TRC holds mm to 1e-12: exact)
    assert main(["id", str(out), *SUBJECT_FLAGS, "--lowpass", "0", "-o", str(tmp_path / "id.sto")]) == 0


@pytest.mark.parametrize("fault", ["absent marker", "all missing"])
def test_cli_bad_input_is_one_line_exit_2_nothing_written(tmp_path, model, capsys, fault):
    marker_map = synthetic_map(model)
    q = random_trajectory(model, 6)
    markers = markers_at(model, marker_map, q, np.arange(6) * 0.01)
    if fault == "absent marker":
        keep = [k for k, name in enumerate(markers.labels) if name != "r_LM_marker"]
        markers = MarkerTrajectories(markers.time, tuple(markers.labels[k] for k in keep), markers.ground_p_markers[:, keep])
        expected = "no marker 'r_LM_marker'"
    else:
        markers.ground_p_markers[3] = np.nan
        expected = "frame 4 (t = 0.03 s): all"
    trc, subject_markers = _files(tmp_path, model, markers, marker_map)
    out = tmp_path / "ik.mot"
    code = main(["ik", str(trc), *SUBJECT_FLAGS, "--markers", str(subject_markers), "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert [line for line in err if line.startswith("lbmsk: error:")] == err[-1:] and expected in err[-1]
    assert "trial.trc" in err[-1]
    assert not out.exists() and not (tmp_path / "ik_marker_errors.sto").exists()


def test_cli_inconsistent_trc_names_file_and_line(tmp_path, model, capsys):
    marker_map = synthetic_map(model)
    trc, subject_markers = _files(tmp_path, model, markers_at(model, marker_map, random_trajectory(model, 4),
                                                            np.arange(4) * 0.01), marker_map)
    lines = trc.read_text().splitlines()
    lines[7] = "\t".join(lines[7].split("\t")[:-2])
    trc.write_text("\n".join(lines) + "\n")
    code = main(["ik", str(trc), *SUBJECT_FLAGS, "--markers", str(subject_markers), "-o", str(tmp_path / "ik.mot")])
    assert code == 2
    assert "trial.trc, line 8" in capsys.readouterr().err
    assert not (tmp_path / "ik.mot").exists()


# -- the real OpenSim walk ----------------------------------------------------------------------



def test_id_and_batch_take_a_marker_file(tmp_path, model, capsys):
    marker_map = synthetic_map(model)
    q = random_trajectory(model, 30, seed=6)
    trc, subject_markers = _files(tmp_path, model, markers_at(model, marker_map, q, np.arange(30) * 0.01), marker_map)
    assert main(["ik", str(trc), *SUBJECT_FLAGS, "--markers", str(subject_markers), "-o", str(tmp_path / "ik.mot")]) == 0
    via_ik = tmp_path / "via_ik.sto"
    assert main(["id", str(tmp_path / "ik.mot"), *SUBJECT_FLAGS, "--lowpass", "0", "-o", str(via_ik)]) == 0
    direct = tmp_path / "direct.sto"
    assert main(["id", str(trc), "--markers", str(subject_markers), *SUBJECT_FLAGS, "--lowpass", "0", "-o", str(direct)]) == 0
    a, b = read_storage(via_ik), read_storage(direct)
    np.testing.assert_allclose(b.data, a.data, rtol=1e-6, atol=1e-4)  # the .mot rounds nothing: same solve
    # a marker file without --markers, or --markers with a coordinate file: one line, exit 2
    assert main(["id", str(trc), *SUBJECT_FLAGS, "-o", str(tmp_path / "x.sto")]) == 2
    assert main(["id", str(tmp_path / "ik.mot"), "--markers", str(subject_markers), *SUBJECT_FLAGS,
                 "-o", str(tmp_path / "x.sto")]) == 2
    assert "--markers" in capsys.readouterr().err
    manifest = tmp_path / "trials.csv"
    manifest.write_text("trial,motion,markers,sex,age,height,mass,lowpass\n"
                        f"walk,{trc.name},{subject_markers.name},male,25,1.8,80,0\n"
                        f"nomap,{trc.name},,male,25,1.8,80,0\n")
    assert main(["batch", str(manifest), "-o", str(tmp_path / "out")]) == 1  # the row without markers fails alone
    batch = read_storage(tmp_path / "out" / "walk" / "id.sto")
    np.testing.assert_allclose(batch.data, a.data, rtol=1e-6, atol=1e-4)
    assert "give the subject marker file in a 'markers' column" in capsys.readouterr().err
