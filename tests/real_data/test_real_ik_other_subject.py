"""Real OpenSim data (skipped with a reason when absent): ``lbmsk ik`` with a subject marker file
that ``lbmsk calibrate`` wrote for another subject (issue 24, results from elsewhere): of another
geometry it is refused naming the file and the landmark; of the same geometry (another age and mass)
it warns, naming both subjects and the fit's RMS; with the subject it was calibrated for it says
nothing."""

from __future__ import annotations

import re

from conftest import shared_data

from lbmsk.cli.main import main

CALIBRATED = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "72.6"]
OTHER = ["--sex", "male", "--age", "60", "--height", "1.8", "--mass", "80"]  # the same segment lengths
SMALLER = ["--sex", "female", "--age", "60", "--height", "1.55", "--mass", "55"]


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
    assert main(["ik", walk, *SMALLER, "--markers", str(markers), "-o", str(tmp_path / "smaller.mot")]) == 2
    refusal = capsys.readouterr().err.strip().splitlines()[-1]
    assert str(markers) in refusal and "registered on a model of height 1.8 m" in refusal, refusal
    assert not (tmp_path / "smaller.mot").exists()
    assert main(["ik", walk, *OTHER, "--markers", str(markers), "-o", str(tmp_path / "other.mot")]) == 0
    captured = capsys.readouterr()
    warning = [line for line in captured.err.splitlines() if "calibrated for another subject" in line]
    assert len(warning) == 1, captured.err
    assert "'male, 25 yr, 1.8 m, 72.6 kg" in warning[0] and "not 'male, 60 yr, 1.8 m, 80 kg" in warning[0]
    rms = float(re.search(r"RMS ([\d.]+) mm mean", warning[0]).group(1))
    assert rms == float(re.search(r"marker RMS mean ([\d.]+) mm", captured.out).group(1))  # the fit it reports
    assert abs(rms - own_rms) < 0.5  # the same geometry fits as well: the warning is about the subject, not the fit
