"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/kinematics/test_ik.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import warnings

import numpy as np
from conftest import shared_data

from lbmsk.cli.main import main
from lbmsk.io.storage_reader import read_storage

REAL_SUBJECT = ["--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6"]
COMPARED = ["hip_flexion", "hip_adduction", "knee_angle", "ankle_angle"]
SAGITTAL = ("hip_flexion", "knee_angle", "ankle_angle")

SUBJECT_FLAGS = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "80"]


def test_real_walk_against_opensim(tmp_path, capsys):
    folder = shared_data("opensim_gait2354_walk1")
    warnings.simplefilter("ignore")
    subject_markers = tmp_path / "subject01_markers.toml"
    assert main(["calibrate", str(folder / "subject01_static.trc"), *REAL_SUBJECT, "--markers", "gait2354",
                 "-o", str(subject_markers)]) == 0
    ik = tmp_path / "walk_ik.mot"
    assert main(["ik", str(folder / "subject01_walk1.trc"), *REAL_SUBJECT, "--markers", str(subject_markers),
                 "--time-range", "0.4", "1.6", "-o", str(ik)]) == 0
    ours, reference = read_storage(ik), read_storage(folder / "subject01_walk1_ik.mot")
    np.testing.assert_allclose(ours.time, reference.time, atol=5e-4)  # the TRC prints time to 1 ms
    report = {}
    for side in ("r", "l"):
        for stem in COMPARED:
            name = f"{stem}_{side}"
            a, b = ours.column(name), reference.column(name)
            r, rms = np.corrcoef(a, b)[0, 1], float(np.sqrt(np.mean((a - b) ** 2)))
            report[name] = (round(r, 3), round(rms, 1))
            if stem in SAGITTAL:
                assert r >= 0.95, (name, r)
            else:
                assert r >= 0.7, (name, r)
    errors = read_storage(tmp_path / "walk_ik_marker_errors.sto")
    assert errors.column("marker_rms").max() < 0.02
    # inverse dynamics from lbmsk's IK against OpenSim's ID, beside the same from OpenSim's IK
    loads = ["--loads", str(folder / "subject01_walk1_grf.xml")]
    assert main(["id", str(ik), *loads, *REAL_SUBJECT, "-o", str(tmp_path / "id_ours.sto")]) == 0
    assert main(["id", str(folder / "subject01_walk1_ik.mot"), *loads, "--profile", "opensim", "--source-model",
                 str(folder / "subject01_simbody.osim"), *REAL_SUBJECT, "-o", str(tmp_path / "id_osim.sto")]) == 0
    opensim_id = read_storage(folder / "opensim_id_output.sto")
    moments = {}
    for source in ("ours", "osim"):
        result = read_storage(tmp_path / f"id_{source}.sto")
        for side in ("r", "l"):
            for stem in COMPARED:
                label = f"{stem}_{side}_moment"
                a, b = result.column(label), opensim_id.column(label)
                moments[(source, label)] = (np.corrcoef(a, b)[0, 1], float(np.sqrt(np.mean((a - b) ** 2))))
    for (source, label), (r, rms) in moments.items():
        if source == "ours":
            r_osim, rms_osim = moments[("osim", label)]
            assert r >= 0.9 and rms <= max(15.0, 2.5 * rms_osim), (label, r, rms, r_osim, rms_osim)
    print("IK r, RMS (deg) against OpenSim's IK:", report)
    print("ID r, RMS (N*m) against OpenSim's ID, from lbmsk IK / OpenSim IK:",
          {label: (round(moments[("ours", label)][0], 3), round(moments[("ours", label)][1], 1),
                   round(moments[("osim", label)][0], 3), round(moments[("osim", label)][1], 1))
           for (_, label) in moments if _ == "ours"})


# -- issue 23/24: bounds, hip rotation, fit limits, re-runs (the shared walk) ----------------------

def _calibrated(tmp_path):
    folder = shared_data("opensim_gait2354_walk1")
    warnings.simplefilter("ignore")
    subject_markers = tmp_path / "subject01_markers.toml"
    assert main(["calibrate", str(folder / "subject01_static.trc"), *REAL_SUBJECT, "--markers", "gait2354",
                 "-o", str(subject_markers)]) == 0
    return folder, subject_markers


