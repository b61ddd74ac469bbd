"""`lbmsk batch`: manifests, failure isolation, atomic outputs, resume after a kill, Ctrl-C, Dask.

The synthetic trials are the bundled squat (201 frames) written for three subjects; 50 manifest
rows use them with different subjects (file or columns), filters and time ranges, and 3 rows are
broken (a NaN in the motion, a missing motion file, an impossible subject).
"""

from __future__ import annotations

import csv
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import lbmsk
from lbmsk import Subject
from lbmsk.batch import read_manifest, run_batch, trials_from_glob
from lbmsk.batch.local import WORKER_DIED
from lbmsk.batch.markers import MARKER_NAME, marker_matches, read_marker
from lbmsk.batch.outputs import STAGING_NAME
from lbmsk.batch.summary import SUMMARY_COLUMNS
from lbmsk.batch.trial import TrialTask, run_trial
from lbmsk.cli.main import main
from lbmsk.errors import LbmskError, ManifestError, OutputPathError
from lbmsk.examples import write_squat_example
from lbmsk.io.storage_reader import read_storage

SO_FILES = {"id.sto", "activations.sto", "mtg_torques.sto", "passive_torques.sto", "reserves.sto",
            "excitations.sto", "residuals.sto", "constraint_torques.sto", "summary.json", MARKER_NAME}
BROKEN = {"t07": "bad file", "t23": "missing file", "t41": "impossible subject"}
N_TRIALS = 50
PACKAGE_PARENT = str(Path(lbmsk.__file__).resolve().parents[1])


def _subjects():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # the loads are the whole body's (upper_body=True), as measured ones are: the checks refuse others
        return [Subject("male", 24, 1.80, 78.0, dominant="right", upper_body=True),
                Subject("female", 22, 1.65, 60.0, upper_body=True),
                Subject("male", 25, 1.75, 72.0, dominant="left", workouts_per_week=3, upper_body=True)]


def _manifest_rows(subjects):
    rows = []
    for i in range(N_TRIALS):
        k = i % 3
        row = {"trial": f"t{i:02d}", "motion": f"s{k}/squat.mot", "loads": f"s{k}/squat_loads.xml",
               "subject": "", "sex": "", "age": "", "height": "", "mass": "", "upper_body": "", "lowpass": "", "t0": "", "t1": ""}
        if i % 2 == 0:
            row["subject"] = f"s{k}/subject.toml"
        else:
            s = subjects[k]
            row.update(sex=s.sex, age=f"{s.age:g}", height=f"{s.height:g}", mass=f"{s.mass:g}", upper_body="yes")
        row["lowpass"] = ["", "8", "10", "0"][i % 4]
        if i % 5 == 0:
            row["t0"], row["t1"] = "0.2", "1.8"
        rows.append(row)
    rows[7]["motion"] = "bad/squat.mot"
    rows[23]["motion"] = "missing/squat.mot"
    rows[41].update(subject="", sex="male", age="24", height="1.8", mass="400")
    return rows


def _write_csv(path: Path, rows) -> Path:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


@pytest.fixture(scope="module")
def trial_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("batch")
    subjects = _subjects()
    for k, subject in enumerate(subjects):
        write_squat_example(root / f"s{k}", subject)
    bad = root / "bad"
    bad.mkdir()
    lines = (root / "s0" / "squat.mot").read_text().splitlines(keepends=True)
    cells = lines[-20].split("\t")
    cells[3] = "nan"
    lines[-20] = "\t".join(cells)
    (bad / "squat.mot").write_text("".join(lines))
    manifest = _write_csv(root / "manifest.csv", _manifest_rows(subjects))
    return root, manifest


@pytest.fixture(scope="module")
def reference(trial_set):
    """The uninterrupted run with 2 local workers (the CLI, in process)."""
    root, manifest = trial_set
    out = root / "out_reference"
    code = main(["batch", str(manifest), "-o", str(out), "--steps", "id,so", "--workers", "2"])
    return out, code


