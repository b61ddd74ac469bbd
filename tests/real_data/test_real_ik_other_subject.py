"""Real OpenSim data (skipped with a reason when absent): ``lbmsk ik`` with a subject marker file
that ``lbmsk calibrate`` wrote for another subject warns, naming both subjects and the fit's RMS
(issue 24, results from elsewhere); with the subject it was calibrated for it says nothing."""

from __future__ import annotations

import re

from conftest import shared_data

from lbmsk.cli.main import main

CALIBRATED = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "72.6"]
OTHER = ["--sex", "female", "--age", "60", "--height", "1.55", "--mass", "55"]


def test_ik_warns_with_the_rms_for_a_marker_file_of_another_subject(tmp_path, capsys):
    folder = shared_data("opensim_gait2354_walk1")
    markers = tmp_path / "subject_markers.toml"
    assert main(["calibrate", str(folder / "subject01_static.trc"), *CALIBRATED, "--markers", "gait2354",
                 "-o", str(markers)]) == 0
    assert "subject_fields_sha256=" in markers.read_text()
    capsys.readouterr()
    walk = str(folder / "subject01_walk1.trc")
    assert main(["ik", walk, *CALIBRATED, "--markers", str(markers), "-o", str(tmp_path / "same.mot")]) == 0
    captured = capsys.readouterr()
    assert "calibrated for another subject" not in captured.err
    own_rms = float(re.search(r"marker RMS mean ([\d.]+) mm", captured.out).group(1))
    assert main(["ik", walk, *OTHER, "--markers", str(markers), "-o", str(tmp_path / "other.mot")]) == 0
    captured = capsys.readouterr()
    warning = [line for line in captured.err.splitlines() if "calibrated for another subject" in line]
    assert len(warning) == 1, captured.err
    assert "'male, 25 yr, 1.8 m, 72.6 kg" in warning[0] and "not 'female, 60 yr, 1.55 m, 55 kg" in warning[0]
    rms = float(re.search(r"RMS ([\d.]+) mm mean", warning[0]).group(1))
    assert rms == float(re.search(r"marker RMS mean ([\d.]+) mm", captured.out).group(1))  # the fit it reports
    assert rms > 3 * own_rms  # measured: 54.8 mm against 9.9 mm for the subject it was calibrated for
