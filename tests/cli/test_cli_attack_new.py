"""Hostile input to the newer commands (ik, plot, track, nmpc): each is refused with one line on
stderr, exit 2, naming the option, before any work and with nothing written."""

from __future__ import annotations

import shutil

import pytest
from _cli_probe import refused
from conftest import REPO

from lbmsk.cli.main import main

EXAMPLES = REPO / "data" / "examples"
SUBJECT = ["--subject", str(EXAMPLES / "subject.toml")]




def test_ik_errors_file_must_differ_from_the_output(tmp_path, capsys):
    out = tmp_path / "ik.mot"
    for errors in (out, tmp_path / "." / "ik.mot"):
        refused(capsys, ["ik", tmp_path / "walk.trc", *SUBJECT, "--markers", tmp_path / "m.toml", "--errors", errors,
                          "-o", out], "-o", "--errors")
    refused(capsys, ["ik", tmp_path / "walk.trc", *SUBJECT, "--markers", tmp_path / "m.toml", "--errors",
                      tmp_path / "e.toml", "-o", out], "--errors")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["track", "nmpc"])
def test_output_folder_that_is_a_users_file_is_refused_before_the_work(tmp_path, capsys, command):
    mine = tmp_path / "mine.mot"
    mine.write_text("my data\n")
    extra = ["--loads", EXAMPLES / "squat_loads.xml", "--nodes", "3"] if command == "track" else \
        ["--horizon", "0.1", "--period", "0.05"]
    refused(capsys, [command, EXAMPLES / "squat.mot", *SUBJECT, *extra, "-o", mine], "-o", "not a folder")
    assert mine.read_text() == "my data\n" and sorted(p.name for p in tmp_path.iterdir()) == ["mine.mot"]


@pytest.mark.parametrize("extra, option", [
    (["--nodes", "100000"], "--nodes"),
    (["--horizon", "1e9"], "--horizon"),
    (["--seed", "-1"], "--seed"),
    (["--duration", "inf"], "--duration"),
    (["--duration", "nan"], "--duration"),
])
def test_nmpc_bad_numbers_name_the_option(tmp_path, capsys, extra, option):
    out = tmp_path / "out"
    refused(capsys, ["nmpc", EXAMPLES / "squat.mot", *SUBJECT, "--horizon", "0.1", "--period", "0.05", *extra,
                      "-o", out], option)
    assert not out.exists()


def test_plot_refuses_its_input_folder_and_non_finite_thresholds(tmp_path, capsys):
    trial = tmp_path / "trial"
    assert main(["id", str(EXAMPLES / "squat.mot"), "--loads", str(EXAMPLES / "squat_loads.xml"), *SUBJECT,
                 "-o", str(trial / "id.sto")]) == 0
    before = sorted(p.name for p in trial.iterdir())
    refused(capsys, ["plot", trial, "-o", trial], "input folder")
    assert sorted(p.name for p in trial.iterdir()) == before
    out = tmp_path / "plots"
    refused(capsys, ["plot", trial / "id.sto", "--threshold", "inf", "-o", out], "--threshold")
    refused(capsys, ["plot", trial / "id.sto", "--min-duration", "inf", "-o", out], "--min-duration")
    assert not out.exists()
    shutil.rmtree(trial)


def test_output_under_a_file_names_the_output_not_a_temporary_file(tmp_path):
    from lbmsk.errors import OutputPathError
    from lbmsk.io.atomic import atomic_write_text

    mine = tmp_path / "mine.toml"
    mine.write_text("mine\n")
    with pytest.raises(OutputPathError, match=r"mine\.toml/x\.toml: cannot write there"):
        atomic_write_text(mine / "x.toml", "x")
    assert mine.read_text() == "mine\n" and sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]


@pytest.mark.parametrize("window, option", [
    (["--start", "nan"], "--start"),
    (["--stop", "nan"], "--stop"),
    (["--start", "0.1", "--stop", "inf"], "--stop"),
    (["--time-range", "nan", "1"], "--time-range"),
    (["--time-range", "1", "0.5"], "--time-range"),
])
def test_track_window_that_is_not_a_time_names_the_option(tmp_path, capsys, window, option):
    out = tmp_path / "out"
    refused(capsys, ["track", EXAMPLES / "squat.mot", "--loads", EXAMPLES / "squat_loads.xml", *SUBJECT, "--nodes", "3",
                      *window, "-o", out], option)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["track", "nmpc"])
@pytest.mark.parametrize("text", ["", "# weights to come\n", "[weights]\n"])
def test_weights_file_without_weights_isrefused(tmp_path, capsys, command, text):
    weights = tmp_path / "weights.toml"
    weights.write_text(text)
    out = tmp_path / "out"
    extra = ["--loads", EXAMPLES / "squat_loads.xml", "--nodes", "3", "--max-iter", "1"] if command == "track" else \
        ["--horizon", "0.1", "--period", "0.05", "--duration", "0.05", "--max-iter", "1"]
    refused(capsys, [command, EXAMPLES / "squat.mot", *SUBJECT, *extra, "--weights", weights, "-o", out],
             "weights.toml", "holds no weights")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["weights.toml"]


def test_track_compile_without_a_c_compiler_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    out = tmp_path / "out"
    refused(capsys, ["track", EXAMPLES / "squat.mot", "--loads", EXAMPLES / "squat_loads.xml", *SUBJECT, "--nodes", "3",
                      "--compile", "-o", out], "--compile", "no C compiler")
    assert list(tmp_path.iterdir()) == []
