"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/cli/test_startup.py that need it.

Start-up: each command loads what it needs when it needs it. `lbmsk --help` loads neither numpy
nor Pinocchio, `lbmsk info` neither (its summary is pure-Python arithmetic on the tables), `lbmsk id` on the real walk no scipy.signal,
scipy.interpolate or scipy.linalg (their imports cost more than the whole computation); and the
numpy-free summary behind `info` gives the Pinocchio model's numbers, float for float."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from conftest import REPO, shared_data

HEAVY = ("numpy", "pinocchio", "scipy.signal", "scipy.interpolate", "scipy.linalg", "scipy.sparse", "osqp", "casadi",
         "numba", "lbmsk.optimisation", "lbmsk.batch")


def _modules_after(args: list[str]) -> set[str]:
    """The HEAVY modules loaded by `lbmsk ARGS` in a fresh interpreter (exit code 0 required)."""
    code = ("import json, sys, runpy\n"
            f"sys.argv = ['lbmsk', *{args!r}]\n"
            "try:\n    runpy.run_module('lbmsk', run_name='__main__')\n"
            "except SystemExit as exc:\n    assert not exc.code, exc.code\n"
            f"print(json.dumps(sorted(set(sys.modules) & set({list(HEAVY)!r}))), file=sys.stderr)\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO)
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stderr.strip().splitlines()[-1]))


def test_id_on_the_real_walk_loads_no_scipy_submodule(tmp_path):
    folder = shared_data("opensim_gait2354_walk1")
    loaded = _modules_after(["id", str(folder / "subject01_walk1_ik.mot"), "--loads", str(folder / "subject01_walk1_grf.xml"),
                             "--profile", "opensim", "--source-model", str(folder / "subject01_simbody.osim"),
                             "--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6",
                             "-o", str(tmp_path / "walk.sto")])
    assert loaded == {"numpy", "pinocchio"}
