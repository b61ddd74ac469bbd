"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/kinematics/test_calibrate.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import warnings

import numpy as np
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
    result = calibrate(model, static, read_marker_map("gait2354", model.skeleton, 1.75, sex="male"))
    assert result.pose_rms < 0.04  # m: model landmarks vs skin markers on a real subject


# -- issue 23 ----------------------------------------------------------------------------------

SUBJECT = ["--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6"]
# OpenSim's scale tool on this subject (subject01_simbody.osim, its <scale_factors>; the generic
# marker places of gait2354_Scale_MarkerSet.xml): the distances it measured, in m
OPENSIM_ASIS_WIDTH = 0.256 * 1.02458  # R.ASIS-L.ASIS generic z = +-0.128 m, pelvis factor 1.02458
OPENSIM_HEEL_TOE = float(np.hypot(0.28, 0.015)) * 1.02708  # Heel (-0.02, 0.02, 0) to Toe.Tip (0.26, 0.005, 0), calcn 1.02708
OPENSIM_FEMUR = 0.3959 * 1.14724  # hip to knee at 0 deg (knee spline y(0) = -0.3959) x femur factor
OPENSIM_TIBIA = 0.425065  # knee to ankle in the scaled tibia (0.43 x 0.988523)


def _moved_copy(source, target, marker: str, dy_mm: float) -> None:
    """The TRC with one marker's Y (mm) shifted in every frame: a marker stuck back elsewhere."""
    lines = source.read_text().splitlines()
    labels = lines[3].split("\t")
    column = labels.index(marker)  # data columns: Frame#, Time, then X, Y, Z per marker (labels tab-spaced)
    out = lines[:5]
    for line in lines[5:]:
        cells = line.split("\t")
        if len(cells) > column + 1 and cells[column + 1].strip():
            cells[column + 1] = f"{float(cells[column + 1]) + dy_mm:.5f}"
        out.append("\t".join(cells))
    target.write_text("\n".join(out) + "\n")


def test_real_scale_segments_against_opensim_and_flow_to_ik(capsys, tmp_path):
    from lbmsk.cli.main import main

    folder = shared_data("opensim_gait2354_walk1")
    static = folder / "subject01_static.trc"
    out = tmp_path / "subject_markers.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["calibrate", str(static), *SUBJECT, "--markers", "gait2354", "--scale-segments", "-o", str(out)]) == 0
    report = capsys.readouterr().out
    model = build_model(Subject.from_toml(out))
    scales = dict(model.subject.segment_scale)
    assert set(scales) == {"pelvis", "thigh_r", "leg_r", "foot_r", "thigh_l", "leg_l", "foot_l"}
    assert "pelvis   1.0631" in report and "segment scale factors" in out.read_text()
    # the distances measured are OpenSim's where the definitions match (the same marker pairs)
    anthro = model.anthropometry
    # (gait2354.toml's a-priori ASIS are +-0.0705 of height apart; OpenSim averages both feet)
    assert scales["pelvis"] * 0.141 * 1.75 == pytest.approx(OPENSIM_ASIS_WIDTH, rel=1e-3)
    heel_toe = np.mean([np.linalg.norm(anthro.segments[f"foot_{s}"].landmarks["CAL"] - anthro.segments[f"foot_{s}"].landmarks["TTII"])
                        for s in "rl"])
    assert heel_toe == pytest.approx(OPENSIM_HEEL_TOE, rel=2e-3)
    # the scaled thigh and leg lengths against OpenSim's scaled femur and tibia (its manual scale factors)
    thigh = np.mean([anthro.segments[f"thigh_{s}"].length for s in "rl"])
    leg = np.mean([np.linalg.norm(anthro.segments[f"leg_{s}"].landmarks["AJC"]) for s in "rl"])
    assert thigh == pytest.approx(OPENSIM_FEMUR, rel=0.05) and leg == pytest.approx(OPENSIM_TIBIA, rel=0.05)
    # the scaled subject flows to ik through the output (a subject file too); a height-only subject is refused
    ik = tmp_path / "walk.mot"
    walk = str(folder / "subject01_walk1.trc")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["ik", walk, "--subject", str(out), "--markers", str(out), "--time-range", "0.5", "0.7",
                     "-o", str(ik)]) == 0
        assert "segments scaled pelvis 1.0631" in ik.read_text().split("endheader")[0]
        capsys.readouterr()
        assert main(["ik", walk, *SUBJECT, "--markers", str(out), "-o", str(tmp_path / "walk2.mot")]) == 2
    error = capsys.readouterr().err
    assert "subject_markers.toml" in error and "scaled 1.0631" in error and "--subject" in error
    assert not (tmp_path / "walk2.mot").exists()