def _ik(folder, subject_markers, out, *extra, trc=None):
    return main(["ik", str(trc or folder / "subject01_walk1.trc"), *REAL_SUBJECT, "--markers", str(subject_markers),
                 "-o", str(out), *extra])


def _header(path) -> str:
    text = path.read_text()
    return text[:text.index("endheader")]


def test_real_walk_coordinates_on_a_bound_are_reported_and_can_be_widened(tmp_path, capsys):
    folder, subject_markers = _calibrated(tmp_path)
    capsys.readouterr()
    assert _ik(folder, subject_markers, tmp_path / "walk.mot") == 0
    out = capsys.readouterr().out
    # hip extension sits on Table 4's -17.9 deg bound in 29 of the 151 frames; OpenSim's IK reaches -21.7 deg
    line = next(x for x in out.splitlines() if "hip_flexion_r on its lower bound -17.9 deg" in x)
    assert "in 29 frames (19 %)" in line, line
    reached = float(line.split("pull it to ")[1].split(" deg")[0])
    assert reached <= -21.7, line
    assert "ik_bound_hip_flexion_r_lower=hip_flexion_r on its lower bound" in _header(tmp_path / "walk.mot")
    assert _ik(folder, subject_markers, tmp_path / "wide.mot", "--widen-bound", "hip_flexion_r=10") == 0
    out = capsys.readouterr().out
    assert "hip_flexion_r on its" not in out and "hip_flexion_l on its lower bound" in out
    header = _header(tmp_path / "wide.mot")
    assert "ik_widen_bound_hip_flexion_r_deg=10" in header and "ik_bound_hip_flexion_r" not in header
    wide = read_storage(tmp_path / "wide.mot").column("hip_flexion_r")
    assert wide.min() < -21.0  # what the bound held back
    assert _ik(folder, subject_markers, tmp_path / "bad.mot", "--widen-bound", "pelvis_tx=1") == 2
    assert "--widen-bound: 'pelvis_tx' is not a joint coordinate" in capsys.readouterr().err
    assert _ik(folder, subject_markers, tmp_path / "bad.mot", "--free-bound", "hip_flexion_r",
               "--lock", "hip_flexion_r=0") == 2
    assert "--lock: hip_flexion_r is also given to --free-bound" in capsys.readouterr().err


def test_real_walk_hip_rotation_follows_opensim_when_the_ankle_cannot_adduct(tmp_path):
    """lbmsk's ankle adducts (Table 4, AAA); OpenSim's gait2354 ankle does not. With it free, the foot
    markers (heel and toe tip, weight 10) turn the foot at the ankle, and hip rotation follows the thigh
    and shank clusters, which turn opposite to OpenSim's hip rotation; held at 0, the foot's heading
    comes from the hip, as in OpenSim."""
    folder, subject_markers = _calibrated(tmp_path)
    reference = read_storage(folder / "subject01_walk1_ik.mot")
    window = ["--time-range", "0.4", "1.6"]
    r = {}
    for label, extra in (("free", []), ("locked", ["--lock", "ankle_adduction_r=0", "--lock", "ankle_adduction_l=0"])):
        out = tmp_path / f"{label}.mot"
        assert _ik(folder, subject_markers, out, *window, *extra) == 0
        ours = read_storage(out)
        r[label] = [float(np.corrcoef(ours.column(f"hip_rotation_{s}"), reference.column(f"hip_rotation_{s}"))[0, 1])
                    for s in ("r", "l")]
        r[label + "_flexion"] = [float(np.corrcoef(ours.column(f"hip_flexion_{s}"),
                                                   reference.column(f"hip_flexion_{s}"))[0, 1]) for s in ("r", "l")]
    np.testing.assert_allclose(r["free"], [-0.20, -0.78], atol=0.05)  # measured: the anti-correlation of issue 23
    assert min(r["locked"]) >= 0.8, r  # measured 0.965, 0.965
    assert min(r["free_flexion"] + r["locked_flexion"]) >= 0.99, r
    assert "ik_lock_ankle_adduction_r_deg=0" in _header(tmp_path / "locked.mot")
    np.testing.assert_array_equal(read_storage(tmp_path / "locked.mot").column("ankle_adduction_l"), 0.0)


