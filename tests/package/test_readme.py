"""Docs that run: every ```python block of the README executes as written in a temporary folder that
holds a copy of the repository's data/, each on its own (a block whose first line is "# continues the
block above" in the namespace of the one before), every ```toml manifest reads as a batch manifest,
every `lbmsk ...` line of a ```sh / ```bash / ```console block parses with the real command-line
parser, and runs (in README order, outputs in out/; those after a "# needs the shared OpenSim data"
line in a folder that also links that data, skipped saying so where it is absent).

"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import warnings

import pytest
from conftest import REPO, SHARED_DATA, SHARED_DATA_ENV

README = REPO / "README.md"
_BLOCK = re.compile(r"^```(\w+)[^\n]*\n(.*?)^```\s*$", re.S | re.M)
NEEDS_SHARED = "# needs the shared OpenSim data"  # a block's first line: it runs where that data is
CONTINUES = "# continues the block above"  # a python block's first line: it uses the names of the one before
SHARED_FOLDER = "opensim_gait2354_walk1"  # the README's OpenSim examples: OpenSim's Gait2354 walk


def _blocks(language: str | tuple[str, ...]) -> list[str]:
    languages = (language,) if isinstance(language, str) else language
    return [body for lang, body in _BLOCK.findall(README.read_text(encoding="utf-8")) if lang in languages]


def _commands(body: str, shared: bool | None = None) -> list[str]:
    """The `lbmsk ...` commands of a shell block (continuation lines joined, `$ ` prompts and
    `&&`-chained set-up commands dropped); with ``shared``, only those that need the shared OpenSim
    data (after a "# needs the shared OpenSim data" line of the block) or only those that do not."""
    text = body.replace("\\\n", " ")
    commands = []
    needs = False
    for line in text.splitlines():
        needs = needs or line.strip().startswith(NEEDS_SHARED)
        if shared is not None and needs != shared:
            continue
        for part in line.split("&&"):
            words = part.strip().removeprefix("$ ").strip()
            words = re.sub(r"^\S*/lbmsk\b", "lbmsk", words)  # .venv/bin/lbmsk
            if words.startswith("lbmsk "):
                commands.append(words)
    return commands


@pytest.fixture
def in_temp_folder(tmp_path, monkeypatch):
    shutil.copytree(REPO / "data", tmp_path / "data")  # a copy: nothing a block does can touch the repository
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run(body: str, number: int, namespace: dict) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        exec(compile(body, f"README.md python block {number}", "exec"), namespace)  # noqa: S102


def test_readme_python_blocks_run_as_written(in_temp_folder):
    """Each block alone, as a reader copies it, unless it says it continues the one before."""
    blocks = list(enumerate(_blocks("python"), 1))
    assert len(blocks) >= 3, "too few python blocks found: the pattern is broken"
    namespace: dict = {}
    for number, body in blocks:
        if not body.startswith(CONTINUES):
            namespace = {"__name__": "__readme__"}  # a fresh namespace: the block must stand alone
        if not body.startswith(NEEDS_SHARED):
            _run(body, number, namespace)


def test_readme_python_blocks_on_opensim_data_run(in_temp_folder):
    blocks = [(n, body) for n, body in enumerate(_blocks("python"), 1) if body.startswith(NEEDS_SHARED)]
    assert blocks, "the README shows no library use of the OpenSim mapping"
    folder = SHARED_DATA / "opensim_gait2354_walk1"
    if not folder.is_dir():
        pytest.skip(f"needs the shared OpenSim data: {folder} is absent (set {SHARED_DATA_ENV}=FOLDER)")
    for path in folder.iterdir():
        (in_temp_folder / path.name).symlink_to(path)
    for number, body in blocks:
        _run(body, number, {"__name__": "__readme__"})


def test_readme_toml_manifest_reads(in_temp_folder):
    from lbmsk.batch.manifest import read_manifest

    manifests = [body for body in _blocks("toml") if "[[trial]]" in body]
    assert manifests, "the README shows no TOML manifest"
    for body in manifests:
        path = in_temp_folder / "manifest.toml"
        path.write_text(body, encoding="utf-8")
        trials = read_manifest(path)
        assert trials and all(trial.error is None for trial in trials), [t.error for t in trials]
        assert all(trial.motion.is_file() for trial in trials)


def test_readme_subject_file_reads(in_temp_folder):
    from lbmsk.model.subject import Subject

    subjects = [body for body in _blocks("toml") if body.lstrip().startswith("[subject]")]
    assert subjects, "the README shows no subject file"
    for body in subjects:
        path = in_temp_folder / "subject.toml"
        path.write_text(body, encoding="utf-8")
        Subject.from_toml(path)


def test_readme_commands_parse(capsys):
    from lbmsk.cli.main import build_parser

    commands = [c for body in _blocks(("sh", "bash", "console", "shell")) for c in _commands(body)]
    assert len(commands) >= 4, "too few lbmsk commands found: the pattern is broken"
    for command in commands:
        try:
            build_parser().parse_args(shlex.split(command, comments=True)[1:])
        except SystemExit as exc:
            pytest.fail(f"README command does not parse (exit {exc.code}): {command}\n{capsys.readouterr().err}")


def test_readme_starts_with_the_setup_and_test_commands():
    text = README.read_text(encoding="utf-8")
    first, second = _blocks("sh")[:2]
    assert text.index(first) < text.index("## ")  # before any section
    assert "lbmsk id data/examples/squat.mot" in first and "pytest" in second
    for path in re.findall(r"data/examples/\S+", first):
        assert (REPO / path).is_file(), path
    assert os.path.isfile(REPO / "pyproject.toml") and "[test" in second


def _run_commands(commands: list[str], folder, capsys) -> None:
    from lbmsk.cli.main import main

    for command in commands:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            code = main(shlex.split(command, comments=True)[1:])
        err = capsys.readouterr().err
        assert code == 0, f"README command failed (exit {code}): {command}\n{err}"
    written = {p.name for p in folder.iterdir()} - {"data", "manifest.toml"}
    assert written <= {"out"} | {p.name for p in folder.iterdir() if p.is_symlink()}, f"README commands wrote {sorted(written)}"


def _write_manifests(folder) -> None:
    for body in _blocks("toml"):
        if "[[trial]]" in body:
            (folder / "manifest.toml").write_text(body, encoding="utf-8")


@pytest.mark.heavy  # the README's track and batch --solver dynamic: tens of seconds in all
def test_readme_commands_run(in_temp_folder, capsys):
    """Every command on the bundled files, in README order (plot uses what id and so wrote)."""
    commands = [c for body in _blocks(("sh", "bash", "console", "shell")) for c in _commands(body, shared=False)]
    assert len(commands) >= 10 and any(c.startswith("lbmsk batch manifest.toml") for c in commands), commands
    _write_manifests(in_temp_folder)
    _run_commands(commands, in_temp_folder, capsys)


def test_readme_commands_on_opensim_data_run(in_temp_folder, capsys):
    commands = [c for body in _blocks(("sh", "bash", "console", "shell")) for c in _commands(body, shared=True)]
    assert commands, "the README shows no command on the OpenSim data"
    folder = SHARED_DATA / SHARED_FOLDER
    if not folder.is_dir():
        pytest.skip(f"needs the shared OpenSim data: {folder} is absent (set {SHARED_DATA_ENV}=FOLDER)")
    for path in folder.iterdir():
        (in_temp_folder / path.name).symlink_to(path)
    _run_commands(commands, in_temp_folder, capsys)
