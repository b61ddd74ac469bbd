"""Atomic file output: every file lbmsk writes is written in a staging folder inside its target
folder, then renamed into place; several files of one command are renamed together, or not at all.

A reader never sees a half-written file, and a failed write (a full disk, Ctrl-C, an error) leaves
neither a partial output nor a temporary file behind; a file already at a target path is kept
unchanged. The staging folders are named ``.lbmsk-staging-<pid>-<token>`` and hold a marker file
(:data:`STAGING_MARKER`, recording host and process); what a killed run (SIGKILL, power loss) left is
removed by the next lbmsk run that writes into that folder -- only folders with both the name and
the marker, of a process of this host that no longer runs.

Errors name the output the caller asked for, never a staging path: a full disk raises
:class:`~lbmsk.errors.ResourceLimitError` (exit code 5), any other write failure
:class:`~lbmsk.errors.OutputPathError` (exit code 2).
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import json
import os
import shutil
import socket
import tempfile
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from lbmsk.errors import OutputPathError, ResourceLimitError

__all__ = ["STAGING_MARKER", "STAGING_PREFIX", "StagedOutputs", "atomic_output", "atomic_write_bytes",
           "atomic_write_text", "check_writable", "remove_stale_staging", "staged_outputs", "staged_path"]

STAGING_PREFIX = ".lbmsk-staging-"
STAGING_MARKER = "lbmsk-staging.json"
_BACKUP_PREFIX = ".replaced-"
_NO_SPACE = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}

# mkstemp-style modes are not used: files are opened with open(), so their mode follows the umask
# as an ordinary write would. Kept for callers and tests that read it.
_UMASK = os.umask(0o022)
os.umask(_UMASK)

_LIVE: dict[Path, StagedOutputs] = {}  # this process's staging folders (never removed as stale), by owner
_SWEPT: set[Path] = set()  # folders already cleared of stale staging folders by this process
_CURRENT: contextvars.ContextVar[StagedOutputs | None] = contextvars.ContextVar("lbmsk_staged_outputs", default=None)


def _pid_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # another user's process (or an unusable number): not ours to judge
    return True


def _stale(entry: Path) -> bool:
    """True for an lbmsk staging folder (name and marker) of a process of this host that has ended."""
    if not entry.name.startswith(STAGING_PREFIX) or entry.is_symlink() or not entry.is_dir():
        return False
    try:
        marker = json.loads((entry / STAGING_MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False  # no marker: not provably lbmsk's, kept
    if not isinstance(marker, dict) or "lbmsk_staging" not in marker or not isinstance(marker.get("pid"), int):
        return False
    if marker.get("host") != socket.gethostname():
        return False  # another machine's run on a shared file system may still be writing
    pid = marker["pid"]
    if pid == os.getpid():
        return entry.resolve() not in _LIVE
    return not _pid_running(pid)


def remove_stale_staging(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the staging folders that killed lbmsk runs left in ``folder`` (module doc); returns them."""
    removed: list[Path] = []
    try:
        entries = [Path(e.path) for e in os.scandir(folder) if e.name.startswith(STAGING_PREFIX)]
    except OSError:
        return removed
    for entry in entries:
        if _stale(entry):
            shutil.rmtree(entry, ignore_errors=True)
            if not entry.exists():
                removed.append(entry)
    return removed


def _write_error(target: Path, exc: OSError) -> Exception:
    """The error of a failed write, naming ``target`` (the user's path), not a staging file."""
    reason = exc.strerror or str(exc)
    if exc.errno in _NO_SPACE:
        return ResourceLimitError(f"{target}: no space left to write it ({reason}); nothing was written")
    return OutputPathError(f"{target}: cannot write there ({reason})")


def check_writable(folder: str | os.PathLike[str]) -> None:
    """Before any work: raise OutputPathError (or ResourceLimitError when the disk is full) unless
    files can be written in ``folder``, or it can be created. Writes and fsyncs 4 KiB to an unnamed
    temporary file there (or in its nearest existing parent); nothing is left behind."""
    folder = Path(folder)
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise OutputPathError(f"{folder}: cannot create this folder, {probe} is a file")
    try:
        with tempfile.TemporaryFile(dir=probe, prefix=f"{STAGING_PREFIX}probe-") as stream:
            stream.write(b"\0" * 4096)
            stream.flush()
            os.fsync(stream.fileno())
    except OSError as exc:
        if exc.errno in _NO_SPACE:
            raise _write_error(folder, exc) from None
        raise OutputPathError(f"{folder}: cannot write there ({exc.strerror or exc})") from None


