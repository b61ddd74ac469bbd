"""Writing a time-series table as Storage v1 (``.sto``/``.mot``) or CSV + JSON sidecar
(:mod:`lbmsk.io.tables`), atomically, with 15 significant digits (:mod:`lbmsk.io.number_format`):
:func:`lbmsk.io.storage_reader.read_storage` gives back every float within 1e-14 relative.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk.errors import MotionFileError
from lbmsk.io.atomic import atomic_output
from lbmsk.io.storage import CSV_SUFFIXES, STORAGE_SUFFIXES

__all__ = ["write_storage"]

# Keys write_storage sets itself; a caller's header may not carry them.
_RESERVED_KEYS = ("name", "version", "nrows", "ncolumns", "indegrees", "datatype", "endheader")
_KEY = re.compile(r"^[^\s=]+$")


def write_storage(
    path: str | os.PathLike[str],
    time: np.ndarray | Sequence[float],
    column_names: Sequence[str],
    data: np.ndarray | Sequence[Sequence[float]],
    *,
    name: str = "lbmsk",
    in_degrees: bool = False,
    header: Mapping[str, Any] | None = None,
    comments: Sequence[str] = (),
) -> None:
    """Write a table atomically as Storage v1 (``.sto``/``.mot``) or CSV (``.csv``) + JSON sidecar.

    ``time`` in s, shape (n,), finite and strictly increasing; ``data`` shape (n, len(column_names)),
    finite, in the units ``in_degrees`` states. ``header``: key -> value (text, number, bool, None).

    * Storage v1 gets the name line, ``version=1``, ``nRows``, ``nColumns`` (time included, as
      OpenSim counts), ``inDegrees``, one ``key=value`` line per ``header`` item and one line per
      comment, ``endheader``, then tab-separated labels and rows. Values are written so that
      OpenSim's parser reads them back (:func:`lbmsk.io.tables.sto_header_value`: an ``=`` inside
      a value is written ``:``), so every header line holds at most one ``=``.
    * CSV gets one header row (``time`` and the columns) and comma-separated rows, nothing else, so
      that ``pandas.read_csv(path)`` loads it with no options; ``name``, ``inDegrees``, the
      ``header`` items (numbers as JSON numbers) and ``comments`` go to the sidecar
      ``<stem>.json`` (:mod:`lbmsk.io.tables`), written once the table is complete and before it
      appears (a failure leaves neither).

    Numbers are written with 15 significant digits (:mod:`lbmsk.io.number_format`): every value
    reads back within 1e-14 relative, ``-0.0`` as ``0``. Parent folders are created; on any failure
    no file (and no temporary file) is left and an existing file is kept.
    Raises :class:`~lbmsk.errors.MotionFileError` for bad arguments or an unknown extension.
    """
    # deferred for start-up: lbmsk.io.tables 2 ms
    from lbmsk.io.tables import sto_header_value, write_sidecar

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in STORAGE_SUFFIXES + CSV_SUFFIXES:
        raise MotionFileError(path, f"unknown file extension '{path.suffix}' (expected .sto, .mot or .csv)")
    times, names, values = _check_table(path, time, column_names, data)
    items = _check_header(path, header or {})
    notes = _check_comments(path, comments)
    if not isinstance(name, str) or not name.strip() or any(c in name for c in "=\r\n") or name != name.strip():
        raise MotionFileError(path, f"name {name!r} must be one line of text without '=' or surrounding spaces")
    units = "yes" if in_degrees else "no"
    if suffix in CSV_SUFFIXES:
        head = [",".join(("time", *names))]
        separator = ","
    else:
        head = [name, "version=1", f"nRows={times.size}", f"nColumns={len(names) + 1}", f"inDegrees={units}"]
        head += [f"{key}={sto_header_value(value)}" for key, value in items]
        head += list(notes)
        head.append("endheader")
        head.append("\t".join(("time", *names)))
        separator = "\t"
    try:
        body = _format_body(times, values, separator)
        with atomic_output(path, "wb") as stream:
            stream.write(("\n".join(head) + "\n").encode("utf-8"))
            stream.write(body)
            if suffix in CSV_SUFFIXES:  # once the table is complete, before it appears
                metadata: dict[str, Any] = {"name": name, "inDegrees": bool(in_degrees)}
                metadata.update(items)
                if notes:
                    metadata["comments"] = list(notes)
                write_sidecar(path, metadata)
    except OSError as exc:
        raise MotionFileError(path, f"cannot write file: {exc.strerror or exc}") from exc


def _format_body(times: np.ndarray, values: np.ndarray, separator: str) -> bytes:
    """The data rows: 15 significant digits (fast, :mod:`lbmsk.io.number_format`), unless two times
    would then read back equal; such a table is written in Python's shortest exact form instead."""
    # deferred for start-up: lbmsk.io.number_format 8 ms
    from lbmsk.io.number_format import format_table

    table = np.column_stack([times, values])
    gaps = np.diff(times)
    if times.size > 1 and not np.all(gaps > 1e-13 * np.maximum(np.abs(times[1:]), np.abs(times[:-1]))):
        stamps = format_table(times[:, None]).split(b"\n")[:-1]
        if any(a == b for a, b in zip(stamps, stamps[1:])):
            return "".join(separator.join(map(repr, row)) + "\n" for row in (table + 0.0).tolist()).encode("ascii")
    return format_table(table, separator=separator)