def test_real_estimated_height_warns_beyond_three_percent(capsys, tmp_path):
    from lbmsk.cli.main import main

    folder = shared_data("opensim_gait2354_walk1")
    flags = ["--sex", "male", "--age", "25", "--mass", "72.6", "--markers", "gait2354", "--estimate-height"]
    for height, warns in (("1.80", True), ("1.85", False)):  # the markers say 1.867 m: +3.7 %, +0.9 %
        assert main(["calibrate", str(folder / "subject01_static.trc"), "--height", height, *flags,
                     "-o", str(tmp_path / "m.toml")]) == 0
        captured = capsys.readouterr()
        assert "height from the markers: 1.867 m" in captured.out
        assert ("suggest a height of 1.867 m" in captured.err and f"subject's {float(height):g} m" in captured.err) == warns


def test_real_several_static_trials_report_a_moved_marker(capsys, tmp_path):
    from lbmsk.cli.main import main

    folder = shared_data("opensim_gait2354_walk1")
    static = folder / "subject01_static.trc"
    moved = tmp_path / "static_moved.trc"
    _moved_copy(static, moved, "R.Thigh.Front", -20.0)  # 20 mm lower on the thigh
    out = tmp_path / "subject_markers.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["calibrate", str(static), str(moved), *SUBJECT, "--markers", "gait2354", "-o", str(out)]) == 0
    report = capsys.readouterr().out
    rows = {line.split()[0]: [float(x) for x in line.split()[2:]] for line in report.splitlines()
            if line.startswith("    ") and len(line.split()) == 3 and line.split()[0][0] in "RLV"}
    assert rows["R.Thigh.Front"][0] == pytest.approx(20.0, abs=0.5)
    assert max(v[0] for name, v in rows.items() if name != "R.Thigh.Front") < 1.0
    assert "mean of 2 trials" in report and "marker movement between the 2 static trials" in out.read_text()


def test_real_calibrate_replaces_its_own_outputs_only(capsys, tmp_path):
    from lbmsk.cli.main import main
    from lbmsk.io.output_paths import written_by_lbmsk

    folder = shared_data("opensim_gait2354_walk1")
    static = str(folder / "subject01_static.trc")
    out, again = tmp_path / "subject_markers.toml", tmp_path / "again.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["calibrate", static, *SUBJECT, "--markers", "gait2354", "--scale-segments", "-o", str(out)]) == 0
        assert written_by_lbmsk(out)
        # re-run onto its own output, and from its own output (subject and map) into another
        assert main(["calibrate", static, *SUBJECT, "--markers", "gait2354", "--scale-segments", "-o", str(out)]) == 0
        assert main(["calibrate", static, "--subject", str(out), "--markers", str(out), "-o", str(again)]) == 0
        assert main(["calibrate", static, "--subject", str(out), "--markers", "gait2354", "-o", str(out)]) == 2
        mine = tmp_path / "mine.toml"
        mine.write_text("# lbmsk_version in my notes\n[subject]\n")
        assert not written_by_lbmsk(mine)
        assert main(["calibrate", static, *SUBJECT, "--markers", "gait2354", "-o", str(mine)]) == 2
    assert "is the subject input" in capsys.readouterr().err
    assert mine.read_text() == "# lbmsk_version in my notes\n[subject]\n"
