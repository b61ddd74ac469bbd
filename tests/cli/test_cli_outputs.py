"""Never lose a user's data: no command writes over one of its inputs or over a file lbmsk did not
write, `lbmsk batch` replaces only its own results and only when asked, and batch workers die
with their parent. The CLI runs in a subprocess: exit code, exactly one stderr line, no traceback,
the user's files byte-identical afterwards."""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

import lbmsk
from lbmsk import Subject
from lbmsk.batch.markers import MARKER_NAME
from lbmsk.examples import write_squat_example

PACKAGE_PARENT = str(Path(lbmsk.__file__).resolve().parents[1])
ENV = {**os.environ, "PYTHONPATH": PACKAGE_PARENT + os.pathsep + os.environ.get("PYTHONPATH", "")}


def lbmsk_cli(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lbmsk", *map(str, args)], capture_output=True, text=True,
                          env=ENV, cwd=cwd, timeout=300)


def assert_refused(result: subprocess.CompletedProcess, *needles: str, code: int = 2) -> str:
    assert result.returncode == code, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lbmsk: error: "), result.stderr
    assert all(needle in lines[0] for needle in needles), lines[0]
    return lines[0]


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (relative path -> bytes)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def squat(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("squat")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_squat_example(folder, Subject("male", 24, 1.80, 78.0, upper_body=True))  # whole-body loads
    return folder


@pytest.fixture
def d(squat, tmp_path) -> Path:
    """A fresh copy of the squat trial (squat.mot, squat_loads.xml, squat_grf.mot, subject.toml)."""
    folder = tmp_path / "d"
    folder.mkdir()
    for path in squat.iterdir():
        (folder / path.name).write_bytes(path.read_bytes())
    return folder


def _id_args(d: Path):
    return ["id", d / "squat.mot", "--loads", d / "squat_loads.xml", "--subject", d / "subject.toml"]


# ------------------------------------------------------------------------------ single commands


def test_id_output_is_the_motion_or_the_loads_data(d):
    before = snapshot(d)
    assert_refused(lbmsk_cli(*_id_args(d), "-o", d / "squat.mot"), "squat.mot", "motion input")
    assert_refused(lbmsk_cli(*_id_args(d), "-o", d / "squat_grf.mot"), "squat_grf.mot", "loads data input")
    os.link(d / "squat.mot", d / "alias.mot")  # the same file under another name
    before["alias.mot"] = before["squat.mot"]
    assert_refused(lbmsk_cli(*_id_args(d), "-o", d / "alias.mot"), "motion input")
    (d / "link.mot").symlink_to(d / "squat_grf.mot")
    assert_refused(lbmsk_cli(*_id_args(d), "-o", d / "link.mot"), "loads data input")
    (d / "link.mot").unlink()
    assert snapshot(d) == before


def test_id_replaces_its_own_output_but_not_a_users_file(d):
    out = d / "id.sto"
    assert lbmsk_cli(*_id_args(d), "-o", out).returncode == 0
    first = out.read_bytes()
    result = lbmsk_cli(*_id_args(d), "--lowpass", "8", "-o", out)  # an earlier lbmsk result: replaced (as 0.1)
    assert result.returncode == 0, result.stderr
    assert out.read_bytes() != first
    mine = d / "mine.sto"
    mine.write_text("my own table\nendheader\ntime\tx\n0\t1\n")
    before = snapshot(d)
    assert_refused(lbmsk_cli(*_id_args(d), "-o", mine), "mine.sto", "not written by lbmsk")
    assert snapshot(d) == before


def test_so_torques_inside_the_output_folder(d):
    out = d / "out"
    assert lbmsk_cli("so", *_id_args(d)[1:], "-o", out).returncode == 0
    before = snapshot(d)
    args = ["so", d / "squat.mot", "--subject", d / "subject.toml", "--torques", out / "activations.sto", "-o", out]
    assert_refused(lbmsk_cli(*args), "activations.sto", "torques input")
    weights = out / "summary.json"
    assert_refused(lbmsk_cli("so", *_id_args(d)[1:], "--weights", weights, "-o", out), "weights input")
    assert snapshot(d) == before


def test_other_commands_refuse_their_inputs(d):
    before = snapshot(d)
    assert_refused(lbmsk_cli("urdf", "--subject", d / "subject.toml", "-o", d / "subject.toml"), "subject input")
    (d / "isometric.csv").write_text("x\n")  # an --mtg-params file named like a strength output, in the output folder
    before = snapshot(d)
    assert_refused(lbmsk_cli("strength", "--subject", d / "subject.toml", "--mtg-params", d / "isometric.csv", "-o", d),
                   "isometric.csv", "mtg-params input")
    inputs = d / "inputs.sto"
    inputs.write_text("t\nversion=1\nendheader\ntime\tknee_angle_r_moment\n0\t0\n1\t0\n")
    before = snapshot(d)
    assert_refused(lbmsk_cli("simulate", "--level", "torque", "--inputs", inputs, "--subject", d / "subject.toml",
                             "--t-end", "0.1", "-o", inputs), "inputs input")
    assert_refused(lbmsk_cli("simulate", "--level", "torque", "--inputs", inputs, "--subject", d / "subject.toml",
                             "--t-end", "0.1", "--loads", d / "squat_loads.xml", "-o", d / "squat_grf.mot"), "loads data input")
    assert snapshot(d) == before


# ------------------------------------------------------------------------------------ exit codes


@pytest.mark.parametrize("raised, code, needle", [
    ("lbmsk.errors.SubjectError('bad subject')", 2, "bad subject"),
    ("lbmsk.errors.SolverError('solver failed')", 3, "solver failed"),
    ("lbmsk.errors.SimulationError('diverged')", 4, "diverged"),
    ("lbmsk.errors.ResourceLimitError('too big')", 5, "too big"),
    ("MemoryError()", 5, "out of memory"),
    ("KeyboardInterrupt()", 130, "interrupted"),
    ("RuntimeError('a bug\\nover two lines')", 1, "internal error: RuntimeError: a bug over two lines"),
])
def test_exit_codes_one_line(tmp_path, raised, code, needle):
    script = tmp_path / "run.py"
    script.write_text(
        "import sys, lbmsk.errors, lbmsk.model.info\n"
        f"def boom(*args, **kwargs):\n    raise {raised}\n"
        "lbmsk.model.info.model_info_text = boom\n"
        "from lbmsk.cli.main import main\n"
        "sys.exit(main(['info', '--sex', 'male', '--age', '24', '--height', '1.8', '--mass', '78']))\n")
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=ENV, timeout=120)
    assert result.returncode == code, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in result.stderr, result.stderr
    assert lines[0].startswith("lbmsk: error: " if code != 130 else "lbmsk: interrupted")


