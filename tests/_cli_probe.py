"""Helpers shared by the CLI tests and their real-data counterparts: a refusal's one line, and the
heavy modules a command loads."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from conftest import REPO

from lbmsk.cli.main import main

HEAVY = ("numpy", "pinocchio", "scipy.signal", "scipy.interpolate", "scipy.linalg", "scipy.sparse", "osqp", "casadi",
         "numba", "lbmsk.optimisation", "lbmsk.batch")


def refused(capsys, argv, *needles) -> str:
    """Run ``lbmsk ARGV`` in-process: exit 2 with one line on stderr naming each of ``needles``."""
    capsys.readouterr()
    assert main([str(a) for a in argv]) == 2, argv
    err = capsys.readouterr().err
    assert err.startswith("lbmsk: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def modules_after(args: list[str]) -> set[str]:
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
