"""`lbmsk id` with bad input: one line naming the file, line and column; exit 2; no output file."""

import pytest

from lbmsk.cli.main import main

FLAGS = ["--sex", "female", "--age", "22", "--height", "1.65", "--mass", "60", "--missing", "zero"]
HEADER = "trial\nversion=1\nnRows={rows}\nnColumns=3\ninDegrees=yes\nendheader\n"
GOOD_ROWS = ["0.00\t1.0\t2.0", "0.01\t1.5\t2.5", "0.02\t2.0\t3.0", "0.03\t2.5\t3.5"]


def _file(tmp_path, text, name="m.mot"):
    path = tmp_path / name
    path.write_text(text)
    return path


CASES = {
    "truncated header": ("trial\nversion=1\nnRows=4\n", ["endheader"]),
    "missing endheader": ("trial\nversion=1\ninDegrees=yes\ntime\thip_flexion_r\tknee_angle_r\n" + "\n".join(GOOD_ROWS) + "\n", ["endheader"]),
    "non-numeric cell": (HEADER.format(rows=4) + "time\thip_flexion_r\tknee_angle_r\n" + "\n".join(GOOD_ROWS[:2] + ["0.02\tabc\t3.0"] + GOOD_ROWS[3:]) + "\n", ["line 10", "hip_flexion_r"]),  # noqa: E501
    "nan": (HEADER.format(rows=4) + "time\thip_flexion_r\tknee_angle_r\n" + "\n".join(GOOD_ROWS[:3] + ["0.03\t2.5\tnan"]) + "\n", ["line 11", "knee_angle_r"]),
    "decreasing time": (HEADER.format(rows=4) + "time\thip_flexion_r\tknee_angle_r\n" + "\n".join(GOOD_ROWS[:2] + ["0.005\t2.0\t3.0"] + GOOD_ROWS[3:]) + "\n", ["line 10", "time"]),  # noqa: E501
    "duplicate column": (HEADER.format(rows=4) + "time\thip_flexion_r\thip_flexion_r\n" + "\n".join(GOOD_ROWS) + "\n", ["hip_flexion_r", "duplicate"]),
    "unknown unit": (HEADER.format(rows=4).replace("inDegrees=yes", "inDegrees=grad") + "time\thip_flexion_r\tknee_angle_r\n" + "\n".join(GOOD_ROWS) + "\n", ["inDegrees"]),  # noqa: E501
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_motion_file(tmp_path, capsys, case):
    text, needles = CASES[case]
    motion = _file(tmp_path, text)
    out = tmp_path / "id.sto"
    assert main(["id", str(motion), *FLAGS, "--lowpass", "0", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if line.startswith("lbmsk: error")]
    assert len(errors) == 1, err
    assert "m.mot" in errors[0] and all(needle.lower() in errors[0].lower() for needle in needles), errors[0]
    assert not out.exists() and not list(tmp_path.glob(".id.sto*"))


def test_csv_without_units_needs_units_flag(tmp_path, capsys):
    motion = _file(tmp_path, "time,hip_flexion_r,knee_angle_r\n" + "\n".join(r.replace("\t", ",") for r in GOOD_ROWS) + "\n", "m.csv")
    out = tmp_path / "id.csv"
    assert main(["id", str(motion), *FLAGS, "--lowpass", "0", "-o", str(out)]) == 2
    assert "--units" in capsys.readouterr().err and not out.exists()
    assert main(["id", str(motion), *FLAGS, "--lowpass", "0", "--units", "deg", "-o", str(out)]) == 0
    assert out.exists()


def test_missing_coordinates_listed(tmp_path, capsys):
    motion = _file(tmp_path, HEADER.format(rows=4) + "time\thip_flexion_r\tknee_angle_r\n" + "\n".join(GOOD_ROWS) + "\n")
    out = tmp_path / "id.sto"
    flags = [f for f in FLAGS if f not in ("--missing", "zero")]
    assert main(["id", str(motion), *flags, "--lowpass", "0", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pelvis_tx" in err and "ankle_adduction_l" in err and "hip_flexion_r," not in err
    assert not out.exists()


def test_missing_files_and_bad_options(tmp_path, capsys):
    out = tmp_path / "id.sto"
    assert main(["id", str(tmp_path / "none.mot"), *FLAGS, "-o", str(out)]) == 2
    assert "none.mot" in capsys.readouterr().err
    motion = _file(tmp_path, HEADER.format(rows=4) + "time\thip_flexion_r\tknee_angle_r\n" + "\n".join(GOOD_ROWS) + "\n")
    assert main(["id", str(motion), *FLAGS, "--loads", str(tmp_path / "none.xml"), "-o", str(out)]) == 2
    assert "none.xml" in capsys.readouterr().err
    assert main(["id", str(motion), *FLAGS, "-o", str(tmp_path / "id.txt")]) == 2
    assert "id.txt" in capsys.readouterr().err
    assert not out.exists()


def _subprocess_lbmsk(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "lbmsk", *map(str, args)], capture_output=True, text=True)


def _motion_rows(n, rate=100.0):
    return "\n".join(f"{k / rate:.4f}\t{1.0 + 0.01 * k}\t{2.0 + 0.02 * k}" for k in range(n))


@pytest.mark.parametrize("case", ["three frames filtered", "nan cocontraction", "nan hip offset", "bad bytes subject",
                                  "low-rate grf"])
def test_no_traceback_on_hostile_input(tmp_path, case):
    motion = _file(tmp_path, HEADER.format(rows=40) + "time\thip_flexion_r\tknee_angle_r\n" + _motion_rows(40) + "\n")
    out = tmp_path / "out"
    base = ["--sex", "female", "--age", "22", "--height", "1.65", "--mass", "60", "--missing", "zero"]
    if case == "three frames filtered":
        short = _file(tmp_path, HEADER.format(rows=3) + "time\thip_flexion_r\tknee_angle_r\n" + _motion_rows(3) + "\n", "short.mot")
        args = ["id", short, *base, "-o", out / "id.sto"]
    elif case == "nan cocontraction":
        args = ["so", motion, *base, "--lowpass", "0", "--solver", "qp", "--cocontraction", "nan", "-o", out]
    elif case == "nan hip offset":
        args = ["id", motion, *base, "--source-hip-offset", "nan", "0", "0", "-o", out / "id.sto"]
    elif case == "bad bytes subject":
        subject = tmp_path / "s.toml"
        subject.write_bytes(b'sex = "\xff\xfe"\n')
        args = ["id", motion, "--subject", subject, "--missing", "zero", "-o", out / "id.sto"]
    else:  # a 10 Hz force file cannot be low-passed at 6 Hz
        grf = _file(tmp_path, "grf\nversion=1\ninDegrees=no\nendheader\ntime\tground_force_vx\tground_force_vy\tground_force_vz\n"
                    + "\n".join(f"{k / 10:.2f}\t0\t300\t0" for k in range(10)) + "\n", "grf.mot")
        args = ["id", motion, *base, "--grf", grf, "-o", out / "id.sto"]
    result = _subprocess_lbmsk(*args)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("lbmsk: error")]
    assert len(errors) == 1, result.stderr
    assert not out.exists() or not any(out.iterdir())
