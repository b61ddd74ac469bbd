"""ruff and mypy, as configured in pyproject.toml, are clean: the README's test command runs them,
so CI does. Both are in the test extra; the tests skip (saying so) where they are not installed."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO


def _tool(name: str) -> str:
    beside = Path(sys.executable).with_name(name)
    found = str(beside) if beside.exists() else shutil.which(name)
    if found is None:
        pytest.skip(f"{name} is not installed (pip install '.[test]')")
    return found


def test_ruff_is_clean():
    done = subprocess.run([_tool("ruff"), "check", "--no-cache", "lbmsk", "tests", "benchmarks"], cwd=REPO,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]


def test_mypy_is_clean(tmp_path):
    # its own cache folder: parallel test workers and earlier runs never share a stale cache
    done = subprocess.run([_tool("mypy"), "--cache-dir", str(tmp_path / "mypy_cache")], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
