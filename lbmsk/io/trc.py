"""OpenSim TRC marker files -> :class:`~lbmsk.io.markers.MarkerTrajectories` (m, lbmsk ground).

Layout (OpenSim's ``PathFileType 4``): line 1 ``PathFileType``; line 2 the names of line 3's values
(``DataRate CameraRate NumFrames NumMarkers Units ...``); line 4 ``Frame# Time`` and one label per
marker (each followed by two empty tab cells); line 5 the ``X1 Y1 Z1 ...`` sub-labels; then one
row per frame: frame number, time (s), x y z per marker. ``Units`` (mm, cm or m) is read from the
header and converted to m. An empty cell or ``NaN`` is a missing sample: the marker's three
components are NaN in that frame. A row whose number of cells does not match the header is an error
naming the file and line (a trailing row may omit the empty cells of markers missing at the end).

TRC is OpenSim's format, so its lab frame is taken as Y up by default: ``lab_axes='x,y,z'`` maps the
lab axes unchanged onto lbmsk's ground (X forward, Y up, Z right). A lab whose TRC files are Z up
gives the mapping explicitly (see :data:`lbmsk.io.markers.LAB_AXES_HELP`); nothing is guessed.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from pathlib import Path

import numpy as np

from lbmsk.errors import MarkerFileError, StorageFileWarning
from lbmsk.io.lab_axes import ground_R_lab
from lbmsk.model.markers import MarkerTrajectories

TRC_DEFAULT_LAB_AXES = "x,y,z"  # OpenSim's convention: the TRC lab frame is already Y up
UNIT_TO_M = {"mm": 1e-3, "millimeters": 1e-3, "cm": 1e-2, "centimeters": 1e-2, "m": 1.0, "meters": 1.0}
UNITS_HINT = "give the units with --marker-units on the command line, units= in read_trc"
_SEPARATORS = re.compile(r"[\t ]+")


def read_trc(path: str | os.PathLike[str], lab_axes: str = TRC_DEFAULT_LAB_AXES,
             units: str | None = None) -> MarkerTrajectories:
    """Read a TRC file. ``lab_axes``: which lab axis each of ground X, Y, Z is (default 'x,y,z', TRC's
    Y-up frame). ``units`` overrides the header's ``Units`` (mm, cm or m). Raises
    :class:`~lbmsk.errors.MarkerFileError` naming the file and line for anything unreadable.

    As tolerant as OpenSim's reader (TRCFileAdapter): lines 2 and 3 are split on runs of tabs or
    spaces, line 4's empty cells are ignored, CRLF line ends and trailing separators are accepted.
    A data row is split on tabs (an empty cell is a missing sample); a row without tabs, or one whose
    tab cells are too many but whose whitespace-separated values are exactly the header's, is split on
    runs of whitespace. A ``NumFrames`` other than the rows read, a ``NumMarkers`` other than the names
    on line 4 (trailing names missing: named ``Marker<k>``) are :class:`~lbmsk.errors.StorageFileWarning`."""
    path = Path(path)
    rotation = ground_R_lab(lab_axes, "lab_axes")
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as stream:
            lines = stream.read().splitlines()
    except FileNotFoundError:
        raise MarkerFileError(path, "marker file not found") from None
    except IsADirectoryError:
        raise MarkerFileError(path, "is a folder, not a marker file") from None
    except OSError as exc:
        raise MarkerFileError(path, f"cannot read marker file ({exc.strerror})") from None
    if not lines or not lines[0].lstrip().startswith("PathFileType"):
        raise MarkerFileError(path, "not a TRC file (the first line must start with 'PathFileType')", line=1)
    if len(lines) < 5:
        raise MarkerFileError(path, f"the TRC header needs 5 lines (file ends at line {len(lines)})", line=len(lines))
    keys, values = _SEPARATORS.split(lines[1].strip()), _SEPARATORS.split(lines[2].strip())
    header = {k.lower(): v for k, v in zip(keys, values)}
    if units is None:
        if "units" not in header:
            where = ("line 2 has no 'Units' key" if "units" not in (k.lower() for k in keys) else
                     f"line 3 holds {len(values)} values for line 2's {len(keys)} keys, none for 'Units'")
            raise MarkerFileError(path, f"{where} ({UNITS_HINT})", line=3, column="Units")
        unit_text = header["units"].strip()
        if unit_text.lower() not in UNIT_TO_M:
            counts = (f"; line 3 holds {len(values)} values for line 2's {len(keys)} keys, so they may be misaligned"
                      if len(values) != len(keys) else "")
            raise MarkerFileError(path, f"Units '{unit_text}' is not mm, cm or m{counts} ({UNITS_HINT})", line=3,
                                  column="Units")
    else:
        unit_text = units.strip()
        if unit_text.lower() not in UNIT_TO_M:
            raise MarkerFileError(path, f"units '{units}' given are not mm, cm or m")
    scale = UNIT_TO_M[unit_text.lower()]
    labels = _labels(path, lines[3])
    stated = header.get("nummarkers")
    if stated is not None and stated.isdigit() and int(stated) != len(labels):
        if int(stated) > len(labels):
            # trailing names missing (OpenSim refuses the file): the columns are kept under a made-up name
            added = [f"Marker{k + 1}" for k in range(len(labels), int(stated))]
            warnings.warn(f"{path}, line 4: NumMarkers is {stated} but line 4 names {len(labels)} markers; "
                          f"the last {len(added)} are read as {', '.join(added[:3])}{' ...' if len(added) > 3 else ''}",
                          StorageFileWarning, stacklevel=2)
            labels += added
        else:
            warnings.warn(f"{path}, line 3: NumMarkers is {stated} but line 4 names {len(labels)} markers; "
                          f"reading {len(labels)}", StorageFileWarning, stacklevel=2)
    n_markers = len(labels)
    width = 2 + 3 * n_markers
    times: list[float] = []
    rows: list[list[float]] = []
    for number, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = _cells(path, line, width, n_markers, number)
        try:
            time = float(cells[1])
        except ValueError:
            raise MarkerFileError(path, f"time '{cells[1]}' is not a number", line=number, column="Time") from None
        if not math.isfinite(time):
            raise MarkerFileError(path, f"time '{cells[1]}' is not finite", line=number, column="Time")
        row = []
        for k, text in enumerate(cells[2:]):
            if text == "" or text.lower() == "nan":
                row.append(math.nan)
                continue
            try:
                row.append(float(text))
            except ValueError:
                raise MarkerFileError(path, f"'{text}' is not a number", line=number,
                                      column=f"{labels[k // 3]} {'XYZ'[k % 3]}") from None
        times.append(time)
        rows.append(row)
    if not rows:
        raise MarkerFileError(path, "no frames after the header", line=len(lines))
    frames = header.get("numframes")
    if frames is not None and frames.isdigit() and int(frames) != len(rows):
        warnings.warn(f"{path}, line 3: NumFrames is {frames} but the file holds {len(rows)} frames; "
                      f"reading the {len(rows)}", StorageFileWarning, stacklevel=2)
    lab = np.array(rows, dtype=float).reshape(len(rows), n_markers, 3) * scale
    # a marker is missing as a whole: one NaN component makes all three NaN
    lab[np.isnan(lab).any(axis=2)] = np.nan
    time_array = np.array(times)
    back = np.flatnonzero(np.diff(time_array) <= 0.0)
    if back.size:
        raise MarkerFileError(path, f"time {time_array[back[0] + 1]:g} s is not after {time_array[back[0]]:g} s",
                              line=_data_line(lines, int(back[0]) + 1), column="Time")
    ground = lab @ rotation.T
    return MarkerTrajectories(time_array, tuple(labels), ground, None, path)


def _cells(path: Path, line: str, width: int, n_markers: int, number: int) -> list[str]:
    """The ``width`` cells of one data row (stripped; '' for a missing sample)."""
    if "\t" in line:
        cells = [cell.strip() for cell in line.split("\t")]
        # exporters end rows with a separator, or drop the empty cells of markers missing at the end
        while len(cells) > width and cells[-1] == "":
            cells.pop()
        if len(cells) > width:
            spaced = _SEPARATORS.split(line.strip())
            if len(spaced) == width:  # repeated tabs as one separator, every sample present
                cells = spaced
    else:
        cells = _SEPARATORS.split(line.strip())
    # a shorter row may only drop whole trailing markers (missing at the end of the row)
    if len(cells) > width or len(cells) < 2 or (len(cells) - 2) % 3:
        raise MarkerFileError(path, f"{len(cells)} cells where the header's {n_markers} markers need {width} "
                              "(frame, time, x y z per marker)", line=number)
    return cells + [""] * (width - len(cells))


def _labels(path: Path, line: str) -> list[str]:
    cells = [cell.strip() for cell in (line.split("\t") if "\t" in line else _SEPARATORS.split(line.strip()))]
    cells = [cell for cell in cells if cell]
    if len(cells) < 2 or cells[0].lower() != "frame#" or cells[1].lower() != "time":
        raise MarkerFileError(path, "line 4 must start with 'Frame#' and 'Time' followed by the marker names", line=4)
    labels = cells[2:]
    if not labels:
        raise MarkerFileError(path, "no marker names on line 4", line=4)
    seen: set[str] = set()
    for label in labels:
        if label in seen:
            raise MarkerFileError(path, f"marker '{label}' is named twice", line=4)
        seen.add(label)
    return labels


def _data_line(lines: list[str], row: int) -> int:
    count = -1
    for number, line in enumerate(lines[5:], start=6):
        if line.strip():
            count += 1
            if count == row:
                return number
    return len(lines)


def write_trc(path: str | os.PathLike[str], markers: MarkerTrajectories, units: str = "mm",
              lab_axes: str = TRC_DEFAULT_LAB_AXES) -> None:
    """Write marker trajectories as a TRC file (missing samples as empty cells), atomically.
    ``lab_axes`` as for :func:`read_trc`: the file's lab frame, so that reading it back round-trips."""
    # deferred for start-up: lbmsk.io.atomic 7 ms
    from lbmsk.io.atomic import atomic_output

    if units not in ("mm", "cm", "m"):
        raise MarkerFileError(path, f"units '{units}' are not mm, cm or m")
    rotation = ground_R_lab(lab_axes, "lab_axes")
    lab = markers.ground_p_markers @ rotation / UNIT_TO_M[units]  # R^T applied row-wise
    n, m = markers.n_frames, len(markers.labels)
    rate = 1.0 / float(np.median(np.diff(markers.time))) if n > 1 else 0.0
    head = [f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
            f"{rate:g}\t{rate:g}\t{n}\t{m}\t{units}\t{rate:g}\t1\t{n}",
            "Frame#\tTime\t" + "\t".join(f"{label}\t\t" for label in markers.labels),
            "\t\t" + "\t".join(f"X{k + 1}\tY{k + 1}\tZ{k + 1}" for k in range(m)),
            ""]
    body = []
    for i in range(n):
        cells = [str(i + 1), repr(float(markers.time[i]))]
        for k in range(m):
            p = lab[i, k]
            cells.extend([""] * 3 if np.isnan(p).any() else [repr(float(x)) for x in p])
        body.append("\t".join(cells))
    with atomic_output(Path(path), "w", newline="\n") as stream:
        stream.write("\n".join(head + body) + "\n")
