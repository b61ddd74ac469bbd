"""``lbmsk calibrate``'s options of issue 23 refused before any work when they are wrong (one line,
exit 2, naming the option and the value); the real-data runs are in tests/real_data/test_real_calibrate.py."""

from __future__ import annotations

from _cli_probe import refused

SUBJECT = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "80"]


def test_scale_only_names_known_segments_and_needs_scale_segments(capsys, tmp_path):
    out = tmp_path / "m.toml"
    static = tmp_path / "absent.trc"  # never read: the options are refused first
    refused(capsys, ["calibrate", static, *SUBJECT, "--markers", "gait2354", "--scale-segments", "--scale-only", "thigh,arm",
                     "-o", out], "--scale-only", "unknown segment 'arm'")
    refused(capsys, ["calibrate", static, *SUBJECT, "--markers", "gait2354", "--scale-only", "thigh", "-o", out],
            "--scale-only", "needs --scale-segments")
    refused(capsys, ["calibrate", static, *SUBJECT, "--markers", "gait2354", "--scale-segments", "--scale-only", " , ",
                     "-o", out], "--scale-only", "names no segment")
    assert not out.exists()
    # the good options get past the checks to the (absent) static trial
    refused(capsys, ["calibrate", static, *SUBJECT, "--markers", "gait2354", "--scale-segments", "--scale-only",
                     "pelvis,thigh_r,leg", "-o", out], "absent.trc")