def _mkdirs(folder: Path) -> list[Path]:
    """Create ``folder`` and missing parents; returns those created (innermost last)."""
    missing = []
    probe = folder
    while not probe.exists() and probe != probe.parent:
        missing.append(probe)
        probe = probe.parent
    created = []
    for path in reversed(missing):
        try:
            path.mkdir()
        except FileExistsError:
            continue
        created.append(path)
    return created


def fsync_dir(path: Path) -> None:
    """fsync a folder (POSIX), so that the renames into it survive a power cut; a no-op elsewhere."""
    if os.name != "posix":
        return
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class StagedOutputs:
    """Files written first into staging folders, one inside each target folder, then moved into
    place together by :meth:`commit` (or all dropped by :meth:`abort`). Use :func:`staged_outputs`.

    ``path(final)`` gives the path to write ``final``'s content to; ``remove(final)`` schedules an
    earlier file's removal with the commit (e.g. another result set of the same command)."""

    def __init__(self) -> None:
        self._stages: dict[Path, Path] = {}  # target folder -> its staging folder
        self._files: dict[Path, Path] = {}  # final path -> staged path
        self._removals: list[Path] = []
        self._created: list[Path] = []  # folders this run created (removed again if empty on abort)
        self._done = False

    def _stage(self, folder: Path, named: Path | None = None) -> Path:
        """The staging folder inside ``folder`` (made on first use); errors name ``named``, the
        output being written (default: the folder)."""
        named = folder if named is None else named
        stage = self._stages.get(folder)
        if stage is not None:
            return stage
        try:
            self._created += _mkdirs(folder)
            if folder.resolve() not in _SWEPT:
                remove_stale_staging(folder)
                _SWEPT.add(folder.resolve())
            stage = folder / f"{STAGING_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:12]}"
            stage.mkdir()
        except OSError as exc:
            raise _write_error(named, exc) from None
        _LIVE[stage.resolve()] = self
        self._stages[folder] = stage
        marker = {"lbmsk_staging": 1, "host": socket.gethostname(), "pid": os.getpid(),
                  "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                  "note": "an lbmsk run writes here; removed when it ends (or by the next run, if it was killed)"}
        try:
            with open(stage / STAGING_MARKER, "w", encoding="utf-8") as stream:
                stream.write(json.dumps(marker) + "\n")
        except OSError as exc:
            raise _write_error(named, exc) from None
        return stage

    def path(self, final: str | os.PathLike[str]) -> Path:
        """Where to write the content of ``final`` (a file in the staging folder of its folder)."""
        final = Path(final)
        if final in self._files:
            return self._files[final]
        if final.name in (STAGING_MARKER, "") or final.name.startswith((STAGING_PREFIX, _BACKUP_PREFIX)):
            raise OutputPathError(f"{final}: is a name lbmsk reserves for its staging files")
        staged = self._stage(final.parent, final) / final.name
        self._files[final] = staged
        return staged

    def remove(self, final: str | os.PathLike[str]) -> None:
        """Remove the existing file ``final`` when the staged files are committed (kept on abort)."""
        self._removals.append(Path(final))

    def final_of(self, staged: str | os.PathLike[str]) -> Path | None:
        """The output a staging path stands for (for error messages); None if it is none of them."""
        staged = Path(staged)
        for final, path in self._files.items():
            if path == staged:
                return final
        for folder, stage in self._stages.items():
            if staged == stage or stage in staged.parents:
                return folder / staged.name
        return None

    def commit(self) -> list[Path]:
        """Move every staged file into place. An earlier file at a target is kept as a hard link
        until all moves succeeded, so that a failure (or Ctrl-C) part-way puts every earlier file
        back. Returns the final paths."""
        moves: dict[Path, Path] = {}  # final -> staged: every file written into a staging folder
        for folder, stage in self._stages.items():
            for entry in sorted(stage.iterdir()):
                if entry.name != STAGING_MARKER and not entry.name.startswith(_BACKUP_PREFIX):
                    moves[folder / entry.name] = entry
        finals = list(moves)
        for final in finals:
            if final.is_dir() and not final.is_symlink():
                raise OutputPathError(f"{final}: is a folder, cannot write an output file there")
        done: list[tuple[Path, Path | None, bool]] = []  # (final, backup, new file moved in)
        try:
            for final in [*finals, *(r for r in self._removals if r not in moves)]:
                backup = None
                if final.is_file() or final.is_symlink():
                    backup = self._stage(final.parent) / f"{_BACKUP_PREFIX}{final.name}"
                    try:
                        os.link(final, backup, follow_symlinks=False)
                    except OSError:
                        backup = None  # a file system without hard links: no way back for this file
                if final in moves:
                    os.replace(moves[final], final)
                    done.append((final, backup, True))
                elif final.is_file() or final.is_symlink():
                    final.unlink()
                    done.append((final, backup, False))
        except BaseException as exc:
            for final, backup, moved in reversed(done):
                with contextlib.suppress(OSError):
                    if backup is not None:
                        os.replace(backup, final)
                    elif moved:
                        final.unlink()
            if isinstance(exc, OSError):
                failed = self.final_of(exc.filename) if exc.filename else None
                raise _write_error(failed or (done[-1][0] if done else (finals or self._removals)[0]), exc) from None
            raise
        for folder in self._stages:
            fsync_dir(folder)
        self._done = True
        self._cleanup()
        return finals

    def abort(self) -> None:
        """Drop every staged file, and the folders this run created if they are empty."""
        self._cleanup()
        if not self._done:
            for folder in reversed(self._created):
                with contextlib.suppress(OSError):
                    folder.rmdir()  # only if empty: a folder someone else wrote into is kept

    def _cleanup(self) -> None:
        for stage in self._stages.values():
            shutil.rmtree(stage, ignore_errors=True)
            _LIVE.pop(stage.resolve(), None)
        self._stages.clear()


@contextlib.contextmanager
def staged_outputs() -> Iterator[StagedOutputs]:
    """Stage every file written in the ``with`` block (through :func:`atomic_output` and the
    writers built on it, to their final paths) and commit them together when the block ends
    normally; on any exception (KeyboardInterrupt and a full disk included) none of them appears,
    and the folders this run created are removed again if empty. Nested blocks join the outer
    one (its end commits). An OSError raised by a write is re-raised naming the user's path."""
    outer = _CURRENT.get()
    if outer is not None:
        yield outer
        return
    staged = StagedOutputs()
    token = _CURRENT.set(staged)
    try:
        try:
            yield staged
        finally:
            _CURRENT.reset(token)
        staged.commit()
    except OSError as exc:
        staged.abort()
        final = staged.final_of(exc.filename) if exc.filename else None
        if final is None:
            raise
        raise _write_error(final, exc) from None
    except BaseException:
        staged.abort()
        raise


def staged_path(final: str | os.PathLike[str]) -> Path:
    """Where the content of ``final`` is now: its staged file while the current :func:`staged_outputs`
    block has written it (not yet committed), else ``final`` itself."""
    staged = _CURRENT.get()
    final = Path(final)
    if staged is not None and final in staged._files and staged._files[final].exists():
        return staged._files[final]
    return final


@contextlib.contextmanager
def atomic_output(
    path: str | os.PathLike[str], mode: str = "w", *, encoding: str = "utf-8", newline: str | None = "\n"
) -> Iterator[IO[Any]]:
    """Open ``path`` for writing so that it appears only complete.

    ``mode`` is ``"w"`` (text, ``encoding`` and ``newline`` apply) or ``"wb"`` (binary).
    Parent folders are created. The data go to a staging folder inside ``path``'s folder (so the
    final ``os.replace`` stays on one file system and is atomic); they are flushed and fsynced, then
    renamed over ``path`` when the ``with`` block ends normally -- or, inside a
    :func:`staged_outputs` block, together with the block's other files when it ends. On any
    exception the staged file is removed and the exception propagates (an OSError as an lbmsk
    error naming ``path``, never a staging file).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_output mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    owner = _LIVE.get(target.parent.resolve())
    if owner is not None:  # a path in a staging folder: written there, the commit moves it
        with _staged_file(target, owner.final_of(target) or target, mode, encoding, newline) as stream:
            yield stream
        return
    with staged_outputs() as staged:
        with _staged_file(staged.path(target), target, mode, encoding, newline) as stream:
            yield stream


@contextlib.contextmanager
def _staged_file(path: Path, named: Path, mode: str, encoding: str, newline: str | None) -> Iterator[IO[Any]]:
    """``path`` (in a staging folder) opened for writing, flushed and fsynced at the end; removed
    on any exception, an OSError re-raised naming ``named``."""
    try:
        stream = open(path, "wb") if mode == "wb" else open(path, "w", encoding=encoding, newline=newline)
    except OSError as exc:
        raise _write_error(named, exc) from None
    try:
        with stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
    except BaseException as exc:
        with contextlib.suppress(OSError):
            path.unlink()
        if isinstance(exc, OSError):
            raise _write_error(named, exc) from None
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_output`); newlines are written as given."""
    with atomic_output(path, "w", encoding=encoding, newline="") as stream:
        stream.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path, "wb") as stream:
        stream.write(data)
