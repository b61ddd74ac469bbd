"""Time-series files: OpenSim Storage (``.sto``/``.mot``) in its three header forms, and CSV.

Reading (:func:`read_storage`) accepts

* legacy SIMM headers: ``name X``, ``datacolumns N``, ``datarows N``, ``range a b``, ``endheader``;
* Storage v1: a name line, ``version=1``, ``nRows=``, ``nColumns=``, ``inDegrees=yes|no``, free text,
  ``endheader``;
* STO v3 (OpenSim 4 ``TimeSeriesTable``): ``key=value`` lines such as ``version=3``,
  ``OpenSimVersion=``, ``DataType=double``, ``inDegrees=``, then ``endheader``. Path-style labels are
  normalised by :func:`normalise_label` (``/jointset/hip_r/hip_flexion_r/value`` -> ``hip_flexion_r``);
* CSV (``.csv``): optional leading ``# key=value`` or ``# text`` lines, a header row whose first
  cell is ``time`` (or ``t``), then comma-separated rows.

Storage files are whitespace (tab or space) delimited after the header. The first column is time,
in s. Values are returned as written: nothing here converts degrees to radians, the file's unit is
reported in :attr:`Storage.in_degrees`.

Every read error is a :class:`~lbmsk.errors.MotionFileError` with a one-line message naming the
file, the 1-based line number in the file and, where one applies, the column label.

Writing (:func:`write_storage`) produces Storage v1 (``.sto``/``.mot``) or CSV + JSON sidecar
(:mod:`lbmsk.io.tables`), atomically, with 15 significant digits (:mod:`lbmsk.io.number_format`):
``read_storage`` gives back every float within 1e-14 relative.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk.io.atomic import atomic_output, atomic_write_text
from lbmsk.errors import ColumnNotFoundError, MotionFileError, StorageFileWarning

__all__ = [
    "Storage",
    "atomic_output",
    "atomic_write_text",
    "file_sha256",
    "normalise_label",
    "read_storage",
    "write_storage",
]

STORAGE_SUFFIXES = (".sto", ".mot")
CSV_SUFFIXES = (".csv",)
TIME_LABELS = ("time", "t")  # accepted (case-insensitive) as the first column label

# Keys of the legacy SIMM header, written "key value" rather than "key=value".
_LEGACY_KEYS = ("name", "datacolumns", "datarows", "range")
# Header keys that state the number of data rows.
_ROW_COUNT_KEYS = ("nrows", "datarows")
# Keys write_storage sets itself; a caller's header may not carry them.
_RESERVED_KEYS = ("name", "version", "nrows", "ncolumns", "indegrees", "datatype", "endheader")
_TRUE_WORDS = ("yes", "true")
_FALSE_WORDS = ("no", "false")
# Storage v1 free text that states the unit when no inDegrees key does.
_UNITS_TEXT = re.compile(r"^angles\s+are\s+in\s+(degrees|radians)\.?$", re.IGNORECASE)
_KEY = re.compile(r"^[^\s=]+$")
_MAX_LISTED_COLUMNS = 12


@dataclasses.dataclass(eq=False)
class Storage:
    """A table of time series read from, or to be written to, a storage file.

    ``time`` is in s, shape (n,), strictly increasing. ``data`` has shape (n, len(column_names)),
    float64, in the file's units (angles in degrees when ``in_degrees`` is True). ``column_names``
    exclude time; ``source_labels`` are the same columns' labels exactly as in the file (they differ
    from ``column_names`` only for normalised STO v3 path labels). ``header`` holds every
    ``key=value`` (or legacy ``key value``) header line, ``comments`` the other header text lines.
    """

    path: Path | None
    name: str
    column_names: tuple[str, ...]
    time: np.ndarray
    data: np.ndarray
    in_degrees: bool | None = None
    header: dict[str, str] = dataclasses.field(default_factory=dict)
    source_labels: tuple[str, ...] = ()
    comments: tuple[str, ...] = ()
    units_stated: bool | None = None  # what the file itself says of angles (True: degrees), None: nothing
    units_line: int | None = None  # the header line that says it (1-based), when it is an inDegrees line

    def __post_init__(self) -> None:
        self.column_names = tuple(self.column_names)
        self.source_labels = tuple(self.source_labels) or self.column_names
        self.time = np.asarray(self.time, dtype=np.float64)
        self.data = np.asarray(self.data, dtype=np.float64)
        expected = (self.time.shape[0] if self.time.ndim == 1 else -1, len(self.column_names))
        if self.time.ndim != 1 or self.data.shape != expected or len(self.source_labels) != len(self.column_names):
            raise MotionFileError(
                self._where,
                f"inconsistent storage: time {self.time.shape}, data {self.data.shape}, "
                f"{len(self.column_names)} column names, {len(self.source_labels)} source labels",
            )

    @property
    def _where(self) -> object:
        return self.path if self.path is not None else f"storage '{self.name}'"

    @property
    def n_rows(self) -> int:
        return int(self.time.shape[0])

    def index(self, name: str) -> int:
        """Index into ``column_names`` of a column given by its name or its source label."""
        for labels in (self.column_names, self.source_labels):
            if name in labels:
                return labels.index(name)
        listed = ", ".join(self.column_names[:_MAX_LISTED_COLUMNS])
        if len(self.column_names) > _MAX_LISTED_COLUMNS:
            listed += f", ... ({len(self.column_names)} in all)"
        raise ColumnNotFoundError(self._where, f"no such column (columns: {listed or 'none'})", column=name)

    def column(self, name: str) -> np.ndarray:
        """One column's values, shape (n,); ``"time"`` gives :attr:`time`. Raises ColumnNotFoundError."""
        if name.lower() == "time" and name not in self.column_names:
            return self.time
        return self.data[:, self.index(name)]


