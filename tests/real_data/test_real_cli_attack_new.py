"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/cli/test_cli_attack_new.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import pytest
from _cli_probe import refused
from conftest import REPO, shared_data

EXAMPLES = REPO / "data" / "examples"
SUBJECT = ["--subject", str(EXAMPLES / "subject.toml")]




@pytest.mark.parametrize("window", [("5", "1"), ("nan", "1"), ("100", "200")])
def test_ik_time_range_without_frames_names_the_option(tmp_path, capsys, window):
    trc = shared_data("opensim_gait2354_walk1", "subject01_walk1.trc")
    out = tmp_path / "ik.mot"
    refused(capsys, ["ik", trc, *SUBJECT, "--markers", tmp_path / "unused.toml", "--time-range", *window, "-o", out],
             "--time-range")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["id", "so"])
@pytest.mark.parametrize("window", [("100", "200"), ("5", "1"), ("nan", "1")])
def test_marker_motion_time_range_without_frames_is_refused_before_ik(tmp_path, capsys, command, window):
    """Checked against the TRC's time column before the IK: the subject marker file (read by the IK)
    does not even exist here."""
    folder = shared_data("opensim_gait2354_walk1")
    out = tmp_path / ("id.sto" if command == "id" else "so")
    refused(capsys, [command, folder / "subject01_walk1.trc", "--markers", tmp_path / "unused.toml",
                      "--loads", folder / "subject01_walk1_grf.xml", *SUBJECT, "--time-range", *window, "-o", out],
             "--time-range", "no frames of", "0 to 2.5 s")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("window, option, said", [
    (["--start", "100", "--stop", "200"], "--start/--stop", "no frames of"),
    (["--start", "3"], "--start/--stop", "no frames of"),
    (["--stop", "-1"], "--start/--stop", "no frames of"),
    (["--start", "2.5"], "--start/--stop", "1 frame (at least 2 needed)"),
    (["--time-range", "100", "200"], "--time-range", "no frames of"),
])
def test_track_marker_motion_window_without_frames_is_refused_before_ik(tmp_path, capsys, window, option, said):
    """As for id/so: checked against the TRC's time column before the IK (the subject marker file the
    IK would read does not exist); a tracking window needs two frames."""
    folder = shared_data("opensim_gait2354_walk1")
    out = tmp_path / "out"
    refused(capsys, ["track", folder / "subject01_walk1.trc", "--markers", tmp_path / "unused.toml",
                      "--loads", folder / "subject01_walk1_grf.xml", *SUBJECT, "--nodes", "3", *window, "-o", out],
             option, said, "0 to 2.5 s")
    assert list(tmp_path.iterdir()) == []
