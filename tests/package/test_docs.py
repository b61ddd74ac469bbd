"""docs/EQUATIONS.md cannot rot: every lbmsk name it cites imports, every test it cites exists,
every decision it cites is numbered in data/README.md, and every equation 1-16 has a row."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest
from conftest import REPO

DOC = REPO / "docs" / "EQUATIONS.md"

_NAME = re.compile(r"`(lbmsk(?:\.[A-Za-z_][A-Za-z0-9_]*)+)`")
_TEST = re.compile(r"`(tests/[A-Za-z0-9_/]+\.py)::([A-Za-z_][A-Za-z0-9_]*)`")
_DECISION = re.compile(r"\bdecisions? (\d+)")


def _text() -> str:
    return DOC.read_text(encoding="utf-8")


def _resolve(dotted: str):
    """Import the longest module prefix of ``dotted``, then getattr the rest (classes, methods)."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError as error:
            if error.name is not None and not ".".join(parts[:cut]).startswith(error.name):
                raise  # a dependency of the module is missing, not the module itself
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)  # AttributeError names what rotted
        return obj
    raise ModuleNotFoundError(dotted)


def _test_functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name.startswith("test"):
            names.add(node.name)
    return names


def test_every_cited_lbmsk_name_exists():
    names = sorted(set(_NAME.findall(_text())))
    assert len(names) >= 30, "too few lbmsk names found: the pattern is broken"
    missing = {}
    for name in names:
        try:
            _resolve(name)
        except (ImportError, AttributeError) as error:
            missing[name] = f"{type(error).__name__}: {error}"
    assert missing == {}


def test_every_cited_test_exists():
    cited = sorted(set(_TEST.findall(_text())))
    assert len(cited) >= 30, "too few tests found: the pattern is broken"
    cache: dict[str, set[str]] = {}
    missing = []
    for file, name in cited:
        path = REPO / file
        if not path.is_file():
            missing.append(f"{file} (no such file)")
            continue
        if file not in cache:
            cache[file] = _test_functions(path)
        if name not in cache[file]:
            missing.append(f"{file}::{name}")
    assert missing == []


def test_every_equation_has_a_row_with_code_and_test():
    rows = {}
    for line in _text().splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))] if line.startswith("|") else []
        if cells and cells[0].isdigit():
            rows[int(cells[0])] = cells
    assert sorted(rows) == list(range(1, 17))
    for eq, cells in rows.items():
        assert len(cells) == 4, f"Eq. {eq}: expected 4 columns, got {len(cells)}"
        _, statement, implemented, checked = cells
        assert statement, f"Eq. {eq}: no statement"
        assert _NAME.search(implemented) or "not yet a library function" in implemented, f"Eq. {eq}: no implementation"
        assert _TEST.search(checked), f"Eq. {eq}: no test"


def test_every_cited_decision_is_numbered_in_data_readme():
    section = (REPO / "data" / "README.md").read_text(encoding="utf-8").split("## Binding decisions", 1)[1]
    numbered = {int(m) for m in re.findall(r"^(\d+)\. \*\*", section, re.MULTILINE)}
    cited = {int(n) for n in _DECISION.findall(_text())}
    assert cited and cited <= numbered, sorted(cited - numbered)


@pytest.mark.parametrize("dotted", ["lbmsk.muscle.equations.no_such_function", "lbmsk.no_such_module.f"])
def test_resolver_rejects_missing_names(dotted):
    with pytest.raises((ImportError, AttributeError)):
        _resolve(dotted)