def test_real_walk_marker_fit_limits(tmp_path, capsys):
    folder, subject_markers = _calibrated(tmp_path)
    # the shared walk passes the defaults (worst frame 13.6 mm)
    assert _ik(folder, subject_markers, tmp_path / "walk.mot") == 0
    assert "ik_max_marker_rms_mm=30" in _header(tmp_path / "walk.mot")
    errors = read_storage(tmp_path / "walk_marker_errors.sto")
    assert 0.005 < errors.column("marker_rms").max() < 0.03
    # a TRC in mm whose header says m: today a fit with 727 m marker RMS, written with exit 0
    lines = (folder / "subject01_walk1.trc").read_text().splitlines()
    lines[2] = lines[2].replace("\tmm\t", "\tm\t")
    wrong = tmp_path / "walk_says_m.trc"
    wrong.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert _ik(folder, subject_markers, tmp_path / "m.mot", trc=wrong) == 2
    err = capsys.readouterr().err
    assert "151 of 151 frames fit the markers with RMS above 30 mm; worst frame" in err and "--marker-units" in err
    assert " mm off" in err and ", marker " in err
    assert not (tmp_path / "m.mot").exists()
    assert _ik(folder, subject_markers, tmp_path / "m.mot", "--marker-units", "mm", trc=wrong) == 0
    assert "ik_marker_units=mm" in _header(tmp_path / "m.mot")
    assert _ik(folder, subject_markers, tmp_path / "m2.mot", "--max-marker-rms", "2e9", trc=wrong) == 0
    # id reads a marker motion through the same IK: the refusal names an option id has
    loads = ["--loads", str(folder / "subject01_walk1_grf.xml"), "--time-range", "0.5", "1.5"]
    capsys.readouterr()
    assert main(["id", str(wrong), "--markers", str(subject_markers), *loads, *REAL_SUBJECT,
                 "-o", str(tmp_path / "id.sto")]) == 2
    assert "(--marker-units)" in capsys.readouterr().err
    assert main(["id", str(wrong), "--markers", str(subject_markers), "--marker-units", "mm", *loads, *REAL_SUBJECT,
                 "-o", str(tmp_path / "id.sto")]) == 0
    assert "marker units mm (--marker-units, overriding the TRC header)" in _header(tmp_path / "id.sto")
    assert "ik_max_marker_rms_mm=2e+09" in _header(tmp_path / "m2.mot")
    # a calibrated marker 60 mm off its landmark
    text = subject_markers.read_text()
    block = text.index('[markers."R.Heel"]')
    start = text.index("position = [", block) + len("position = [")
    x = float(text[start:text.index(",", start)])
    moved = tmp_path / "moved.toml"
    moved.write_text(text[:start] + f"{x - 0.06:.6f}" + text[text.index(",", start):])
    capsys.readouterr()
    assert _ik(folder, moved, tmp_path / "o.mot") == 2
    err = capsys.readouterr().err
    assert "column 'R.Heel'" in err and "from its landmark r_CAL (limit 50 mm" in err and "--max-marker-offset" in err
    assert _ik(folder, moved, tmp_path / "o.mot", "--max-marker-offset", "200") == 0
    assert "ik_max_marker_offset_mm=200" in _header(tmp_path / "o.mot")


def test_real_ik_reruns_onto_its_own_output(tmp_path, capsys):
    folder, subject_markers = _calibrated(tmp_path)
    for _ in range(2):  # today the second run refuses walk_marker_errors.sto as "not written by lbmsk"
        assert _ik(folder, subject_markers, tmp_path / "walk.mot", "--time-range", "0.4", "0.6") == 0
    assert "lbmsk_version=" in _header(tmp_path / "walk_marker_errors.sto")
