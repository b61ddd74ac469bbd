"""Atomic file output: write to a temporary file in the target's folder, then ``os.replace`` it.

A reader never sees a half-written file, and a failed write leaves neither a partial output
nor a temporary file behind (an existing file at the target path is kept unchanged).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from lbmsk.errors import OutputPathError

# mkstemp creates files with mode 0600; give outputs the mode an ordinary open() would.
# The umask can only be read by setting it, so do that once, at import.
_UMASK = os.umask(0o022)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_output(
    path: str | os.PathLike[str], mode: str = "w", *, encoding: str = "utf-8", newline: str | None = "\n"
) -> Iterator[IO[Any]]:
    """Open ``path`` for writing so that it appears only complete.

    ``mode`` is ``"w"`` (text, ``encoding`` and ``newline`` apply) or ``"wb"`` (binary).
    Parent folders are created. The data go to a temporary file in the same folder (so the final
    ``os.replace`` stays on one file system and is atomic); it is flushed and fsynced, then renamed
    over ``path`` when the ``with`` block ends normally. On any exception, the temporary file is
    removed and the exception propagates.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_output mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:  # name the output asked for, not its temporary file or a parent
        raise OutputPathError(f"{target}: cannot write there ({exc.strerror or exc})") from None
    try:
        if mode == "wb":
            stream: IO[Any] = os.fdopen(fd, "wb")
        else:
            stream = os.fdopen(fd, "w", encoding=encoding, newline=newline)
    except BaseException:
        os.close(fd)
        os.unlink(tmp_name)
        raise
    try:
        with stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(tmp_name, 0o666 & ~_UMASK)
        os.replace(tmp_name, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_output`); newlines are written as given."""
    with atomic_output(path, "w", encoding=encoding, newline="") as stream:
        stream.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path, "wb") as stream:
        stream.write(data)
