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