def normalise_label(label: str) -> str:
    """Short name of an STO v3 path-style column label; other labels are returned unchanged.

    ``/jointset/hip_r/hip_flexion_r/value`` -> ``hip_flexion_r``;
    ``/jointset/hip_r/hip_flexion_r/speed`` -> ``hip_flexion_r_speed``;
    other paths of three or more components join the last two (``/forceset/soleus_r/activation`` ->
    ``soleus_r_activation``); shorter paths keep the last one (``/forceset/soleus_r`` -> ``soleus_r``).
    """
    if not label.startswith("/"):
        return label
    parts = [part for part in label.split("/") if part]
    if not parts:
        return label
    if len(parts) >= 2 and parts[-1] == "value":
        return parts[-2]
    if len(parts) >= 3:
        return f"{parts[-2]}_{parts[-1]}"
    return parts[-1]


# ----------------------------------------------------------------------------------------- reading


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

    def item(key: str) -> tuple[str, int] | None:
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
        line = item("indegrees")[1] if item("indegrees") is not None else None
        raise MotionFileError(path, f"in_degrees={bool(in_degrees)} contradicts the file's own statement that angles "
                              f"are in {'degrees' if stated_units else 'radians'} (an override is for files that "
                              "do not state their unit)", line=line)

    label_line = head.label_index + 1
    labels = _split_labels(lines[head.label_index], head.delimiter)
    if not labels or labels[0].lower() not in TIME_LABELS:
        first = labels[0] if labels else None
        raise MotionFileError(path, "the first column label must be 'time'", line=label_line, column=first)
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
        first = np.maximum.accumulate(np.where(kept, np.arange(time.size), 0))
        spread = float(np.max(np.abs(values[repeated, 1:] - values[first[repeated], 1:]), initial=0.0))
        warnings.warn(f"{path}, line {_row_line(lines, head.label_index + 1, int(repeated[0]))}: {repeated.size} row(s) "
                      f"repeat the time of the row before (largest difference in their values {spread:.3g}); "
                      "keeping the first row of each time", StorageFileWarning, stacklevel=2)
        values = values[kept]
        time = np.ascontiguousarray(values[:, 0])
    return Storage(
        path=path,
        name=head.name,
        column_names=names,
        time=time,
        data=np.ascontiguousarray(values[:, 1:]),
        in_degrees=units,
        units_stated=stated_units,
        units_line=item("indegrees")[1] if item("indegrees") is not None else None,
        header=dict(head.items),
        source_labels=source,
        comments=tuple(head.comments),
    )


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


def _header_units(path: Path, stated: tuple[str, int] | None, comments: Sequence[str]) -> bool | None:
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


# ----------------------------------------------------------------------------------------- writing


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


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes (for provenance headers). Raises MotionFileError if unreadable."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as stream:
            for chunk in iter(lambda: stream.read(1 << 20), b""):
                digest.update(chunk)
    except OSError as exc:
        raise MotionFileError(path, f"cannot read file: {exc.strerror or exc}") from None
    return digest.hexdigest()
