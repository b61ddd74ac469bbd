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
from pathlib import Path

import numpy as np

from lbmsk.errors import MarkerFileError
from lbmsk.io.lab_axes import ground_R_lab
from lbmsk.model.markers import MarkerTrajectories

TRC_DEFAULT_LAB_AXES = "x,y,z"  # OpenSim's convention: the TRC lab frame is already Y up
UNIT_TO_M = {"mm": 1e-3, "millimeters": 1e-3, "cm": 1e-2, "centimeters": 1e-2, "m": 1.0, "meters": 1.0}


def read_trc(path: str | os.PathLike[str], lab_axes: str = TRC_DEFAULT_LAB_AXES,
             units: str | None = None) -> MarkerTrajectories:
    """Read a TRC file. ``lab_axes``: which lab axis each of ground X, Y, Z is (default 'x,y,z', TRC's
    Y-up frame). ``units`` overrides the header's ``Units`` (mm, cm or m). Raises
    :class:`~lbmsk.errors.MarkerFileError` naming the file and line for anything unreadable."""
    path = Path(path)
    rotation = ground_R_lab(lab_axes, "lab_axes")
    try:
        with open(path, encoding="utf-8", errors="replace") as stream:
            lines = stream.read().splitlines()
    except FileNotFoundError:
        raise MarkerFileError(path, "marker file not found") from None
    except OSError as exc:
        raise MarkerFileError(path, f"cannot read marker file ({exc.strerror})") from None
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise MarkerFileError(path, "not a TRC file (the first line must start with 'PathFileType')", line=1)
    keys = lines[1].split("\t")
    values = lines[2].split("\t")
    header = {k.strip(): v.strip() for k, v in zip(keys, values)}
    unit_text = (units or header.get("Units", "")).strip().lower()
    if unit_text not in UNIT_TO_M:
        raise MarkerFileError(path, f"units '{unit_text}' are not mm, cm or m (give them with units=)", line=3,
                              column="Units")
    scale = UNIT_TO_M[unit_text]
    labels = _labels(path, lines[3])
    n_markers = len(labels)
    stated = header.get("NumMarkers")
    if stated is not None and stated.isdigit() and int(stated) != n_markers:
        raise MarkerFileError(path, f"NumMarkers is {stated} but line 4 names {n_markers} markers", line=3,
                              column="NumMarkers")
    width = 2 + 3 * n_markers
    times: list[float] = []
    rows: list[list[float]] = []
    for number, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = line.rstrip("\r\n").split("\t")
        # Exporters drop trailing empty cells (markers missing at the end of a row): pad those only.
        while len(cells) > width and cells[-1].strip() == "":
            cells.pop()
        # a shorter row may only drop whole trailing markers (missing at the end of the row)
        if len(cells) > width or len(cells) < 2 or (len(cells) - 2) % 3:
            raise MarkerFileError(path, f"{len(cells)} cells where the header's {n_markers} markers need {width} "
                                  "(frame, time, x y z per marker)", line=number)
        cells = cells + [""] * (width - len(cells))
        try:
            time = float(cells[1])
        except ValueError:
            raise MarkerFileError(path, f"time '{cells[1]}' is not a number", line=number, column="Time") from None
        if not math.isfinite(time):
            raise MarkerFileError(path, f"time '{cells[1]}' is not finite", line=number, column="Time")
        row = []
        for k, cell in enumerate(cells[2:]):
            text = cell.strip()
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


def _labels(path: Path, line: str) -> list[str]:
    cells = line.split("\t")
    if len(cells) < 3 or cells[0].strip().lower() != "frame#" or cells[1].strip().lower() != "time":
        raise MarkerFileError(path, "line 4 must start with 'Frame#' and 'Time' followed by the marker names", line=4)
    labels = [cell.strip() for cell in cells[2:] if cell.strip()]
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
