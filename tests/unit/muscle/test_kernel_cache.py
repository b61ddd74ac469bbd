"""numba's on-disk cache of the MTG kernels (lbmsk.muscle.kernel_cache), in fresh processes on a
copy of the package: an edited equation never runs from a stale cache, and an install without
any writable cache folder compiles in memory instead of failing ("cannot cache function")."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

pytest.importorskip("numba")

# Eq. 12 for one state by the compiled kernels and by numpy; numba's cache hits of the loop
PROBE = """
import warnings
import numpy as np
from lbmsk import Subject
from lbmsk.muscle.compiled import kernels
from lbmsk.muscle.mtg_kernels import MTGEvaluator
from lbmsk.muscle.parameters import mtg_parameters
warnings.simplefilter("ignore")
params = mtg_parameters(Subject("male", 25, 1.80, 75.0))
rng = np.random.default_rng(1)
theta, omega, act = rng.uniform(-0.5, 0.5, 14), rng.uniform(-2.0, 2.0, 14), rng.uniform(0.0, 1.0, 28)
out = {}
for kernel in ("numba", "numpy"):
    out[kernel] = np.empty(14)
    MTGEvaluator(params, kernel).torque(theta, omega, act, True, out[kernel])
print(repr(float(np.abs(out["numba"] - out["numpy"]).max())), repr(float(out["numba"].sum())),
      sum(kernels().mtg_torque.stats.cache_hits.values()))
"""
ORIGINAL = "return maximum((p3 * theta + p2) * theta + p1, 0.0)"  # Eq. 7 in equations.py
EDITED = "return maximum((p3 * theta + p2) * theta + p1 + 0.25, 0.0)"


def _copy_package(tmp_path: Path) -> Path:
    root = tmp_path / "install"
    shutil.copytree(REPO / "lbmsk", root / "lbmsk", ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    (root / "data").symlink_to(REPO / "data")
    return root


def _probe(root: Path, **env: str) -> tuple[float, float, int]:
    environment = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    environment.update(PYTHONPATH=str(root), **env)
    done = subprocess.run([sys.executable, "-c", PROBE], cwd=root, env=environment, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    difference, total, hits = done.stdout.split()
    return float(difference), float(total), int(hits)


def test_an_edited_equation_never_runs_from_the_cache(tmp_path):
    root = _copy_package(tmp_path)
    cache = tmp_path / "cache"
    difference, before, _ = _probe(root, NUMBA_CACHE_DIR=str(cache))
    assert difference < 1e-9
    difference, again, hits = _probe(root, NUMBA_CACHE_DIR=str(cache))
    assert hits > 0 and again == before  # the second process loads the kernels from the cache
    equations = root / "lbmsk" / "muscle" / "equations.py"
    source = equations.read_text(encoding="utf-8")
    assert source.count(ORIGINAL) == 1
    equations.write_text(source.replace(ORIGINAL, EDITED), encoding="utf-8")
    difference, after, hits = _probe(root, NUMBA_CACHE_DIR=str(cache))
    assert difference < 1e-9  # the compiled kernels run the edited source, as numpy does (before: 57 N*m apart) ...
    assert abs(after - before) > 1.0  # ... and the edit matters (N*m)
    assert hits == 0
    assert len([p for p in cache.iterdir() if p.name.startswith("lbmsk-")]) == 2  # one folder per key


def test_no_writable_cache_folder_compiles_in_memory(tmp_path):
    """A read-only install with an unwritable home: every cache folder numba or lbmsk would use
    lies under a regular file (root ignores permissions, not that), so creating it fails."""
    root = _copy_package(tmp_path)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    (root / "lbmsk" / "muscle" / "__pycache__").write_text("not a folder")  # the package's own folder
    env = {"HOME": str(blocker / "home"), "XDG_CACHE_HOME": str(blocker / "cache"), "NUMBA_CACHE_DIR": str(blocker / "numba")}
    difference, _, hits = _probe(root, **env)
    assert difference < 1e-9 and hits == 0
    env.pop("NUMBA_CACHE_DIR")
    difference, _, _ = _probe(root, **env)
    assert difference < 1e-9
