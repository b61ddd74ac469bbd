"""`lbmsk batch` on folders named the way OpenSim names its files (issue 27): `subject01_walk1_ik.mot`
beside `subject01_walk1_grf.mot` and `subject01_walk1_grf.xml`. `{trial}` in --grf-pattern /
--loads-pattern is what the glob's one `*` matched; force files a glob matches are skipped (a
summary row and a stdout note), never run as motions."""

from __future__ import annotations

import csv
import shutil

import pytest
from conftest import REPO, shared_data

from lbmsk.batch.manifest import trial_token, trials_from_glob
from lbmsk.cli.main import main
from lbmsk.errors import ManifestError, MotionFileError
from lbmsk.io.external_loads import ground_reaction_columns
from lbmsk.io.storage_reader import read_storage, read_storage_labels

EXAMPLES = REPO / "data" / "examples"
SUBJECT = str(EXAMPLES / "subject.toml")


def _rows(path) -> dict[str, dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        return {row["trial"]: row for row in csv.DictReader(handle)}


@pytest.fixture
def squats(tmp_path, monkeypatch):
    """trials/s01_squat{1,2}_ik.mot and _grf.mot (the example squat), OpenSim's naming; cwd = tmp_path."""
    folder = tmp_path / "trials"
    folder.mkdir()
    for k in (1, 2):
        shutil.copy(EXAMPLES / "squat.mot", folder / f"s01_squat{k}_ik.mot")
        shutil.copy(EXAMPLES / "squat_grf.mot", folder / f"s01_squat{k}_grf.mot")
    monkeypatch.chdir(tmp_path)
    return folder


def test_trial_token_is_what_the_one_star_matched():
    assert trial_token("trials/*_ik.mot", "trials/subject01_walk1_ik.mot") == "subject01_walk1"
    assert trial_token("*.mot", "walk.mot") == "walk"
    assert trial_token("data/*/ik.mot", "data/s07/ik.mot") == "s07"  # a folder's name
    for several in ("trials/*_*_ik.mot", "trials/*_walk?_ik.mot", "trials/[ab]*_ik.mot", "trials/**/*_ik.mot"):
        assert trial_token(several, "trials/a_walk1_ik.mot") is None
    assert trial_token("trials/walk_ik.mot", "trials/walk_ik.mot") is None  # no wildcard


def test_force_file_columns_are_recognised_from_the_header():
    grf = read_storage_labels(EXAMPLES / "squat_grf.mot")
    motion = read_storage_labels(EXAMPLES / "squat.mot")
    assert grf == read_storage(EXAMPLES / "squat_grf.mot").column_names  # the header alone gives the reader's names
    assert ground_reaction_columns(grf)[:3] == ("ground_force_vx", "ground_force_vy", "ground_force_vz")
    assert ground_reaction_columns(motion) == ()
    # a motion that also carries force columns is still a motion
    assert ground_reaction_columns([*motion, "ground_force_vx", "ground_force_vy", "ground_force_vz"]) == ()


def test_a_force_file_read_as_a_motion_is_refused_naming_it(tmp_path, capsys):
    code = main(["id", str(EXAMPLES / "squat_grf.mot"), "--grf", str(EXAMPLES / "squat_grf.mot"), "--subject", SUBJECT,
                 "-o", str(tmp_path / "id.sto")])
    err = capsys.readouterr().err
    assert code == 2 and "squat_grf.mot: its columns are ground reactions (ground_force_vx" in err
    assert "--missing zero" not in err  # the old hint would have run a still motion against the forces
    assert err.count("\n") == 1


def test_star_mot_skips_the_force_files_and_trial_pairs_them(squats, capsys):
    common = ["--subject", SUBJECT, "--workers", "0"]
    # the old behaviour: every _grf.mot a failed trial, exit 1
    assert main(["batch", "trials/*.mot", "--grf-pattern", "trials/{trial}_grf.mot", *common, "-o", "all"]) == 1
    out = capsys.readouterr().out
    rows = _rows(squats.parent / "all" / "summary.csv")
    assert [rows[f"s01_squat{k}_grf"]["status"] for k in (1, 2)] == ["skipped", "skipped"]
    assert "ground reactions" in rows["s01_squat1_grf"]["error"]
    assert "skipped 2 file(s) whose columns are ground reactions" in out and "s01_squat1_grf" in out
    assert not (squats.parent / "all" / "s01_squat1_grf").exists()
    # with '*.mot', {trial} of s01_squat1_ik.mot is s01_squat1_ik: no such force file, the trial fails alone
    assert rows["s01_squat1_ik"]["status"] == "failed" and "s01_squat1_ik_grf.mot" in rows["s01_squat1_ik"]["error"]

    assert main(["batch", "trials/*_ik.mot", "--grf-pattern", "trials/{trial}_grf.mot", *common, "-o", "ik"]) == 0
    rows = _rows(squats.parent / "ik" / "summary.csv")
    assert {name: row["status"] for name, row in rows.items()} == {"s01_squat1_ik": "ok", "s01_squat2_ik": "ok"}
    header = (squats.parent / "ik" / "s01_squat2_ik" / "id.sto").read_text().split("endheader")[0]
    assert "grf_file=s01_squat2_grf.mot" in header
    # a bare file name is beside the motion, as {stem} always was
    trials = trials_from_glob(["trials/*_ik.mot"], {"subject": SUBJECT}, grf_pattern="{trial}_grf.mot")
    assert [t.grf for t in trials] == [squats / "s01_squat1_grf.mot", squats / "s01_squat2_grf.mot"]


def test_trial_needs_a_glob_with_one_star(squats, capsys):
    common = ["--subject", SUBJECT, "--workers", "0"]
    assert main(["batch", "trials/*_squat?_ik.mot", "--grf-pattern", "{trial}_grf.mot", *common, "-o", "x"]) == 2
    err = capsys.readouterr().err
    assert "--grf-pattern '{trial}_grf.mot'" in err and "more than one wildcard" in err
    # what the shell gives for an unquoted glob: file names, no '*'
    assert main(["batch", "trials/s01_squat1_ik.mot", "--grf-pattern", "{trial}_grf.mot", *common, "-o", "x"]) == 2
    assert "is not a glob (quote it" in capsys.readouterr().err
    assert main(["batch", "trials/*_ik.mot", "--grf-pattern", "{name}_grf.mot", *common, "-o", "x"]) == 2
    assert "only {stem} and {trial}" in capsys.readouterr().err
    with pytest.raises(ManifestError, match="only force files"):
        trials_from_glob(["trials/*_grf.mot"], {"subject": SUBJECT})
    assert not (squats.parent / "x").exists()
    # a manifest naming a force file as the motion: that trial fails with the reason, alone
    with pytest.raises(MotionFileError, match="ground reactions"):
        from lbmsk.io.motion import read_motion
        from lbmsk.model.multibody import build_model
        from lbmsk.model.subject import Subject

        read_motion(squats / "s01_squat1_grf.mot", build_model(Subject.from_toml(SUBJECT)))


def test_opensim_example_folder(tmp_path, monkeypatch, capsys):
    """The shared Gait2354 walk, laid out as OpenSim's example folder: _ik.mot, _grf.mot, _grf.xml,
    the static trial and the model."""
    shared = shared_data("opensim_gait2354_walk1")
    folder = tmp_path / "subject01"
    folder.mkdir()
    for name in ("subject01_walk1_ik.mot", "subject01_walk1_grf.mot", "subject01_walk1_grf.xml",
                 "subject01_static.trc", "subject01_simbody.osim"):
        shutil.copy(shared / name, folder / name)
    monkeypatch.chdir(tmp_path)
    common = ["--profile", "opensim", "--source-model", "subject01/subject01_simbody.osim", "--sex", "male",
              "--age", "25", "--height", "1.75", "--mass", "72.6", "--workers", "0"]
    assert main(["batch", "subject01/*.mot", "--loads-pattern", "subject01/{trial}_grf.xml", *common, "-o", "all"]) == 1
    rows = _rows(tmp_path / "all" / "summary.csv")
    assert rows["subject01_walk1_grf"]["status"] == "skipped"
    assert "skipped 1 file(s)" in capsys.readouterr().out
    assert main(["batch", "subject01/*_ik.mot", "--loads-pattern", "subject01/{trial}_grf.xml", *common, "-o", "ik"]) == 0
    assert _rows(tmp_path / "ik" / "summary.csv")["subject01_walk1_ik"]["frames"] == "73"
    assert main(["batch", "subject01/*_ik.mot", "--grf-pattern", "{trial}_grf.mot", *common, "-o", "grf"]) == 0
    ik = read_storage(tmp_path / "ik" / "subject01_walk1_ik" / "id.sto")
    grf = read_storage(tmp_path / "grf" / "subject01_walk1_ik" / "id.sto")
    assert ik.column_names == grf.column_names
    assert abs(ik.data - grf.data).max() < 1e-6  # the XML's loads and the force file's default map are the same loads
