"""Real OpenSim data (skipped with a reason when absent): the lumbar angles lbmsk's IK solves from the
Gait2354 walk's torso markers against OpenSim's own IK of the trial (subject01_walk1_ik.mot), through
the command line (calibrate with the shipped map, then ik), and the legs' coordinates unchanged by
the torso markers. Figures and their reading: benchmarks/README.md (compare_opensim_lumbar.py)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
from conftest import shared_data

from lbmsk.cli.main import main
from lbmsk.io.storage_reader import read_storage

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from compare_opensim_lumbar import COMPARED, lumbar_comparison  # noqa: E402

REAL_SUBJECT = ["--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6"]
# Tolerances, from the measured figures (benchmarks/README.md) with about twice their margin:
# - after the constant offset the two models' frames give, the angles agree to 0.9 / 1.1 / 0.3 deg
#   RMS (extension / bending / rotation): 2 deg is well under the bending and rotation ranges
#   (11-12 deg), and a wrong sign or axis fails it (bending and rotation swapped: 4.3-4.6 deg; the
#   bending's sign flipped 5.3 deg, the rotation's 8.2 deg);
# - bending and rotation follow OpenSim's shape (r 0.96, 0.998); the extension moves only 2 deg in
#   OpenSim's result, so its correlation (0.48) is noise-dominated and not asserted;
# - the offsets (3.4, -0.5, 0.1 deg) are the models' pelvis and torso frames: within 10 deg.
RMS_AFTER_OFFSET_DEG = 2.0
MIN_R = {"lumbar_bending": 0.9, "lumbar_rotation": 0.9}
MAX_OFFSET_DEG = 10.0


def test_real_walk_lumbar_against_opensim(tmp_path, capsys):
    folder = shared_data("opensim_gait2354_walk1")
    warnings.simplefilter("ignore")
    subject_markers = tmp_path / "subject01_markers.toml"
    assert main(["calibrate", str(folder / "subject01_static.trc"), *REAL_SUBJECT, "--markers", "gait2354",
                 "-o", str(subject_markers)]) == 0
    report = capsys.readouterr().out
    assert "trunk calibrated from 3 torso markers with a place (R.Acromium, L.Acromium, Top.Head), 6 registered" in report
    assert "static lumbar angles (deg): lumbar_extension" in report and "[lumbar]\nstatic_deg = [" in subject_markers.read_text()
    ik = tmp_path / "walk_ik.mot"
    assert main(["ik", str(folder / "subject01_walk1.trc"), *REAL_SUBJECT, "--markers", str(subject_markers),
                 "--time-range", "0.4", "1.6", "-o", str(ik)]) == 0
    assert "trunk solved from 6 torso markers" in capsys.readouterr().out
    ours, reference = read_storage(ik), read_storage(folder / "subject01_walk1_ik.mot")
    comparison = lumbar_comparison(np.column_stack([ours.column(n) for n in COMPARED]),
                                   np.column_stack([reference.column(n) for n in COMPARED]))
    for name, figures in comparison.items():
        assert figures["rms_after_offset_deg"] < RMS_AFTER_OFFSET_DEG, (name, figures)
        assert abs(figures["offset_deg"]) < MAX_OFFSET_DEG, (name, figures)
        assert figures["r"] >= MIN_R.get(name, -1.0), (name, figures)
    # the legs are solved without the torso markers: the same coordinates from a map that lacks them
    legs_only = tmp_path / "legs.toml"
    text = subject_markers.read_text()
    legs_only.write_text(text[:text.index('[markers."Sternum"]')])
    plain = tmp_path / "legs_ik.mot"
    assert main(["ik", str(folder / "subject01_walk1.trc"), *REAL_SUBJECT, "--markers", str(legs_only),
                 "--time-range", "0.4", "1.6", "-o", str(plain)]) == 0
    assert "trunk not solved" in capsys.readouterr().out
    legs = read_storage(plain)
    assert "lumbar_extension" not in legs.column_names
    np.testing.assert_array_equal(legs.data, ours.data[:, :len(legs.column_names)])
    errors = read_storage(tmp_path / "walk_ik_marker_errors.sto")
    np.testing.assert_array_equal(errors.column("marker_rms"), read_storage(tmp_path / "legs_ik_marker_errors.sto").column("marker_rms"))
    assert 0.03 < errors.column("torso_marker_rms").max() < 0.08  # 51.5 mm: the acromions moved (see lbmsk.kinematics.ik)
