"""What the benchmarks that compare with OpenSim share: finding an interpreter that can import
opensim, and running a worker script there (OpenSim stays out of lbmsk's environment)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

OPENSIM_PYTHON_ENV = "LBMSK_OPENSIM_PYTHON"  # an interpreter that can import opensim (benchmarks/README.md)


def opensim_interpreter(requested: str | None) -> tuple[str | None, str]:
    """(interpreter path or None, why): the requested one, else $LBMSK_OPENSIM_PYTHON, else this
    one if it can import opensim."""
    if requested:
        return requested, "--opensim-python"
    if os.environ.get(OPENSIM_PYTHON_ENV):
        return os.environ[OPENSIM_PYTHON_ENV], f"${OPENSIM_PYTHON_ENV}"
    if importlib.util.find_spec("opensim") is not None:
        return sys.executable, "this interpreter"
    return None, (f"opensim is not importable here; pass --opensim-python PATH or set ${OPENSIM_PYTHON_ENV} "
                  "(an interpreter of a venv with PyPI opensim 4.6, see benchmarks/README.md)")


def run_opensim_worker(python: str, worker: str, spec: dict, folder: Path) -> dict:
    """Run ``worker`` (Python source taking a JSON spec path as argv[1] and writing its results to
    spec["out"]) under ``python`` in ``folder``; returns those results. Its output goes to a log,
    whose tail is raised on failure."""
    spec_path, out_path = folder / "opensim_spec.json", Path(spec["out"])
    spec_path.write_text(json.dumps(spec), encoding="utf-8")
    log_path = folder / "opensim_stdout.log"
    with open(log_path, "w", encoding="utf-8") as log:
        done = subprocess.run([python, "-c", worker, str(spec_path)], check=False, cwd=folder,
                              stdout=log, stderr=subprocess.STDOUT)
    if done.returncode != 0 or not out_path.exists():
        tail = log_path.read_text(encoding="utf-8", errors="replace").splitlines()[-15:]
        raise RuntimeError(f"OpenSim worker failed (exit {done.returncode}):\n  " + "\n  ".join(tail))
    return json.loads(out_path.read_text(encoding="utf-8"))
