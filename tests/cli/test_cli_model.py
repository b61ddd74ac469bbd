"""`lbmsk urdf` and `lbmsk info`: outputs, and bad input as one line, exit 2, no file."""

import subprocess
import sys

import pytest

from lbmsk.cli.main import main
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion

SUBJECT_FLAGS = ["--sex", "female", "--age", "22", "--height", "1.65", "--mass", "60"]


def test_urdf_command_writes_file(tmp_path, capsys):
    out = tmp_path / "s.urdf"
    assert main(["urdf", *SUBJECT_FLAGS, "-o", str(out)]) == 0
    assert out.read_text().startswith("<?xml")
    assert "wrote" in capsys.readouterr().out


def test_urdf_from_subject_file(tmp_path):
    subject = tmp_path / "s.toml"
    subject.write_text('[subject]\nsex = "male"\nage = 25\nheight = 1.8\nmass = 80\ndominant = "left"\n')
    out = tmp_path / "s.urdf"
    assert main(["urdf", "--subject", str(subject), "-o", str(out)]) == 0
    assert "dominant left" in out.read_text()


def test_info_prints_segments_and_coordinates(capsys):
    assert main(["info", *SUBJECT_FLAGS]) == 0
    text = capsys.readouterr().out
    for needle in ("thigh_r", "foot_l", "ankle_eversion_r", "pelvis_tx", "54.8 %"):
        assert needle in text


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--sex", "female", "--age", "12", "--height", "1.65", "--mass", "60"], "'age'"),
        (["--sex", "female", "--age", "22", "--height", "4", "--mass", "60"], "'height'"),
        (["--sex", "female", "--age", "22", "--height", "1.65", "--mass", "2"], "'mass'"),
        (["--sex", "female", "--age", "22", "--height", "1.65", "--mass", "60", "--workouts", "-2"], "'workouts_per_week'"),
        (["--sex", "female", "--age", "22", "--height", "1.65"], "'mass'"),
        ([], "no subject"),
        (["--sex", "female", "--age", "abc", "--height", "1.65", "--mass", "60"], "--age"),
    ],
)
def test_bad_subject_one_line_exit_2_no_file(tmp_path, capsys, flags, needle):
    out = tmp_path / "s.urdf"
    with pytest.raises(SystemExit) if "abc" in flags else _nullcontext() as raised:
        code = main(["urdf", *flags, "-o", str(out)])
    if raised is not None and hasattr(raised, "value"):
        code = raised.value.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if "error" in line]
    assert len(errors) == 1 and needle in errors[0], err
    assert "Traceback" not in "\n".join(err)
    assert not out.exists()


def test_bad_subject_file(tmp_path, capsys):
    subject = tmp_path / "bad.toml"
    subject.write_text('sex = "alien"\nage = 25\nheight = 1.8\nmass = 80\n')
    out = tmp_path / "s.urdf"
    assert main(["urdf", "--subject", str(subject), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(subject) in err and "'sex'" in err and err.count("\n") == 1
    assert main(["urdf", "--subject", str(tmp_path / "missing.toml"), "-o", str(out)]) == 2
    assert "missing.toml" in capsys.readouterr().err
    assert not out.exists()


def test_console_entry_point_no_traceback(tmp_path):
    out = tmp_path / "s.urdf"
    result = subprocess.run([sys.executable, "-m", "lbmsk", "urdf", "--sex", "male", "--age", "5", "--height", "1.8",
                             "--mass", "80", "-o", str(out)], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "'age'" in result.stderr
    assert "Traceback" not in result.stderr and not out.exists()


class _nullcontext:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def test_top_level_library_api(tmp_path):
    import numpy as np
    from conftest import REPO

    import lbmsk

    example = REPO / "data" / "examples"
    model = lbmsk.build_model(lbmsk.Subject.from_toml(example / "subject.toml"))
    result = lbmsk.inverse_dynamics(model, read_motion(example / "squat.mot", model),
                                    read_external_loads(example / "squat_loads.xml"), lowpass=6.0)
    assert result.generalized_forces.shape == (201, 20) and result.names[9] == "knee_angle_r"
    from lbmsk.muscle.parameters import mtg_parameters

    so = lbmsk.static_optimization(mtg_parameters(model.subject), result.time, result.q, result.qd, result.generalized_forces)
    assert so.activations.shape == (2, 201, 14) and np.all(so.activations <= 1)
    from lbmsk.dynamics.inverse import rnea_frames  # the module stays importable

    assert callable(rnea_frames)
