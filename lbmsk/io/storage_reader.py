"""Reading time-series files into a :class:`lbmsk.io.storage.Storage`: OpenSim Storage (``.sto``/``.mot``)
in its three header forms, and CSV.

:func:`read_storage` accepts

* legacy SIMM headers: ``name X``, ``datacolumns N``, ``datarows N``, ``range a b``, ``endheader``;
* Storage v1: a name line, ``version=1``, ``nRows=``, ``nColumns=``, ``inDegrees=yes|no``, free text,
  ``endheader``;
* STO v3 (OpenSim 4 ``TimeSeriesTable``): ``key=value`` lines such as ``version=3``,
  ``OpenSimVersion=``, ``DataType=double``, ``inDegrees=``, then ``endheader``. Path-style labels are
  normalised by :func:`lbmsk.io.storage.normalise_label` (``/jointset/hip_r/hip_flexion_r/value`` ->
  ``hip_flexion_r``);
* CSV (``.csv``): optional leading ``# key=value`` or ``# text`` lines, a header row whose first
  cell is ``time`` (or ``t``), then comma-separated rows.

Storage files are whitespace (tab or space) delimited after the header. The first column is time,
in s. Values are returned as written: nothing here converts degrees to radians, the file's unit is
reported in :attr:`Storage.in_degrees`.

Every read error is a :class:`~lbmsk.errors.MotionFileError` with a one-line message naming the
file, the 1-based line number in the file and, where one applies, the column label.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import re
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lbmsk.errors import MotionFileError, StorageFileWarning
from lbmsk.io.storage import CSV_SUFFIXES, TIME_LABELS, Storage, normalise_label

__all__ = ["read_storage", "read_storage_labels"]

# Keys of the legacy SIMM header, written "key value" rather than "key=value".
_LEGACY_KEYS = ("name", "datacolumns", "datarows", "range")
# Header keys that state the number of data rows.
_ROW_COUNT_KEYS = ("nrows", "datarows")
_TRUE_WORDS = ("yes", "true")
_FALSE_WORDS = ("no", "false")
# Storage v1 free text that states the unit when no inDegrees key does.
_UNITS_TEXT = re.compile(r"^angles\s+are\s+in\s+(degrees|radians)\.?$", re.IGNORECASE)
_KEY = re.compile(r"^[^\s=]+$")


@dataclasses.dataclass
class _Header:
    """What the header of a file says, and where its column-label line is (0-based index)."""

    name: str
    items: dict[str, str]
    item_lines: dict[str, int]  # key -> 1-based line number
    comments: list[str]
    label_index: int
    delimiter: str | None  # None: any whitespace; ",": CSV


def read_storage(path: str | os.PathLike[str], in_degrees: bool | None = None) -> Storage:
    """Read an OpenSim Storage file (legacy, v1 or v3 header) or a CSV file into a :class:`Storage`.

    The format follows the extension: ``.csv`` is CSV, anything else a Storage file.
    ``in_degrees``, when given, overrides (and skips checking) what the header says about units.
    Raises :class:`~lbmsk.errors.MotionFileError` (one line naming file, line and column) for:
    a missing or unreadable file; a header cut off before ``endheader``; a missing ``endheader``; no
    column-label line; a first column other than time; empty or duplicate column labels; an
    unknown ``inDegrees`` value or an unsupported ``DataType``; a row with the wrong number of cells;
    a non-numeric, NaN or infinite cell; no data rows; a row count that disagrees with
    time that decreases. Rows that repeat the previous row's time are dropped with a
    :class:`~lbmsk.errors.StorageFileWarning` (OpenSim's CMC/RRA outputs hold such rows). A row count ``nRows``/``datarows`` that disagrees with
    the rows the file holds gives a :class:`~lbmsk.errors.StorageFileWarning` (the rows are read, as
    OpenSim reads them); a short last line is reported as a cut-off (truncated) file. A ``.csv``
    with an lbmsk sidecar (``<stem>.json``, :mod:`lbmsk.io.tables`) takes its name, ``inDegrees``
    and header items from it.
    """
    path = Path(path)
    lines = _read_lines(path)
    if path.suffix.lower() in CSV_SUFFIXES:
        head = _parse_csv_header(path, lines)
        _merge_sidecar(path, head)
    else:
        head = _parse_storage_header(path, lines)
    lower_items = {key.lower(): key for key in head.items}

    def item(key: str) -> tuple[str, int | None] | None:
        original = lower_items.get(key)
        return None if original is None else (head.items[original], head.item_lines[original] or None)

    data_type = item("datatype")
    if data_type is not None and data_type[0].strip().lower() != "double":
        raise MotionFileError(path, f"unsupported DataType={data_type[0]} (only double)", line=data_type[1])

    try:
        stated_units = _header_units(path, item("indegrees"), head.comments)
    except MotionFileError:
        if in_degrees is None:
            raise
        stated_units = None  # an unknown unit word: the override decides
    units = stated_units if in_degrees is None else bool(in_degrees)
    if in_degrees is not None and stated_units is not None and bool(in_degrees) != stated_units:
        indegrees = item("indegrees")
        line = indegrees[1] if indegrees is not None else None
        raise MotionFileError(path, f"in_degrees={bool(in_degrees)} contradicts the file's own statement that angles "
                              f"are in {'degrees' if stated_units else 'radians'} (an override is for files that "
                              "do not state their unit)", line=line)

    label_line = head.label_index + 1
    labels = _split_labels(lines[head.label_index], head.delimiter)
    if not labels or labels[0].lower() not in TIME_LABELS:
        first = labels[0] if labels else None
        raise MotionFileError(path, "the first column label must be 'time'", line=label_line, column=first)
    if "" in labels and head.delimiter is None:
        # repeated tabs between labels (OpenSim's Storage splits on runs of whitespace): dropped when
        # the rows hold one value per remaining label
        first_row = next((line for line in lines[head.label_index + 1:] if line.strip()), "")
        if len(first_row.split()) == len(labels) - labels.count(""):
            labels = [label for label in labels if label]
    for position, label in enumerate(labels):
        if not label:
            raise MotionFileError(path, f"empty column label in position {position + 1}", line=label_line)
    source = tuple(labels[1:])
    names = tuple(normalise_label(label) for label in source)
    seen: dict[str, str] = {}
    for label, name in zip(source, names):
        if name in seen or name.lower() == labels[0].lower():
            also = f" (from labels '{seen[name]}' and '{label}')" if name in seen and seen[name] != label else ""
            raise MotionFileError(path, f"duplicate column name{also}", line=label_line, column=name)
        seen[name] = label

    values = _parse_body(path, lines, head.label_index + 1, labels, head.delimiter)
    n_rows = values.shape[0]
    for key in _ROW_COUNT_KEYS:
        stated = item(key)
        if stated is None:
            continue
        text, line = stated
        written = f"{lower_items[key]}={text.strip()}"
        try:
            expected = int(text.strip())
        except ValueError:
            raise MotionFileError(path, f"{written}: not an integer", line=line) from None
        if expected != n_rows:
            # OpenSim reads the rows that are there, and several of its own example files state a
            # wrong count: read them too, and say so. A cut-off row is caught when parsing the body.
            warnings.warn(f"{path}, line {line}: the header says {written} but the file has {n_rows} data rows; "
                          f"reading the {n_rows} rows", StorageFileWarning, stacklevel=2)
            break

    time = np.ascontiguousarray(values[:, 0])
    steps = np.flatnonzero(np.diff(time) < 0.0)
    if steps.size:
        row = int(steps[0]) + 1
        raise MotionFileError(
            path,
            f"time {float(time[row])!r} s is not after the previous row's {float(time[row - 1])!r} s "
            "(time must increase strictly)",
            line=_row_line(lines, head.label_index + 1, row),
            column=labels[0],
        )
    repeated = np.flatnonzero(np.diff(time) == 0.0) + 1
    if repeated.size:
        # OpenSim's CMC, RRA and forward tools record some instants twice (the same printed time,
        # values equal to ~1e-10): keep the first row of each instant, and say so.
        kept = np.ones(time.size, dtype=bool)
        kept[repeated] = False
        kept_row = np.maximum.accumulate(np.where(kept, np.arange(time.size), 0))
        spread = float(np.max(np.abs(values[repeated, 1:] - values[kept_row[repeated], 1:]), initial=0.0))
        warnings.warn(f"{path}, line {_row_line(lines, head.label_index + 1, int(repeated[0]))}: {repeated.size} row(s) "
                      f"repeat the time of the row before (largest difference in their values {spread:.3g}); "
                      "keeping the first row of each time", StorageFileWarning, stacklevel=2)
        values = values[kept]
        time = np.ascontiguousarray(values[:, 0])
    units_item = item("indegrees")
    return Storage(
        path=path,
        name=head.name,
        column_names=names,
        time=time,
        data=np.ascontiguousarray(values[:, 1:]),
        in_degrees=units,
        units_stated=stated_units,
        units_line=units_item[1] if units_item is not None else None,
        header=dict(head.items),
        source_labels=source,
        comments=tuple(head.comments),
    )


_LABEL_PROBE_BYTES = 1 << 20  # a header longer than 1 MiB is not one read_storage_labels guesses about


def read_storage_labels(path: str | os.PathLike[str]) -> tuple[str, ...] | None:
    """The data column names (normalised, without time) of a Storage or CSV file, from its header
    alone (the first MiB), or None when the header cannot be read that way: a caller deciding what a
    file holds before reading it (``lbmsk batch`` sorting motions from force files) lets
    :func:`read_storage` report what is wrong with such a file."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(_LABEL_PROBE_BYTES + 1)
    except OSError:
        return None
    text = raw[:_LABEL_PROBE_BYTES].decode("utf-8-sig", errors="replace")
    lines = text.splitlines()
    if len(raw) > _LABEL_PROBE_BYTES and lines:
        lines.pop()  # cut mid-line
    if not lines or not text.strip():
        return None
    try:
        if path.suffix.lower() in CSV_SUFFIXES:
            head = _parse_csv_header(path, lines)
        else:
            head = _parse_storage_header(path, lines)
    except MotionFileError:
        return None
    labels = _split_labels(lines[head.label_index], head.delimiter)
    if not labels or labels[0].lower() not in TIME_LABELS:
        return None
    return tuple(normalise_label(label) for label in labels[1:] if label)


def _read_lines(path: Path) -> list[str]:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise MotionFileError(path, "file not found") from None
    except IsADirectoryError:
        raise MotionFileError(path, "is a folder, not a file") from None
    except OSError as exc:
        raise MotionFileError(path, f"cannot read file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")  # older OpenSim/SIMM tools wrote 8-bit free text
    if not text.strip():
        raise MotionFileError(path, "file is empty")
    return text.splitlines()


def _key_value(line: str, legacy: bool) -> tuple[str, str] | None:
    """``key=value`` (or, in legacy files, ``key value`` for a SIMM key) -> (key, value)."""
    if "=" in line:
        key, _, value = line.partition("=")
        key = key.strip()
        if _KEY.match(key):
            return key, value.strip()
        return None
    if legacy:
        parts = line.split(None, 1)
        if len(parts) == 2 and parts[0].lower() in _LEGACY_KEYS:
            return parts[0], parts[1].strip()
    return None


def _looks_numeric(line: str) -> bool:
    parts = line.replace(",", " ").split()
    if not parts:
        return False
    try:
        float(parts[0])
    except ValueError:
        return False
    return True


def _parse_storage_header(path: Path, lines: list[str]) -> _Header:
    first = lines[0].strip()
    legacy = first.split(None, 1)[0].lower() == "name" if first else False
    name: str | None = None
    items: dict[str, str] = {}
    item_lines: dict[str, int] = {}
    comments: list[str] = []
    end: int | None = None
    for index, raw_line in enumerate(lines):
        line = raw_line.strip()
        if line.lower() == "endheader":
            end = index
            break
        if not line:
            continue
        pair = _key_value(line, legacy)
        if pair is not None:
            items[pair[0]] = pair[1]
            item_lines[pair[0]] = index + 1
        elif index == 0:
            name = line  # Storage v1 and some v3 files: the first line is the table's name
        else:
            comments.append(line)
    if end is None:
        # A label line followed by numbers means the header is there but 'endheader' is not;
        # otherwise the file stops inside its header.
        for index, line in enumerate(lines[:-1]):
            parts = line.split()
            if parts and parts[0].lower() in TIME_LABELS and _looks_numeric(lines[index + 1]):
                raise MotionFileError(path, "missing 'endheader' line before the column labels", line=index + 1)
        raise MotionFileError(path, "truncated header: end of file before 'endheader'", line=len(lines))
    label_index = next((i for i in range(end + 1, len(lines)) if lines[i].strip()), None)
    if label_index is None:
        raise MotionFileError(path, "no column-label line after 'endheader'", line=end + 1)
    if _looks_numeric(lines[label_index]):
        raise MotionFileError(
            path, "no column-label line: the line after 'endheader' holds numbers", line=label_index + 1
        )
    if name is None:
        name = items.get("name", path.stem) if legacy else path.stem
    return _Header(name, items, item_lines, comments, label_index, None)


def _parse_csv_header(path: Path, lines: list[str]) -> _Header:
    items: dict[str, str] = {}
    item_lines: dict[str, int] = {}
    comments: list[str] = []
    label_index: int | None = None
    for index, raw_line in enumerate(lines):
        line = raw_line.strip()
        if not line:
            continue
        if line.startswith("#"):
            content = line[1:].strip()
            pair = _key_value(content, legacy=False)
            if pair is not None:
                items[pair[0]] = pair[1]
                item_lines[pair[0]] = index + 1
            elif content:
                comments.append(content)
            continue
        label_index = index
        break
    if label_index is None:
        raise MotionFileError(path, "no column-label line (a header row starting with 'time')", line=len(lines))
    if _looks_numeric(lines[label_index]):
        raise MotionFileError(
            path, "no column-label line: the first row holds numbers, not labels starting with 'time'",
            line=label_index + 1,
        )
    name = next((value for key, value in items.items() if key.lower() == "name"), path.stem)
    return _Header(name, items, item_lines, comments, label_index, ",")


def _merge_sidecar(path: Path, head: _Header) -> None:
    """Header items of a CSV's lbmsk sidecar (as text, the way a Storage header holds them); the
    sidecar's items win over legacy ``# key=value`` lines. Lines of sidecar items are unknown (0)."""
    # deferred for start-up: lbmsk.io.tables 8 ms
    from lbmsk.io.tables import read_sidecar, sto_header_value

    document = read_sidecar(path)
    if document is None:
        return
    for key, value in document.items():
        if key == "comments" and isinstance(value, list):
            head.comments.extend(str(note) for note in value)
            continue
        text = value if isinstance(value, str) else sto_header_value(value) if not isinstance(value, (list, dict)) \
            else json.dumps(value)
        head.items[key] = text
        head.item_lines[key] = 0
    if isinstance(document.get("name"), str):
        head.name = document["name"]


def _header_units(path: Path, stated: tuple[str, int | None] | None, comments: Sequence[str]) -> bool | None:
    if stated is not None:
        word = stated[0].strip().lower()
        if word in _TRUE_WORDS:
            return True
        if word in _FALSE_WORDS:
            return False
        raise MotionFileError(
            path, f"unknown unit inDegrees={stated[0].strip()} (expected yes or no)", line=stated[1]
        )
    for comment in comments:
        match = _UNITS_TEXT.match(comment)
        if match:
            return match.group(1).lower() == "degrees"
    return None


def _split_labels(line: str, delimiter: str | None) -> list[str]:
    if delimiter == ",":
        cells = next(csv.reader([line]))
    elif "\t" in line:
        cells = line.strip().split("\t")  # tab-delimited labels may contain spaces
    else:
        cells = line.split()
    cells = [cell.strip() for cell in cells]
    while cells and not cells[-1]:
        cells.pop()  # trailing delimiters
    return cells


def _parse_body(path: Path, lines: list[str], start: int, labels: Sequence[str], delimiter: str | None) -> np.ndarray:
    """The numeric block below the label line, shape (rows, len(labels)); errors name line and column."""
    body = lines[start:]
    n_rows = len(body) - body.count("")  # rows, unless some line is only spaces (counted below then)
    if n_rows == 0 or not body[-1].strip():
        n_rows = sum(1 for line in body if line.strip())
    if n_rows == 0:
        raise MotionFileError(path, "no data rows after the column labels", line=start)
    # Fast path: numpy's C parser (numpy >= 1.23 loadtxt) also checks every row's cell count. The
    # slow per-line path runs only to word the error precisely, or if the fast one disagrees.
    try:
        values = np.loadtxt(body, dtype=np.float64, delimiter=delimiter, comments=None, ndmin=2)
    except ValueError:
        values = None
    if values is not None and values.shape[0] != n_rows and values.shape[1:] == (len(labels),):
        n_rows = sum(1 for line in body if line.strip())  # whitespace-only lines: count exactly
    if values is None or values.shape != (n_rows, len(labels)):
        values = _parse_body_slowly(path, lines, start, labels, delimiter)
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = (int(i) for i in np.argwhere(bad)[0])
        kind = "NaN" if math.isnan(values[row, col]) else "infinite"
        raise MotionFileError(path, f"{kind} value", line=_row_line(lines, start, row), column=labels[col])
    return values


def _parse_body_slowly(
    path: Path, lines: list[str], start: int, labels: Sequence[str], delimiter: str | None
) -> np.ndarray:
    rows: list[list[float]] = []
    for index in range(start, len(lines)):
        line = lines[index]
        if not line.strip():
            continue
        cells = line.split(delimiter)
        if delimiter is not None:
            cells = [cell.strip() for cell in cells]
        if len(cells) != len(labels):
            last = not any(rest.strip() for rest in lines[index + 1:])
            cut = " (the file ends inside this row: cut off while being written or copied?)" \
                if last and len(cells) < len(labels) else ""
            raise MotionFileError(
                path, f"{len(cells)} cells but {len(labels)} column labels (time included){cut}", line=index + 1
            )
        row = []
        for cell, label in zip(cells, labels):
            try:
                value = float(cell)
            except ValueError:
                problem = f"non-numeric value '{cell}'" if cell else "empty cell"
                raise MotionFileError(path, problem, line=index + 1, column=label) from None
            if not math.isfinite(value):
                kind = "NaN" if math.isnan(value) else "infinite"
                raise MotionFileError(path, f"{kind} value", line=index + 1, column=label)
            row.append(value)
        rows.append(row)
    return np.array(rows, dtype=np.float64).reshape(len(rows), len(labels))


def _row_line(lines: list[str], start: int, row: int) -> int:
    """1-based file line number of data row ``row`` (blank lines are skipped, as when parsing)."""
    seen = -1
    for index in range(start, len(lines)):
        if lines[index].strip():
            seen += 1
            if seen == row:
                return index + 1
    raise IndexError(row)  # pragma: no cover - row comes from the parsed block
