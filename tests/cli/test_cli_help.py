"""A CLI that teaches itself: every --help ends with runnable examples that the real parser
accepts, no reST reaches the terminal, one spelling per option (old spellings hidden, warning
once), and the strength-regression warning only where the regression is used."""

from __future__ import annotations

import warnings

import pytest
from _help_examples import examples, help_text, parsers

from lbmsk import _deprecation
from lbmsk.cli.main import build_parser, main
from lbmsk.errors import DeprecatedNameWarning, SubjectRangeWarning

COMMANDS = ("urdf", "info", "id", "so", "strength", "simulate", "dynamometer", "batch", "export-equations", "view")
# Outside the paper's male reference subjects (19-26 yr, 1.78-1.85 m, 71-85 kg): the regression extrapolates.
OLD_TALL = ["--sex", "male", "--age", "70", "--height", "1.95", "--mass", "110"]


def _help(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--help"])
    assert exit_info.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("name", [name for name, _ in parsers()])
def test_every_help_ends_with_examples_the_parser_accepts(name):
    """Examples as a terminal 80 columns wide shows them (long ones continued with a backslash) parse with
    the real parser (running them is tests/cli/test_help_examples.py)."""
    parser = dict(parsers())[name]
    found = examples(help_text(parser, 80))
    assert 1 <= len(found) <= 8 and found == examples(help_text(parser, 1000))
    for example in found:
        build_parser().parse_args(list(example.argv))  # exits 2 on an option the command does not have


def test_simulate_help_is_plain_text(capsys):
    text = _help(capsys, "simulate")
    for markup in ("``", ":func:", ":class:", ":mod:", "====="):
        assert markup not in text
    assert "mtg_torques.sto" in text and "exit code 4" in text


@pytest.mark.parametrize("old, new, value, field", [
    ("--workouts", "--workouts-per-week", "3", "workouts_per_week"),
    ("--skin-temp", "--skin-temperature", "31", "skin_temperature"),
])
def test_old_subject_flags_are_hidden_aliases_that_warn_once(capsys, old, new, value, field):
    text = _help(capsys, "info")
    assert new in text and f"{old} " not in text
    parser = build_parser()
    _deprecation._warned.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        args_old = parser.parse_args(["info", *OLD_TALL, old, value])
        parser.parse_args(["info", *OLD_TALL, old, value])
        args_new = parser.parse_args(["info", *OLD_TALL, new, value])
    renamed = [w for w in caught if issubclass(w.category, DeprecatedNameWarning)]
    assert len(renamed) == 1 and old in str(renamed[0].message) and new in str(renamed[0].message)
    assert getattr(args_old, field) == getattr(args_new, field) == float(value)


def test_simulate_units_replaces_degrees():
    parser = build_parser()
    base = ["simulate", "--level", "torque", "--inputs", "x.sto", "--t-end", "1", "-o", "y.sto"]
    _deprecation._warned.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert parser.parse_args([*base, "--degrees"]).units == "deg"
    assert any("--units deg" in str(w.message) for w in caught)
    assert parser.parse_args([*base, "--units", "deg"]).units == "deg"
    assert parser.parse_args(base).units is None
    assert parser.parse_args([*base, "--grf", "g.mot", "--grf-map", "foot_r=a,b,c"]).grf.name == "g.mot"


def _range_warnings(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if "extrapolates" in line]


@pytest.mark.parametrize("command, extra", [("info", [])])
def test_commands_without_strength_do_not_warn_that_it_extrapolates(tmp_path, capsys, command, extra):
    extra = [str(tmp_path / e) if e.endswith(".urdf") else e for e in extra]
    with warnings.catch_warnings():
        warnings.simplefilter("always", SubjectRangeWarning)
        assert main([command, *OLD_TALL, *extra]) == 0
    assert _range_warnings(capsys) == []


def test_id_does_not_warn_but_strength_does(tmp_path, capsys):
    from conftest import REPO

    examples = REPO / "data" / "examples"
    with warnings.catch_warnings():
        warnings.simplefilter("always", SubjectRangeWarning)
        # OLD_TALL's mass is not the squat's (issue 24's check refuses it): overruled, the warning is the point here
        assert main(["id", str(examples / "squat.mot"), "--loads", str(examples / "squat_loads.xml"), *OLD_TALL,
                     "--allow-grf-vs-weight", "-o", str(tmp_path / "id.sto")]) == 0
        assert _range_warnings(capsys) == []
        assert main(["strength", *OLD_TALL, "-o", str(tmp_path / "strength")]) == 0
    assert len(_range_warnings(capsys)) == 3  # age, height and mass: the warning is not gone, only placed


class _Terminal:
    """A stderr stand-in that says it is a terminal (tqdm writes to it)."""

    def __init__(self) -> None:
        self.text = ""

    def isatty(self) -> bool:
        return True

    def write(self, text: str) -> int:
        self.text += text
        return len(text)

    def flush(self) -> None:
        pass


def test_progress_is_a_tqdm_bar_on_a_terminal_and_silent_otherwise(monkeypatch):
    import sys

    from lbmsk.cli._common import progress_printer
    from lbmsk.cli.batch import _Progress

    assert progress_printer("inverse dynamics") is None  # pytest's stderr is not a terminal
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    report = progress_printer("inverse dynamics")
    for done in (10, 100):
        report(done, 100)
    assert "lbmsk: inverse dynamics" in terminal.text and "/100" in terminal.text
    batch = _Progress(terminal)
    batch(1, 2, 1, 0)
    batch(2, 2, 1, 0)
    batch.close()
    assert "2/2" in terminal.text and "1 failed" in terminal.text


def test_units_that_contradict_the_header_name_the_file_and_line(tmp_path, capsys):
    from conftest import REPO

    motion = REPO / "data" / "examples" / "squat.mot"
    line = next(i for i, text in enumerate(motion.read_text().splitlines(), 1) if text.lower().startswith("indegrees="))
    out = tmp_path / "id.sto"
    assert main(["id", str(motion), "--loads", str(motion.with_name("squat_loads.xml")), "--subject",
                 str(motion.with_name("subject.toml")), "--units", "rad", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"squat.mot, line {line}:" in err[0] and "inDegrees=yes" in err[0] and "--units rad" in err[0]
    assert not out.exists()
