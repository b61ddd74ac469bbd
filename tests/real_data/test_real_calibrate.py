"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/kinematics/test_calibrate.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import warnings

import pytest
from conftest import shared_data

from lbmsk import Subject
from lbmsk.kinematics.calibrate import calibrate
from lbmsk.kinematics.marker_map import read_marker_map
from lbmsk.model.multibody import build_model


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


def test_real_static_trial(capsys, tmp_path):
    from lbmsk.cli.main import main
    from lbmsk.io.trc import read_trc

    folder = shared_data("opensim_gait2354_walk1")
    out = tmp_path / "subject_markers.toml"
    flags = ["--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6"]
    assert main(["calibrate", str(folder / "subject01_static.trc"), *flags, "--markers", "gait2354",
                 "--estimate-height", "-o", str(out)]) == 0
    report = capsys.readouterr().out
    assert "R.Knee.Lat" in report and "height from the markers" in report
    # re-running replaces lbmsk's own file; a user's file is never replaced
    assert main(["calibrate", str(folder / "subject01_static.trc"), *flags, "--markers", "gait2354", "-o", str(out)]) == 0
    mine = tmp_path / "mine.toml"
    mine.write_text("# my notes\n")
    assert main(["calibrate", str(folder / "subject01_static.trc"), *flags, "--markers", "gait2354", "-o", str(mine)]) == 2
    assert mine.read_text() == "# my notes\n"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(Subject("male", 25, 1.75, 72.6))
    subject_map = read_marker_map(out, model.skeleton, 1.75)
    subject_map.check_complete("test")
    static = read_trc(folder / "subject01_static.trc")
    result = calibrate(model, static, read_marker_map("gait2354", model.skeleton, 1.75))
    assert result.pose_rms < 0.04  # m: model landmarks vs skin markers on a real subject
