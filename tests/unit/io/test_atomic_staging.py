"""lbmsk.io.atomic (issue 24, faults): files staged inside their folder and committed together; a
full disk, an error or Ctrl-C part-way leaves nothing of the run; what a SIGKILLed run left is
removed by the next run into that folder, and only lbmsk's own (name and marker, dead process)."""

from __future__ import annotations

import errno
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lbmsk.errors import OutputPathError, ResourceLimitError
from lbmsk.io import atomic
from lbmsk.io.atomic import STAGING_MARKER, STAGING_PREFIX, atomic_write_text, staged_outputs
from lbmsk.outputs.inverse_kinematics import write_inverse_kinematics


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _disk_full_after(monkeypatch, good: int) -> None:
    """os.fsync succeeds ``good`` times, then fails as a full disk does (ENOSPC at the flush of
    delayed allocation): a fake full disk without root or a tmpfs."""
    real, calls = os.fsync, []

    def fsync(fd):
        calls.append(fd)
        if len(calls) > good:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)


def test_a_set_is_committed_together_and_an_error_leaves_the_earlier_files(tmp_path):
    (tmp_path / "a.txt").write_text("earlier a\n")
    with staged_outputs():
        atomic_write_text(tmp_path / "a.txt", "new a\n")
        atomic_write_text(tmp_path / "b.txt", "new b\n")
        assert (tmp_path / "a.txt").read_text() == "earlier a\n" and not (tmp_path / "b.txt").exists()  # not yet
    assert (tmp_path / "a.txt").read_text() == "new a\n" and (tmp_path / "b.txt").read_text() == "new b\n"
    with pytest.raises(KeyboardInterrupt), staged_outputs():
        atomic_write_text(tmp_path / "a.txt", "newer a\n")
        atomic_write_text(tmp_path / "c.txt", "c\n")
        raise KeyboardInterrupt  # Ctrl-C between two files
    assert (tmp_path / "a.txt").read_text() == "new a\n"
    assert _entries(tmp_path) == ["a.txt", "b.txt"]  # no c.txt, no staging folder


def test_a_failure_part_way_through_the_commit_puts_every_earlier_file_back(tmp_path, monkeypatch):
    for name in ("a.txt", "b.txt"):
        (tmp_path / name).write_text(f"earlier {name}\n")
    real, moved = os.replace, []

    def replace(src, dst):  # the second move of the commit fails
        moved.append(dst)
        if len(moved) == 2:
            raise OSError(errno.EIO, "Input/output error", str(src))
        return real(src, dst)

    with pytest.raises(OutputPathError) as caught, staged_outputs():
        atomic_write_text(tmp_path / "a.txt", "new a\n")
        atomic_write_text(tmp_path / "b.txt", "new b\n")
        monkeypatch.setattr(os, "replace", replace)
    monkeypatch.undo()
    assert (tmp_path / "a.txt").read_text() == "earlier a.txt\n"  # the first move was undone
    assert (tmp_path / "b.txt").read_text() == "earlier b.txt\n"
    assert _entries(tmp_path) == ["a.txt", "b.txt"]
    assert STAGING_PREFIX not in str(caught.value) and str(tmp_path / "b.txt") in str(caught.value)


def test_full_disk_leaves_no_partial_output_and_names_the_users_path(tmp_path, monkeypatch):
    """The issue's reproducer: `lbmsk ik` left ik.mot when the disk filled while it wrote the marker errors."""
    class Result:  # what write_inverse_kinematics reads of an InverseKinematicsResult
        time = np.linspace(0.0, 0.1, 3)
        q = np.zeros((3, 20))
        marker_rms = np.full(3, 0.01)
        marker_max = np.full(3, 0.02)
        marker_error = np.full((3, 2), 0.01)
        marker_names = ("RASI", "LASI")
        bound_contacts = ()

    out = tmp_path / "out"
    _disk_full_after(monkeypatch, good=1)  # ik.mot is written, its marker errors are not
    with pytest.raises(ResourceLimitError) as caught:
        write_inverse_kinematics(Result(), out / "ik.mot", out / "ik_marker_errors.sto")
    message = str(caught.value)
    assert message.startswith(str(out / "ik_marker_errors.sto")) and "no space" in message, message
    assert STAGING_PREFIX not in message and "\n" not in message
    assert not out.exists()  # the folder this run created is gone too: nothing of the run is left
    monkeypatch.undo()
    write_inverse_kinematics(Result(), out / "ik.mot", out / "ik_marker_errors.sto")  # the good case
    assert _entries(out) == ["ik.mot", "ik_marker_errors.sto"]


def test_full_disk_keeps_an_earlier_result_as_it_was(tmp_path, monkeypatch):
    atomic_write_text(tmp_path / "summary.json", "earlier\n")
    _disk_full_after(monkeypatch, good=0)
    with pytest.raises(ResourceLimitError, match="summary.json: no space left"):
        atomic_write_text(tmp_path / "summary.json", "new\n")
    assert (tmp_path / "summary.json").read_text() == "earlier\n" and _entries(tmp_path) == ["summary.json"]


def _killed_writer(folder: Path) -> Path:
    """A Python process that stages a file in ``folder`` and is SIGKILLed before its commit."""
    code = ("import os, signal, sys\n"
            "from lbmsk.io.atomic import staged_outputs, atomic_write_text\n"
            "with staged_outputs():\n"
            f"    atomic_write_text({str(folder / 'result.sto')!r}, 'half')\n"
            "    os.kill(os.getpid(), signal.SIGKILL)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == -9, done.stderr
    (left,) = [p for p in folder.iterdir() if p.name.startswith(STAGING_PREFIX)]
    return left


def test_what_a_killed_run_left_is_removed_by_the_next_run_and_only_that(tmp_path):
    left = _killed_writer(tmp_path)
    assert (left / "result.sto").is_file() and not (tmp_path / "result.sto").exists()
    # look-alikes that are not provably a dead lbmsk run's: no marker; a marker of a live process;
    # a marker of another host (a run on a shared file system)
    no_marker = tmp_path / f"{STAGING_PREFIX}1-aaaaaaaaaaaa"
    no_marker.mkdir()
    (no_marker / "precious.txt").write_text("mine\n")
    live = tmp_path / f"{STAGING_PREFIX}{os.getppid()}-bbbbbbbbbbbb"
    live.mkdir()
    marker = json.loads((left / STAGING_MARKER).read_text())
    (live / STAGING_MARKER).write_text(json.dumps({**marker, "pid": os.getppid()}))
    other_host = tmp_path / f"{STAGING_PREFIX}{marker['pid']}-cccccccccccc"
    other_host.mkdir()
    (other_host / STAGING_MARKER).write_text(json.dumps({**marker, "host": socket.gethostname() + "-elsewhere"}))
    atomic._SWEPT.clear()  # a new run into the folder (this process swept it when it made them)
    atomic_write_text(tmp_path / "next.txt", "x\n")
    assert not left.exists()
    assert no_marker.is_dir() and (no_marker / "precious.txt").read_text() == "mine\n"
    assert live.is_dir() and other_host.is_dir()
    assert (tmp_path / "next.txt").read_text() == "x\n"


def test_an_output_name_lbmsk_reserves_is_refused(tmp_path):
    with pytest.raises(OutputPathError, match="reserves"), staged_outputs() as staged:
        staged.path(tmp_path / f"{STAGING_PREFIX}x")
    assert _entries(tmp_path) == []
