"""The strength regression's "outside the paper's reference subjects" warning (issue 27): printed
where Eq. 6 is evaluated (the MTG parameters), once per command; not by a Subject being made, not by
commands that evaluate no MTG (calibrate, ik, id, info)."""

from __future__ import annotations

import warnings

import pytest
from conftest import REPO, shared_data

from lbmsk.cli.main import main
from lbmsk.errors import SubjectRangeWarning
from lbmsk.model.subject import Subject
from lbmsk.muscle.parameters import mtg_parameters

EXAMPLES = REPO / "data" / "examples"
# 1.75 m is below the male reference subjects' 1.78-1.85 m: one field outside, one warning line
SHORT = ["--sex", "male", "--age", "24", "--height", "1.75", "--mass", "78", "--upper-body"]
SQUAT = [str(EXAMPLES / "squat.mot"), "--loads", str(EXAMPLES / "squat_loads.xml")]


def _range_lines(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if "reference subjects" in line]


def test_a_subject_alone_does_not_warn_its_mtg_parameters_do():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        subject = Subject("male", 24, 1.75, 78)  # was a SubjectRangeWarning as soon as it was made
    assert [note.split(" = ")[0] for note in subject.reference_range_notes()] == ["subject field 'height'"]
    with pytest.warns(SubjectRangeWarning, match="'height' = 1.75 is outside"):
        mtg_parameters(subject)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mtg_parameters(Subject("male", 24, 1.80, 78))  # inside every range: no warning


@pytest.fixture
def always():
    with warnings.catch_warnings():
        warnings.simplefilter("always", SubjectRangeWarning)  # Python's own once-per-place filter is not what is tested
        yield


def test_so_warns_once_id_not_at_all(tmp_path, capsys, always):
    assert main(["id", *SQUAT, *SHORT, "-o", str(tmp_path / "id.sto")]) == 0
    assert _range_lines(capsys) == []
    assert main(["so", *SQUAT, *SHORT, "--solver", "qp", "-o", str(tmp_path / "so")]) == 0
    assert len(_range_lines(capsys)) == 1
    assert main(["strength", *SHORT, "-o", str(tmp_path / "strength")]) == 0
    assert len(_range_lines(capsys)) == 1  # a second command prints it again: once per command, not per process


def test_track_warns_once(tmp_path, capsys, always):
    pytest.importorskip("casadi")
    # one IPOPT iteration: the warnings are printed before the solve, whatever it gives (3: not converged)
    # without --upper-body: track makes the subject again with it (its default), which printed the warning twice
    code = main(["track", *SQUAT, *SHORT[:-1], "--start", "0.5", "--stop", "0.6", "--nodes", "2", "--max-iter", "1",
                 "-o", str(tmp_path / "track")])
    assert code in (0, 3)
    assert len(_range_lines(capsys)) == 1


def test_calibrate_and_ik_do_not_warn(tmp_path, capsys, always):
    folder = shared_data("opensim_gait2354_walk1")
    subject = ["--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6"]
    markers = tmp_path / "subject01_markers.toml"
    assert main(["calibrate", str(folder / "subject01_static.trc"), *subject, "--markers", "gait2354",
                 "-o", str(markers)]) == 0
    assert _range_lines(capsys) == []
    assert main(["ik", str(folder / "subject01_walk1.trc"), *subject, "--markers", str(markers),
                 "--time-range", "0.4", "0.5", "-o", str(tmp_path / "ik.mot")]) == 0
    assert _range_lines(capsys) == []


def test_urdf_warns_once_its_effort_limits_are_the_regressions(tmp_path, capsys, always):
    # joint_efforts: each joint's effort limit is the larger |tau0| of Eq. 6, extrapolated here too
    assert main(["urdf", *SHORT, "-o", str(tmp_path / "s.urdf")]) == 0
    assert len(_range_lines(capsys)) == 1
