"""Faults that must never lose a file (issue 24): a failed `track` re-run keeps the converged result;
an output folder that cannot be written is refused before solving; Ctrl-C or SIGTERM during IPOPT is
exit 130 with nothing written; a full disk leaves no figure of `lbmsk plot`; running out of memory
anywhere is exit 5; an unreachable Dask scheduler is one line, exit 2, before OUTDIR is touched."""

from __future__ import annotations

import errno
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
from conftest import REPO

from lbmsk.cli.main import main

EXAMPLE = REPO / "data" / "examples"
SQUAT = [str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"), "--subject", str(EXAMPLE / "subject.toml")]
SHORT = ["--start", "0.5", "--stop", "0.6", "--nodes", "4"]


def _one_error_line(err: str) -> str:
    lines = [line for line in err.strip().splitlines() if not line.startswith("lbmsk track: ")]  # progress lines
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _files(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_a_failed_track_rerun_keeps_the_earlier_converged_result(tmp_path, capsys):
    pytest.importorskip("casadi")
    out = tmp_path / "track"
    assert main(["track", *SQUAT, *SHORT, "-o", str(out)]) == 0
    converged = _files(out)
    assert "summary.json" in converged and "kinematics.sto" in converged
    capsys.readouterr()
    assert main(["track", *SQUAT, *SHORT, "--max-iter", "2", "-o", str(out)]) == 3
    line = _one_error_line(capsys.readouterr().err)
    assert "did not converge" in line and "kept" in line
    after = _files(out)
    assert {name: after[name] for name in converged} == converged  # every converged file, byte for byte
    failed = sorted(set(after) - set(converged))
    assert failed == sorted([f"{stem}_not_converged.sto" for stem in ("kinematics", "reference_kinematics", "activations",
                                                                        "excitations", "mtg_torques", "joint_torques",
                                                                        "residuals", "lumbar_moments")]
                            + ["summary_not_converged.json"])  # lumbar_moments: the example subject has the upper body
    assert b'"status": "not converged"' in after["summary_not_converged.json"]


def test_track_refuses_an_output_it_cannot_write_before_solving(tmp_path, capsys, monkeypatch):
    pytest.importorskip("casadi")
    from lbmsk.control import track as library

    def solve(*args, **kwargs):
        raise AssertionError("solved before the output folder was checked")

    monkeypatch.setattr(library, "solve_tracking", solve)
    blocker = tmp_path / "notes.txt"
    blocker.write_text("mine\n")
    capsys.readouterr()
    assert main(["track", *SQUAT, *SHORT, "-o", str(blocker / "out")]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith(f"lbmsk: error: {blocker / 'out'}: cannot create this folder"), line
    assert blocker.read_text() == "mine\n" and sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    if os.geteuid() != 0:  # root writes into a read-only folder: only the file-in-the-way case then
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        assert main(["track", *SQUAT, *SHORT, "-o", str(locked / "out")]) == 2
        assert "cannot write there" in _one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_during_ipopt_is_exit_130_and_writes_nothing(tmp_path, signum):
    """IPOPT (through CasADi) swallows the KeyboardInterrupt and returned NonIpopt_Exception_Thrown:
    lbmsk wrote the last iterate as 8 files and exited 3."""
    pytest.importorskip("casadi")
    out = tmp_path / "track"
    # 60 intervals over the whole squat: about two minutes of IPOPT, interrupted a second in
    argv = [sys.executable, "-m", "lbmsk", "track", *SQUAT, "--nodes", "60", "-o", str(out)]
    process = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert process.stderr is not None
    lines = []
    for line in process.stderr:
        lines.append(line)
        if "IPOPT on" in line:
            break
    time.sleep(1.0)
    process.send_signal(signum)
    rest = process.stderr.read()
    process.wait(timeout=120)
    err = "".join(lines) + rest
    assert process.returncode == 130, err
    assert _one_error_line(err) == "lbmsk: interrupted", err
    assert not out.exists()


def test_a_full_disk_leaves_no_figure_of_lbmsk_plot(tmp_path, capsys, monkeypatch):
    """The issue's reproducer: moments.png stayed when the disk filled while plot wrote the next figure."""
    id_table = tmp_path / "squat_id.sto"
    assert main(["id", *SQUAT, "-o", str(id_table)]) == 0
    out = tmp_path / "plots"
    real, calls = os.fsync, []

    def fsync(fd):  # the first figure goes out; then the disk is full
        calls.append(fd)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    capsys.readouterr()
    code = main(["plot", str(id_table), "-o", str(out)])
    line = _one_error_line(capsys.readouterr().err)
    assert code == 5 and line.startswith(f"lbmsk: error: {out}{os.sep}") and "no space left" in line, line
    assert ".lbmsk-staging" not in line
    assert not out.exists()  # no moments.png, no staging folder, not even the folder
    monkeypatch.undo()
    assert main(["plot", str(id_table), "-o", str(out)]) == 0
    assert "moments.png" in os.listdir(out) and not [n for n in os.listdir(out) if n.startswith(".")]


@pytest.mark.parametrize("error", [
    MemoryError(),
    RuntimeError("std::bad_alloc"),  # CasADi's text for a C++ allocation failure (measured: DM.ones(10**10, 1))
    RuntimeError("libgomp: Thread creation failed: Resource temporarily unavailable"),
    RuntimeError("can't start new thread"),
    OSError(errno.ENOMEM, "Cannot allocate memory"),
])
def test_out_of_memory_anywhere_is_exit_5_in_one_line(tmp_path, capsys, monkeypatch, error):
    from lbmsk.dynamics import inverse

    def inverse_dynamics(*args, **kwargs):
        raise error

    monkeypatch.setattr(inverse, "inverse_dynamics", inverse_dynamics)
    capsys.readouterr()
    assert main(["id", *SQUAT, "-o", str(tmp_path / "id.sto")]) == 5
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith("lbmsk: error: out of memory"), line
    assert list(tmp_path.iterdir()) == []


def test_a_bug_is_still_exit_1(tmp_path, capsys, monkeypatch):
    from lbmsk.dynamics import inverse

    def inverse_dynamics(*args, **kwargs):
        raise RuntimeError("index 3 out of range")

    monkeypatch.setattr(inverse, "inverse_dynamics", inverse_dynamics)
    assert main(["id", *SQUAT, "-o", str(tmp_path / "id.sto")]) == 1
    assert "out of memory" not in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class _NotDask:
    """A TCP server that answers every connection with bytes that are not Dask's protocol (as a proxy
    that accepts any port does): Dask read them as frame lengths of exabytes."""

    def __init__(self) -> None:
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.server.accept()
            except OSError:
                return
            with conn:
                try:
                    conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n" * 8)
                    conn.recv(1 << 16)
                except OSError:
                    pass


@pytest.mark.parametrize("peer", ["refused", "not dask"])
def test_an_unreachable_dask_scheduler_is_one_line_exit_2_before_outdir(tmp_path, peer):
    pytest.importorskip("dask.distributed", reason="needs dask.distributed (lbmsk[cluster])")
    server = _NotDask() if peer == "not dask" else None
    address = f"tcp://127.0.0.1:{server.port if server else _free_port()}"
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "lbmsk", "batch", str(EXAMPLE / "squat.mot"), "--subject",
                           str(EXAMPLE / "subject.toml"), "--loads-pattern", str(EXAMPLE / "squat_loads.xml"),
                           "-o", str(out), "--scheduler", address], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120)
    if server is not None:
        server.server.close()
    assert done.returncode == 2, done.stderr
    line = _one_error_line(done.stderr)
    assert line.startswith("lbmsk: error: --scheduler: ") and address in line, line
    assert "out of memory" not in line
    assert ("Connection refused" in line) if peer == "refused" else ("not as a Dask scheduler" in line), line
    assert not out.exists()  # not even the lock file
