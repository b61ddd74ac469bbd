"""lbmsk.cli.allocator: after tune_allocator, numpy temporaries of a few MB reuse freed memory instead of
faulting in fresh pages (counted by the kernel: getrusage's minor page faults), and the lbmsk
command tunes its own process."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

GLIBC = hasattr(os, "confstr") and bool(os.confstr("CS_GNU_LIBC_VERSION") or "")

CHILD = r"""
import resource, sys
import numpy as np
if sys.argv[1] == "1":
    from lbmsk.cli.allocator import tune_allocator
    assert tune_allocator()
def work():  # four 1.6 MB temporaries alive at once, then freed: what per-frame numpy code does
    arrays = [np.ones(200_000) * k for k in range(4)]
    return sum(float(a[-1]) for a in arrays)
work()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(30):
    work()
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 30)
"""


def _faults_per_round(tuned: bool) -> float:
    done = subprocess.run([sys.executable, "-c", CHILD, "1" if tuned else "0"], capture_output=True, text=True, check=True)
    return float(done.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not GLIBC, reason="glibc only: elsewhere tune_allocator does nothing")
def test_tuned_allocator_reuses_freed_memory():
    default, tuned = _faults_per_round(False), _faults_per_round(True)
    assert default > 400  # 6.4 MB of fresh pages a round: the waste that tuning removes (1,600 pages)
    assert tuned < default / 20


@pytest.mark.skipif(not GLIBC, reason="glibc only")
def test_the_lbmsk_command_tunes_its_process(tmp_path, capsys):
    from lbmsk.cli.allocator import tune_allocator
    from lbmsk.cli.main import main

    tune_allocator.cache_clear()
    assert main(["info", "--sex", "male", "--age", "30", "--height", "1.8", "--mass", "80"]) == 0
    assert tune_allocator.cache_info().currsize == 0  # info does no array work: not worth importing ctypes
    assert main(["strength", "--sex", "male", "--age", "30", "--height", "1.8", "--mass", "80",
                 "-o", str(tmp_path / "strength")]) == 0
    assert tune_allocator.cache_info().currsize == 1  # called (and cached) by the command
    assert tune_allocator() is True