def test_help_documents_exit_codes():
    text = lbmsk_cli("--help").stdout
    for code in ("0 ", "1 ", "2 ", "3 ", "4 ", "5 ", "130"):
        assert f"\n  {code}" in text, text


def test_cli_modules_import_no_other_command():
    """main builds the parser (and tunes the process's allocator); command modules share only
    lbmsk.cli._common and the exit codes (no cycles)."""
    folder = Path(lbmsk.__file__).parent / "cli"
    for path in folder.glob("*.py"):
        tree = ast.parse(path.read_text())
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
        imported |= {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        cli = {name for name in imported if name.startswith("lbmsk.cli")}
        if path.name == "__init__.py":
            assert cli == {"lbmsk.cli.main"}
        elif path.name == "main.py":
            assert cli == {"lbmsk.cli._common", "lbmsk.cli.allocator", "lbmsk.cli.exit_codes"}
        elif path.name in ("allocator.py", "exit_codes.py"):
            assert cli == set()
        else:
            assert cli <= {"lbmsk.cli._common", "lbmsk.cli.exit_codes"}, (path.name, cli)


# ----------------------------------------------------------------------------------------- batch


def test_batch_glob_into_the_motions_folder_keeps_a_users_folder(d):
    (d / "squat").mkdir()
    (d / "squat" / "notes.txt").write_text("my notes\n")
    before = snapshot(d)
    result = lbmsk_cli("batch", d / "squat.mot", "-o", d, "--subject", d / "subject.toml", "--workers", "0")
    assert_refused(result, str(d / "squat"), "not a trial folder lbmsk wrote")
    assert snapshot(d) == before and not (d / "summary.csv").exists()


def test_batch_trial_named_like_its_motion_file(d):
    manifest = d / "m.csv"
    manifest.write_text("trial,motion,loads,subject\nsquat.mot,squat.mot,squat_loads.xml,subject.toml\n")
    before = snapshot(d)
    assert_refused(lbmsk_cli("batch", manifest, "-o", d, "--workers", "0"), "squat.mot", "motion input")
    manifest.write_text("trial,motion,loads,subject\nsubject.toml,squat.mot,squat_loads.xml,subject.toml\n")
    before = snapshot(d)
    assert_refused(lbmsk_cli("batch", manifest, "-o", d, "--workers", "0"), "subject.toml", "subject input")
    assert snapshot(d) == before


def test_batch_manifest_named_summary_csv_in_outdir(d):
    manifest = d / "summary.csv"
    manifest.write_text("trial,motion,loads,subject\nt1,squat.mot,squat_loads.xml,subject.toml\n")
    before = snapshot(d)
    assert_refused(lbmsk_cli("batch", manifest, "-o", d, "--workers", "0"), "summary.csv", "manifest input")
    assert snapshot(d) == before


def _manifest(d: Path, names=("t1", "t2")) -> Path:
    manifest = d / "m.csv"
    manifest.write_text("trial,motion,loads,subject\n" + "".join(f"{n},squat.mot,squat_loads.xml,subject.toml\n" for n in names))
    return manifest


def test_batch_users_summary_and_staging_are_not_lbmsks(d, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.csv").write_text("my,own\n1,2\n")
    before = snapshot(out)
    assert_refused(lbmsk_cli("batch", _manifest(d), "-o", out, "--workers", "0", "--overwrite"), "summary.csv",
                   "not a summary lbmsk batch wrote")
    assert snapshot(out) == before
    (out / "summary.csv").unlink()
    (out / ".staging").mkdir()
    (out / ".staging" / "precious.txt").write_text("mine\n")
    before = snapshot(out)
    assert_refused(lbmsk_cli("batch", _manifest(d), "-o", out, "--workers", "0"), ".staging", "not lbmsk's staging")
    assert snapshot(out) == before


def test_batch_rerun_needs_resume_or_overwrite_and_keeps_users_files(d, tmp_path):
    out = tmp_path / "out"
    manifest = _manifest(d)
    first = lbmsk_cli("batch", manifest, "-o", out, "--workers", "0")
    assert first.returncode == 0, first.stderr
    (out / "t1" / "notes.txt").write_text("my notes on t1\n")
    (out / "t1" / "plots").mkdir()
    (out / "t1" / "plots" / "fig.txt").write_text("a figure\n")
    before = snapshot(out)
    assert_refused(lbmsk_cli("batch", manifest, "-o", out, "--workers", "0"), "earlier result", "--resume", "--overwrite")
    assert snapshot(out) == before
    resumed = lbmsk_cli("batch", manifest, "-o", out, "--workers", "0", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert (out / "t1" / "notes.txt").read_bytes() == before["t1/notes.txt"]
    old_id = (out / "t1" / "id.sto").stat().st_ino
    overwritten = lbmsk_cli("batch", manifest, "-o", out, "--workers", "0", "--overwrite")
    assert overwritten.returncode == 0, overwritten.stderr
    assert (out / "t1" / "id.sto").stat().st_ino != old_id  # recomputed
    after = snapshot(out)
    for name in ("t1/notes.txt", "t1/plots/fig.txt"):
        assert after[name] == before[name]
    assert "kept 2 other file(s)" in overwritten.stdout
    # a user's file with the name of an output the new run writes: refused, even with --overwrite
    (out / "t2" / "activations.sto").write_text("my activations\n")
    before = snapshot(out)
    assert_refused(lbmsk_cli("batch", manifest, "-o", out, "--workers", "0", "--overwrite", "--steps", "id,so"),
                   "activations.sto", "not an lbmsk output")
    assert snapshot(out) == before


def test_batch_output_is_an_input(d, tmp_path):
    out = tmp_path / "out"
    assert lbmsk_cli("batch", _manifest(d, ["t1"]), "-o", out, "--workers", "0").returncode == 0
    manifest = d / "m2.csv"  # a trial whose motion is an earlier trial's output, replaced by the re-run
    manifest.write_text(f"trial,motion,subject\nt1,{out / 't1' / 'id.sto'},subject.toml\n")
    before = snapshot(out)
    assert_refused(lbmsk_cli("batch", manifest, "-o", out, "--workers", "0", "--overwrite"), "id.sto", "motion input")
    assert snapshot(out) == before


def _processes_in_group(pgid: int) -> list[int]:
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(stat.parent.name))
    return alive


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to see the workers")
def test_sigkill_of_the_batch_parent_ends_its_workers(d, tmp_path):
    out = tmp_path / "out"
    manifest = _manifest(d, [f"t{i:02d}" for i in range(60)])
    # No pipes: surviving workers would hold them open (and a read would wait for them).
    process = subprocess.Popen([sys.executable, "-m", "lbmsk", "batch", str(manifest), "-o", str(out), "--steps", "id,so",
                                "--workers", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV,
                               start_new_session=True)
    deadline = time.monotonic() + 120
    while len(list(out.glob(f"*/{MARKER_NAME}"))) < 2:
        assert process.poll() is None
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)  # the parent only: its workers must notice
    process.wait()
    deadline = time.monotonic() + 5.0
    while _processes_in_group(process.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    survivors = _processes_in_group(process.pid)
    for pid in survivors:  # do not leave them running if the test fails
        os.kill(pid, signal.SIGKILL)
    assert survivors == []  # workers, fork server and resource tracker gone
    committed = sorted(p.name for p in out.iterdir() if p.is_dir() and not p.name.startswith("."))
    time.sleep(2.0)
    assert sorted(p.name for p in out.iterdir() if p.is_dir() and not p.name.startswith(".")) == committed
    assert len(committed) < 60
    resumed = lbmsk_cli("batch", manifest, "-o", out, "--steps", "id,so", "--workers", "2", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert not (out / ".staging").exists()