def _summary(out: Path) -> dict[str, dict[str, str]]:
    with open(out / "summary.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == list(SUMMARY_COLUMNS)
    return {row["trial"]: row for row in rows}


def _trial_dirs(out: Path) -> list[Path]:
    return sorted(p for p in out.iterdir() if p.is_dir() and not p.name.startswith("."))


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _assert_same_outputs(out: Path, reference_out: Path) -> None:
    dirs = _trial_dirs(out)
    assert [d.name for d in dirs] == [d.name for d in _trial_dirs(reference_out)]
    for folder in dirs:
        assert _files(folder) == _files(reference_out / folder.name), folder.name


def _assert_no_partial_files(out: Path) -> None:
    assert not (out / STAGING_NAME).exists()
    assert not [p for p in out.rglob("*.tmp")]
    for folder in _trial_dirs(out):  # every trial folder is complete: marker present, outputs match it
        marker = read_marker(folder)
        assert marker is not None and marker_matches(folder, marker["fingerprint"], list(marker["outputs"])), folder
        assert {p.name for p in folder.iterdir()} == set(marker["outputs"]) | {MARKER_NAME}


def test_fifty_trials_three_broken(trial_set, reference, capsys, monkeypatch):
    root, _ = trial_set
    out, code = reference
    assert code == 1  # some trials failed
    summary = _summary(out)
    assert list(summary) == [f"t{i:02d}" for i in range(N_TRIALS)]  # manifest order
    failed = {name for name, row in summary.items() if row["status"] == "failed"}
    assert failed == set(BROKEN)
    assert sum(row["status"] == "ok" for row in summary.values()) == 47
    assert [d.name for d in _trial_dirs(out)] == sorted(set(summary) - failed)  # 47 outputs, none for the broken
    for folder in _trial_dirs(out):
        assert {p.name for p in folder.iterdir()} == SO_FILES
        row = summary[folder.name]
        # The summary's numbers are the trial's own outputs, recomputed from its files.
        forces = read_storage(folder / "id.sto")
        pelvis = np.abs(forces.data[:, :6])
        assert int(row["frames"]) == forces.time.size == (161 if int(folder.name[1:]) % 5 == 0 else 201)
        assert float(row["max_pelvis_residual_N"]) == pytest.approx(pelvis[:, :3].max(), rel=1e-5)
        assert float(row["max_pelvis_residual_Nm"]) == pytest.approx(pelvis[:, 3:].max(), rel=1e-5)
        reserves = np.abs(read_storage(folder / "reserves.sto").data)
        assert float(row["max_reserve_Nm"]) == pytest.approx(reserves.max(), rel=1e-5, abs=1e-9)
        assert row["error"] == ""
        # and against Newton (an independent reference): the vertical residual is m (a_com,y + g) - F_y
        error, weight = _vertical_newton_error(root / f"s{int(folder.name[1:]) % 3}", folder / "id.sto")
        assert error < 0.01 * weight, (folder.name, error, weight)
    _assert_no_partial_files(out)
    assert "nan" in summary["t07"]["error"].lower() and "bad/squat.mot, line" in summary["t07"]["error"]
    assert summary["t23"]["error"] == "missing/squat.mot: file not found"
    assert "manifest.csv, line 43" in summary["t41"]["error"] and "'mass'" in summary["t41"]["error"]
    # The same one-line message as the single command, run from the manifest's folder.
    monkeypatch.chdir(root)
    capsys.readouterr()
    for trial, motion in (("t07", "bad/squat.mot"), ("t23", "missing/squat.mot")):
        assert main(["id", motion, "--loads", "s1/squat_loads.xml", "--subject", "s1/subject.toml", "-o", "x.sto"]) == 2
        assert capsys.readouterr().err.strip() == f"lbmsk: error: {summary[trial]['error']}"


def test_outputs_equal_the_single_commands(trial_set, reference, monkeypatch, tmp_path):
    root, _ = trial_set
    out, _ = reference
    monkeypatch.chdir(root)  # relative paths, as the manifest names them
    # t04: subject file, lowpass 6 (default); t09: subject columns, lowpass 8.
    assert main(["id", "s1/squat.mot", "--loads", "s1/squat_loads.xml", "--subject", "s1/subject.toml",
                 "-o", str(tmp_path / "t04.sto")]) == 0
    assert (tmp_path / "t04.sto").read_bytes() == (out / "t04" / "id.sto").read_bytes()
    s0 = ["--sex", "male", "--age", "24", "--height", "1.8", "--mass", "78", "--upper-body"]  # t09's columns
    assert main(["so", "s0/squat.mot", "--loads", "s0/squat_loads.xml", *s0, "--lowpass", "8",
                 "-o", str(tmp_path / "t09")]) == 0
    for name in SO_FILES - {"summary.json", MARKER_NAME, "id.sto"}:
        assert (tmp_path / "t09" / name).read_bytes() == (out / "t09" / name).read_bytes(), name
    # Against an independent reference, Newton on the whole model: the vertical pelvis residual of
    # each trial's ID is m (a_com,y + g) - F_y (F_y: both feet's vertical ground reactions from the
    # force file; a_com from the motion file's coordinates through Pinocchio, differenced here).
    for trial, folder in (("t04", "s1"), ("t09", "s0")):
        error, weight = _vertical_newton_error(root / folder, out / trial / "id.sto")
        assert error < 0.01 * weight, (trial, error, weight)


def _vertical_newton_error(folder: Path, id_file: Path) -> tuple[float, float]:
    """max |pelvis_ty_force - (m (a_com,y + g) - F_y)| (N) of an ID output of the squat in ``folder``,
    and the model's weight m g. The squat's m a_com,y reaches ~10 % of the weight, F_y ~110 %."""
    import pinocchio as pin

    from lbmsk.io.motion import read_motion
    from lbmsk.model.multibody import build_model

    model = build_model(Subject.from_toml(folder / "subject.toml"))
    motion = read_motion(folder / "squat.mot", model)
    t, q = motion.time, motion.q
    v = np.gradient(q, t, axis=0)
    a = np.gradient(v, t, axis=0)
    pm, pd = model.pin_model, model.pin_data
    mass, g = pin.computeTotalMass(pm), 9.80665
    np.testing.assert_allclose(pm.gravity.linear, [0.0, -g, 0.0])  # ground Y up
    a_com = np.empty(t.size)
    for k in range(t.size):
        pin.centerOfMass(pm, pd, q[k], v[k], a[k])
        a_com[k] = pd.acom[0][1]
    grf = read_storage(folder / "squat_grf.mot")
    fy = sum(grf.data[:, grf.column_names.index(f"{prefix}ground_force_vy")] for prefix in ("", "1_"))
    fy = np.interp(t, grf.time, fy)
    result = read_storage(id_file)
    frames = np.flatnonzero((t >= result.time[0] - 1e-9) & (t <= result.time[-1] + 1e-9))  # a trial's time range
    np.testing.assert_allclose(result.time, t[frames], atol=1e-9)
    a_com, fy = a_com[frames], fy[frames]
    residual = result.data[:, result.column_names.index("pelvis_ty_force")]
    assert fy.min() > 0.5 * mass * g  # the ground pushes up throughout the squat
    return float(np.abs(residual - (mass * (a_com + g) - fy)).max()), mass * g


def _launch(args, **kwargs) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": PACKAGE_PARENT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    # Ctrl-C as on a terminal: a job started in the background by a shell without job control (e.g.
    # `(pytest &)`) inherits SIGINT ignored, and Python then never raises KeyboardInterrupt.
    return subprocess.Popen([sys.executable, "-m", "lbmsk", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kwargs)


def _wait_for_markers(out: Path, count: int, process: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while len(list(out.glob(f"*/{MARKER_NAME}"))) < count:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the batch made no progress"
        time.sleep(0.01)


def _group_alive(pgid: int) -> list[int]:
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(stat.parent.name))
    return alive


@pytest.mark.skipif(sys.platform == "win32", reason="process groups")
def test_kill_then_resume_finishes_without_redoing_work(trial_set, reference, tmp_path):
    _, manifest = trial_set
    reference_out, _ = reference
    out = tmp_path / "out"
    args = ["batch", str(manifest), "-o", str(out), "--steps", "id,so", "--workers", "2"]
    process = _launch(args)
    _wait_for_markers(out, 5, process)
    os.killpg(process.pid, signal.SIGKILL)  # the CLI and its workers, as a reboot or the OOM killer would
    process.communicate()
    done = {d.name: {p.name: p.stat().st_mtime_ns for p in d.iterdir()} for d in _trial_dirs(out)}
    assert 5 <= len(done) < 47, "the batch finished before it was killed: make the trials longer"
    for folder in _trial_dirs(out):  # what was there when it died is complete (staging aside)
        marker = read_marker(folder)
        assert marker is not None and marker_matches(folder, marker["fingerprint"], list(marker["outputs"]))

    resumed = _launch([*args, "--resume"])
    stdout, stderr = resumed.communicate(timeout=120)
    assert resumed.returncode == 1, stderr  # the 3 broken trials still fail
    summary = _summary(out)
    assert {n for n, row in summary.items() if row["status"] == "ok"} == set(summary) - set(BROKEN)
    assert {n for n, row in summary.items() if row["reused"] == "yes"} == set(done)
    for name, mtimes in done.items():  # not recomputed
        assert {p.name: p.stat().st_mtime_ns for p in (out / name).iterdir()} == mtimes, name
    _assert_no_partial_files(out)
    _assert_same_outputs(out, reference_out)
    assert f"{len(done)} more were already complete" in stdout


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to see the workers")
def test_ctrl_c_stops_cleanly(trial_set, tmp_path):
    _, manifest = trial_set
    out = tmp_path / "out"
    process = _launch(["batch", str(manifest), "-o", str(out), "--steps", "id,so", "--workers", "2"])
    _wait_for_markers(out, 3, process)
    os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C on the terminal sends
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    lines = [line for line in stderr.splitlines() if line.startswith("lbmsk:")]
    assert len(lines) == 1 and lines[0].startswith("lbmsk: interrupted:") and "--resume" in lines[0], stderr
    assert "Traceback" not in stderr
    deadline = time.monotonic() + 10.0  # the workers are gone too (the fork server follows its parent)
    while _group_alive(process.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _group_alive(process.pid) == []
    _assert_no_partial_files(out)
    summary = _summary(out)
    assert any(row["status"] == "not_run" for row in summary.values())
    # A trial may finish in the instant the batch stops: complete on disk, "not_run" in the summary
    # (--resume finds it complete); never the other way round.
    ok = {name for name, row in summary.items() if row["status"] == "ok"}
    assert ok <= {d.name for d in _trial_dirs(out)}


def test_dask_local_cluster_gives_identical_outputs(trial_set, reference, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    import logging

    _, manifest = trial_set
    reference_out, _ = reference
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster:
        code = main(["batch", str(manifest), "-o", str(out), "--steps", "id,so", "--scheduler", cluster.scheduler_address])
    assert code == 1
    summary = _summary(out)
    assert {n for n, row in summary.items() if row["status"] == "failed"} == set(BROKEN)
    assert summary["t23"]["error"] == _summary(reference_out)["t23"]["error"]
    _assert_no_partial_files(out)
    _assert_same_outputs(out, reference_out)


def test_missing_dask_is_a_clear_error(trial_set, tmp_path, monkeypatch, capsys):
    _, manifest = trial_set
    monkeypatch.setitem(sys.modules, "dask", None)  # import dask -> ImportError
    out = tmp_path / "out"
    assert main(["batch", str(manifest), "-o", str(out), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "lbmsk[cluster]" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_in_process_run_resume_and_invalidation(trial_set, reference, tmp_path):
    root, _ = trial_set
    reference_out, _ = reference
    rows = [r for r in _manifest_rows(_subjects()) if r["trial"] in ("t00", "t01", "t02", "t03", "t04", "t05")]
    small = _write_csv(root / "small.csv", rows)
    out = tmp_path / "out"
    first = run_batch(read_manifest(small), out, steps=("id", "so"), workers=0)  # in this process
    assert first.all_ok and first.n_reused == 0
    for name in ("t00", "t03"):  # any number of workers: the same bytes
        assert _files(out / name) == _files(reference_out / name)
    rows[1]["lowpass"] = "7"  # t01's options change
    _write_csv(small, rows)
    with open(out / "t02" / "reserves.sto", "a") as handle:  # t02's outputs are damaged
        handle.write("0\n")
    (out / "t03" / MARKER_NAME).unlink()  # t03's folder is no longer recognisably lbmsk's: batch must not touch it
    before = _files(out / "t03")
    with pytest.raises(OutputPathError, match=r"t03: is a folder without lbmsk's completion marker"):
        run_batch(read_manifest(small), out, steps=("id", "so"), workers=0, resume=True)
    assert _files(out / "t03") == before
    shutil.rmtree(out / "t03")  # t03 never finished
    second = run_batch(read_manifest(small), out, steps=("id", "so"), workers=0, resume=True)
    reused = {r.trial for r in second.results if r.reused}
    assert second.all_ok and reused == {"t00", "t04", "t05"}
    assert _files(out / "t02") == _files(reference_out / "t02")
    # other steps or format are other outputs: nothing reused
    third = run_batch(read_manifest(small), out, steps=("id",), workers=0, resume=True)
    assert third.n_reused == 0 and {p.name for p in (out / "t00").iterdir()} == {"id.sto", MARKER_NAME}
    fourth = run_batch(read_manifest(small)[:1], out, steps=("id", "so"), fmt="csv", workers=0, resume=True)
    assert fourth.n_reused == 0 and fourth.all_ok, [r.error for r in fourth.results]
    tables = {n.replace(".sto", ".csv") for n in SO_FILES if n.endswith(".sto")}
    sidecars = {n.replace(".csv", ".json") for n in tables}  # each CSV's JSON sidecar (lbmsk.io.tables)
    assert {p.name for p in (out / "t00").iterdir()} == (SO_FILES - {n for n in SO_FILES if n.endswith(".sto")}) | tables | sidecars


def crashing_trial(task: TrialTask):
    """A trial function that kills its worker process on the trial named 'crash' (picklable: top level)."""
    if task.trial.name == "crash":
        os._exit(13)
    return run_trial(task)


def test_a_trial_that_kills_its_worker_fails_alone(trial_set, tmp_path):
    root, _ = trial_set
    rows = [dict(r) for r in _manifest_rows(_subjects())[:5]]
    rows[2]["trial"] = "crash"
    trials = read_manifest(_write_csv(root / "crash.csv", rows))
    summary = run_batch(trials, tmp_path / "out", workers=2, trial_function=crashing_trial)
    status = {r.trial: (r.status, r.error) for r in summary.results}
    assert status["crash"] == ("failed", WORKER_DIED)
    assert all(s == "ok" for name, (s, _) in status.items() if name != "crash"), status
    _assert_no_partial_files(tmp_path / "out")


# --------------------------------------------------------------------------------- manifests


def _manifest(tmp_path, text, name="m.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, needles", [
    ("motion,speed\na.mot,1\n", ["m.csv, line 1, column 'speed'", "unknown column"]),
    ("trial,subject\nx,s.toml\n", ["m.csv, line 1", "no 'motion' column"]),
    ("trial,motion\nx,a.mot\ny,\n", ["m.csv, line 3, column 'motion'", "empty"]),
    ("trial,motion\nx,a.mot\nX,b.mot\n", ["m.csv, line 3", "'X'", "m.csv, line 2"]),
    ("trial,motion\nx y,a.mot\n", ["m.csv, line 2, column 'trial'", "'x y'"]),
    ("motion,motion\na.mot,b.mot\n", ["duplicate column"]),
    ("# only a comment\n", ["no header row"]),
    ("time,hip_flexion_r\n0,1\n", ["looks like a motion file"]),
])
def test_structural_manifest_errors(tmp_path, text, needles):
    with pytest.raises(ManifestError) as info:
        read_manifest(_manifest(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message and all(n in message for n in needles), message


def test_bad_values_fail_their_trial_only(tmp_path):
    text = ("# a comment line\ntrial,motion,loads,grf,subject,lowpass,t0,profile,filter_loads,source_hip_offset\n"
            "a,a.mot,,,s.toml,abc,,,,\n"
            "b,b.mot,l.xml,g.mot,s.toml,,,,,\n"
            "c,c.mot,,,s.toml,,x,,,\n"
            "d,d.mot,,,s.toml,,,simm,,\n"
            "e,e.mot,,,s.toml,,,,maybe,\n"
            "f,f.mot,,,,,,,,\n"
            "g,sub/g.mot,l.xml,,s.toml,0,0.5,opensim,no,-0.07 -0.066 0.0835\n"
            "h,h.mot,,,s.toml,,,,,1 2\n")
    trials = {t.name: t for t in read_manifest(_manifest(tmp_path, text))}
    assert trials["a"].error == f"{tmp_path / 'm.csv'}, line 3, column 'lowpass': expected a number, got 'abc'"
    assert "m.csv, line 4" in trials["b"].error and "not both" in trials["b"].error
    assert "line 5, column 't0'" in trials["c"].error
    assert "line 6, column 'profile'" in trials["d"].error and "opensim" in trials["d"].error
    assert "line 7, column 'filter_loads'" in trials["e"].error
    assert "line 8" in trials["f"].error and "no subject" in trials["f"].error
    g = trials["g"]
    assert g.error is None and g.motion == tmp_path / "sub" / "g.mot" and g.loads == tmp_path / "l.xml"
    assert g.lowpass == 0.0 and g.time_range == (0.5, None) and g.profile == "opensim" and g.filter_loads is False
    assert g.subject_file == tmp_path / "s.toml" and g.base_dir == tmp_path and g.source_hip_offset == (-0.07, -0.066, 0.0835)
    assert "line 10, column 'source_hip_offset'" in trials["h"].error and "three numbers" in trials["h"].error


def test_semicolon_csv_and_command_line_defaults(tmp_path, monkeypatch):
    path = _manifest(tmp_path / "", "motion;age;lowpass\nw1.mot;30;\nw2.mot;;4\n")
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    defaults = {"subject": "subj.toml", "age": 40, "lowpass": 10.0}
    w1, w2 = read_manifest(path, defaults)
    assert w1.motion == tmp_path / "w1.mot"  # the manifest's folder
    assert w1.subject_file == elsewhere / "subj.toml"  # the command line's folder
    assert dict(w1.subject_fields) == {"age": "30"} and dict(w2.subject_fields) == {"age": 40}
    assert (w1.lowpass, w2.lowpass) == (10.0, 4.0)
    assert w1.subject_source == f"{path}, line 2" and w2.subject_source == "command line"
    (w1,) = read_manifest(_manifest(tmp_path, "motion,grf\nw1.mot,g.mot\nw2.mot,\n"), {**defaults, "grf_map": "foot_r=a,b,c"})[:1]
    assert w1.grf == tmp_path / "g.mot" and w1.grf_map == "foot_r=a,b,c"
    w2 = read_manifest(tmp_path / "m.csv", {**defaults, "grf_map": "foot_r=a,b,c"})[1]
    assert w2.error is None and w2.grf_map is None  # a default map applies where there is a force file


def test_toml_manifest(tmp_path):
    text = """
[defaults]
subject = {sex = "female", age = 22, height = 1.65, mass = 60}
lowpass = 8

[[trial]]
name = "walk1"
motion = "walk1.mot"
loads = "walk1_loads.xml"

[[trial]]
motion = "walk2.mot"
subject = "other.toml"
lowpass = 0
t0 = 0.1
t1 = 0.9
"""
    walk1, walk2 = read_manifest(_manifest(tmp_path, text, "m.toml"))
    assert walk1.name == "walk1" and walk1.lowpass == 8.0 and dict(walk1.subject_fields)["sex"] == "female"
    assert walk2.name == "walk2" and walk2.subject_file == tmp_path / "other.toml" and walk2.lowpass == 0.0
    assert walk2.time_range == (0.1, 0.9)
    with pytest.raises(ManifestError, match=r"m.toml, trial 1, key 'speed'"):
        read_manifest(_manifest(tmp_path, '[[trial]]\nmotion = "a.mot"\nspeed = 3\n', "m.toml"))
    with pytest.raises(ManifestError, match="not valid TOML"):
        read_manifest(_manifest(tmp_path, "[[trial]\n", "m.toml"))


def test_glob_shortcut(trial_set, tmp_path, monkeypatch):
    root, _ = trial_set
    for k in range(2):
        shutil.copytree(root / f"s{k}", tmp_path / "trials" / f"s{k}")
    monkeypatch.chdir(tmp_path)
    trials = trials_from_glob(["trials/*/squat.mot"], {"subject": "trials/s0/subject.toml"},
                              loads_pattern="{stem}_loads.xml")
    assert [t.name for t in trials] == ["s0_squat", "s1_squat"]
    assert trials[1].loads == tmp_path / "trials" / "s1" / "squat_loads.xml"
    assert trials[0].base_dir == tmp_path / "trials"
    code = main(["batch", "trials/*/squat.mot", "--loads-pattern", "{stem}_loads.xml", "--subject",
                 "trials/s0/subject.toml", "-o", "out", "--workers", "0"])
    assert code == 0
    header = (tmp_path / "out" / "s1_squat" / "id.sto").read_text().split("endheader")[0]
    assert "motion_file=s1/squat.mot" in header and "loads_file=s1/squat_loads.xml" in header
    with pytest.raises(ManifestError, match="no motion files match"):
        trials_from_glob(["nothing/*.mot"], {})


def test_cli_bad_input_exit_2(tmp_path, capsys):
    manifest = _manifest(tmp_path, "motion,colour\na.mot,red\n")
    assert main(["batch", str(manifest), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lbmsk: error:") and "'colour'" in err[0]
    assert not (tmp_path / "out").exists()
    assert main(["batch", str(manifest), "-o", str(tmp_path / "out"), "--steps", "so"]) == 2
    assert "--steps" in capsys.readouterr().err
    with pytest.raises(LbmskError, match="steps"):
        run_batch([], tmp_path / "out", steps=("so",))
