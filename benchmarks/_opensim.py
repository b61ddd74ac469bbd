"""What the benchmarks that compare with OpenSim share: finding an interpreter that can import
opensim, and running a worker script there (OpenSim stays out of lbmsk's environment)."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

DEFAULT_OPENSIM_PYTHON = Path("/tmp/opensim-venv/bin/python")  # see benchmarks/README.md


def opensim_interpreter(requested: str | None) -> tuple[str | None, str]:
    """(interpreter path or None, why): the requested one, else this one if it can import opensim,
    else /tmp/opensim-venv/bin/python if present."""
    if requested:
        return requested, "--opensim-python"
    if importlib.util.find_spec("opensim") is not None:
        return sys.executable, "this interpreter"
    if DEFAULT_OPENSIM_PYTHON.exists():
        return str(DEFAULT_OPENSIM_PYTHON), "/tmp/opensim-venv (default)"
    return None, ("opensim is not importable here; pass --opensim-python PATH "
                  "(e.g. /tmp/opensim-venv/bin/python, see benchmarks/README.md)")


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