def _check_table(
    path: Path, time: object, column_names: Sequence[str], data: object
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    try:
        times = np.asarray(time, dtype=np.float64)
        values = np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MotionFileError(path, f"time and data must be numeric arrays ({exc})") from None
    if times.ndim != 1 or times.size == 0:
        raise MotionFileError(path, f"time must be a non-empty 1-D array, got shape {times.shape}")
    if isinstance(column_names, str):
        raise MotionFileError(path, "column_names must be a sequence of names, not one string")
    names = tuple(column_names)
    if values.shape != (times.size, len(names)):
        raise MotionFileError(
            path, f"data has shape {values.shape} but time and column_names need ({times.size}, {len(names)})"
        )
    seen: set[str] = set()
    for label in names:
        if not isinstance(label, str) or not label or label != label.strip() or any(c in label for c in '\t\r\n,"'):
            raise MotionFileError(path, "column names must be non-empty, without tabs, commas, quotes or "
                                  "surrounding spaces", column=str(label))
        if label.lower() == "time" or label in seen:
            raise MotionFileError(path, "duplicate column name (time is written first by itself)", column=label)
        seen.add(label)
    if not np.isfinite(times).all():
        raise MotionFileError(path, f"time has a NaN or infinite value at row {int(np.argmin(np.isfinite(times)))}")
    if not np.isfinite(values).all():
        bad = np.argwhere(~np.isfinite(values))
        raise MotionFileError(path, f"NaN or infinite value at row {int(bad[0, 0])}", column=names[int(bad[0, 1])])
    steps = np.flatnonzero(np.diff(times) <= 0.0)
    if steps.size:
        raise MotionFileError(path, f"time must increase strictly (row {int(steps[0]) + 1})")
    return times, names, values


def _check_header(path: Path, header: Mapping[str, Any]) -> list[tuple[str, Any]]:
    items = []
    for key, value in header.items():
        key = str(key)
        if isinstance(value, str):
            value = value.strip()  # reading strips values too
            if any(c in value for c in "\r\n"):
                raise MotionFileError(path, f"header value of '{key}' must be one line")
        if not _KEY.match(key) or key.startswith("#"):
            raise MotionFileError(path, f"header key {key!r} must be one word without '=' or '#'")
        if key.lower() in _RESERVED_KEYS or key.lower() == "comments":
            raise MotionFileError(path, f"header key '{key}' is set by write_storage itself (use its arguments)")
        items.append((key, value))
    return items


def _check_comments(path: Path, comments: Sequence[str]) -> list[str]:
    if isinstance(comments, str):
        comments = [comments]
    notes = []
    for note in comments:
        note = str(note)
        if any(c in note for c in "\r\n"):
            raise MotionFileError(path, f"comment {note[:40]!r} must be one line")
        if "=" in note or note.strip().lower() == "endheader":
            raise MotionFileError(path, f"comment {note[:40]!r} would read back as header data ('=' or endheader)")
        notes.append(note.strip())
    return notes
