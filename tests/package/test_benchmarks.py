"""Every benchmark in benchmarks/ runs (issue 27): each script's ``--quick`` (the smallest run through
every part of it, benchmarks/_quick.py) exits 0. A quick run that had to leave a part out for want of
something outside lbmsk (OpenSim 4.6, which CI does not install: it is the ``bench`` extra; or the
shared OpenSim data) exits 77 after running the rest: the test then skips with the script's reason,
so lbmsk's own parts are still checked. Timings are printed by the scripts, never asserted here."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import REPO, SHARED_DATA, SHARED_DATA_ENV

BENCHMARKS = REPO / "benchmarks"
SCRIPTS = sorted(p.name for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_"))
SKIPPED = 77
# each compiles generated C or solves optimisations: tens of seconds even at their smallest
HEAVY = {"bench_batch.py", "bench_equations.py", "bench_forward_compiled.py", "bench_forward_stiff.py", "bench_ik.py",
         "bench_large_trial.py", "bench_moco_inverse.py", "bench_simulation.py", "bench_so.py", "bench_startup.py",
         "bench_track.py", "compare_versions.py", "side_by_side.py"}


def test_the_benchmarks_are_found():
    assert len(SCRIPTS) >= 15 and "bench_moco_inverse.py" in SCRIPTS, SCRIPTS


@pytest.mark.parametrize("script", [pytest.param(s, marks=[pytest.mark.heavy] if s in HEAVY else []) for s in SCRIPTS])
def test_benchmark_quick_mode_runs(script, tmp_path):
    env = {**os.environ, SHARED_DATA_ENV: str(SHARED_DATA), "PYTHONWARNINGS": "ignore", "LBMSK_CACHE_DIR": str(tmp_path / "cache")}
    done = subprocess.run([sys.executable, str(BENCHMARKS / script), "--quick"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=1800)
    tail = (done.stdout[-1500:] + "\n" + done.stderr[-3000:]).strip()
    if done.returncode == SKIPPED:
        reason = [line for line in done.stderr.splitlines() if line.startswith("quick run")]
        pytest.skip(f"{script}: {reason[-1] if reason else tail[-300:]}")
    assert done.returncode == 0, f"{script} --quick exited {done.returncode}:\n{tail}"
    assert "Traceback" not in done.stderr, tail
    assert not [p for p in tmp_path.iterdir() if p.name != "cache"], "a quick run wrote into its working folder"
