"""Every example of every ``lbmsk`` --help runs as written from the repository's folder (issue 27).

Each command's examples run in order (an earlier one may make a later one's input: so -> simulate,
calibrate -> ik) with main(), in a temporary folder that holds a copy of the repository's data/
(the bundled example files: lbmsk's own, data/examples/README.md) and nothing else, so that an
example that writes anywhere but its own out/ folder, or into data/, fails here rather than in a
user's checkout. Examples after a "# needs the shared OpenSim data (FOLDER, ...)" comment run in a
folder that also links that folder's files, and skip, saying which folder, where it is absent.
Commands are found by walking the parser: a new command's examples are covered without a list."""

from __future__ import annotations

import shutil

import pytest
from _help_examples import examples, help_text, parsers
from conftest import REPO, SHARED_DATA, SHARED_DATA_ENV

from lbmsk.cli.main import main

WIDE = 1000  # no wrapping: the examples as one line each (test_help_text checks the wrapped ones read the same)
HEAVY = {"lbmsk track", "lbmsk nmpc"}  # IPOPT / SQP solves: seconds each, even with the small settings they state
HELPS = {name: examples(help_text(parser, WIDE)) for name, parser in parsers()}


def _marks(name: str) -> list:
    return [pytest.mark.heavy] if name in HEAVY else []


def _snapshot(folder) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(folder.rglob("*")) if p.is_file()}


def _run_examples(name: str, tmp_path, monkeypatch, capsys, shared: bool) -> int:
    work = tmp_path / "repository"
    shutil.copytree(REPO / "data", work / "data", ignore=shutil.ignore_patterns("__pycache__"))
    chosen = [e for e in HELPS[name] if (e.shared_folder is not None) == shared]
    linked: set[str] = set()
    for folder in sorted({e.shared_folder for e in chosen if e.shared_folder}):
        source = SHARED_DATA / folder
        if not source.is_dir():
            pytest.skip(f"needs the shared OpenSim data: {source} is absent (set {SHARED_DATA_ENV}=FOLDER)")
        for path in source.iterdir():
            (work / path.name).symlink_to(path)
            linked.add(path.name)
    data_before = _snapshot(work / "data")
    monkeypatch.chdir(work)
    for example in chosen:
        code = main(list(example.argv))
        err = capsys.readouterr().err
        assert code == 0, f"{example}\nexit {code}: {err}"
        assert "Traceback" not in err, f"{example}\n{err}"
    assert _snapshot(work / "data") == data_before, "an example wrote into data/"
    written = {p.name for p in work.iterdir()} - {"data"} - linked
    assert written <= {"out"}, f"examples of '{name}' wrote outside out/: {sorted(written - {'out'})}"
    return len(chosen)


@pytest.mark.parametrize("name", [pytest.param(n, marks=_marks(n), id=n.replace(" ", "_"))
                                  for n, found in HELPS.items() if any(e.shared_folder is None for e in found)])
def test_help_examples_run_from_the_repository_folder(name, tmp_path, monkeypatch, capsys):
    assert _run_examples(name, tmp_path, monkeypatch, capsys, shared=False) >= 1


@pytest.mark.parametrize("name", [pytest.param(n, marks=[*_marks(n)], id=n.replace(" ", "_"))
                                  for n, found in HELPS.items() if any(e.shared_folder for e in found)])
def test_help_examples_on_the_shared_opensim_data_run(name, tmp_path, monkeypatch, capsys):
    assert _run_examples(name, tmp_path, monkeypatch, capsys, shared=True) >= 1


def test_every_command_has_examples_that_run_it():
    """Every parser ends with examples, and one at least runs its own command (earlier ones may make its input)."""
    assert len(HELPS) >= 15, sorted(HELPS)  # lbmsk + its commands: the walk found them
    for name, found in HELPS.items():
        assert found, f"'{name} --help' has no examples"
        command = name.split()[1:]
        assert any(list(e.argv[: len(command)]) == command for e in found), f"no example of '{name}' runs it"
