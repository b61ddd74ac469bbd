"""Tables that pandas and OpenSim read with no options: CSV + JSON sidecar, OpenSim-safe header values.

Every CSV lbmsk writes holds ONE header row of column labels and then data, so that
``pandas.read_csv(path)`` loads it as it is. What describes the table (provenance, units, options)
goes to a sidecar ``<name>.json`` beside it (``activations.csv`` -> ``activations.json``), a JSON
object whose numbers are numbers, booleans booleans and missing values ``null``. The sidecar is an
output like the CSV: :mod:`lbmsk.io.output_paths` checks it with the CSV, and it carries
``lbmsk_version`` (the mark that lbmsk wrote it and may replace it).

OpenSim's ``.sto`` header reader splits a ``key=value`` line at its LAST ``=``: a value holding
``=`` (``integrator=solve_ivp RK45 rtol=1e-06``) comes back with a wrong key. :func:`sto_header_value`
writes ``=`` inside a value as ``:`` (``rtol:1e-06``); the CSV sidecar keeps the value unchanged.

Public helpers for commands:

* :func:`lbmsk.io.storage_writer.write_storage` -- a time-series table as ``.sto``/``.mot`` (safe header)
  or ``.csv`` (+ sidecar), chosen by the suffix;
* :func:`write_csv` -- any other table (text and number columns) as CSV, with an optional sidecar;
* :func:`sidecar_path`, :func:`write_sidecar`, :func:`read_sidecar`, :func:`sto_header_value`.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk._version import __version__
from lbmsk.errors import MotionFileError
from lbmsk.io.atomic import atomic_write_text

__all__ = ["json_value", "read_sidecar", "sidecar_path", "sto_header_value", "write_csv", "write_sidecar"]

SIDECAR_SUFFIX = ".json"
VERSION_KEY = "lbmsk_version"  # the mark of an lbmsk-written sidecar (lbmsk.io.output_paths)


def sidecar_path(csv_path: str | os.PathLike[str]) -> Path:
    """The JSON sidecar of a CSV table: same folder and stem, ``.json``."""
    return Path(csv_path).with_suffix(SIDECAR_SUFFIX)


def json_value(value: Any) -> Any:
    """A header value as JSON: numbers stay numbers (numpy scalars too; a non-finite float is null,
    which JSON has no number for), bools bools, None null, paths and other objects their text."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (list, tuple)):
        return [json_value(item) for item in value]
    if isinstance(value, Mapping):
        return {str(key): json_value(item) for key, item in value.items()}
    return str(value)


def sto_header_value(value: Any) -> str:
    """One header value as text OpenSim reads back whole: one line, no ``=`` (written ``:``),
    bools ``yes``/``no``, None ``none``, floats in their shortest exact form."""
    if value is None:
        text = "none"
    elif isinstance(value, (bool, np.bool_)):
        text = "yes" if value else "no"
    elif isinstance(value, (float, np.floating)):
        text = repr(float(value))
    elif isinstance(value, (int, np.integer)):
        text = str(int(value))
    else:
        text = str(value)
    return " ".join(text.replace("=", ":").split())  # newlines and tabs become single spaces


def write_sidecar(csv_path: str | os.PathLike[str], metadata: Mapping[str, Any]) -> Path:
    """Write ``<csv stem>.json`` atomically: ``metadata`` as JSON (see :func:`json_value`), with
    ``lbmsk_version`` added when absent. Returns the sidecar's path."""

    document = {VERSION_KEY: __version__}
    document.update({str(key): json_value(value) for key, value in metadata.items()})
    path = sidecar_path(csv_path)
    atomic_write_text(path, json.dumps(document, indent=2, allow_nan=False) + "\n")
    return path


def read_sidecar(csv_path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The sidecar of a CSV written by lbmsk, or None when there is none (or it is some other
    JSON file: one without ``lbmsk_version``). Raises MotionFileError for an unreadable or
    malformed lbmsk sidecar."""
    path = sidecar_path(csv_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise MotionFileError(path, f"cannot read the table's sidecar: {exc}") from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        if VERSION_KEY not in text:
            return None  # not ours
        raise MotionFileError(path, f"sidecar is not valid JSON ({exc.msg})", line=exc.lineno) from None
    if not isinstance(document, dict) or VERSION_KEY not in document:
        return None
    return document


def _cell(value: Any, float_format: str) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            return ""  # pandas reads an empty cell as NaN
        return format(float(value) + 0.0, float_format)  # + 0.0: no "-0"
    if value is None:
        return ""
    return str(value)


def write_csv(path: str | os.PathLike[str], columns: Sequence[str], rows: Sequence[Sequence[Any]], *,
              metadata: Mapping[str, Any] | None = None, float_format: str = ".15g") -> Path:
    """Write a table as CSV atomically: one header row ``columns``, then ``rows`` (text, numbers,
    bools; floats with ``float_format``, NaN and None as empty cells), quoted where needed. With
    ``metadata``, also the sidecar (:func:`write_sidecar`). ``pandas.read_csv(path)`` reads it."""
    columns = [str(column) for column in columns]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for number, row in enumerate(rows):
        cells = [_cell(value, float_format) for value in row]
        if len(cells) != len(columns):
            raise MotionFileError(path, f"row {number} has {len(cells)} cells for {len(columns)} columns")
        writer.writerow(cells)
    if metadata is not None:
        write_sidecar(path, metadata)
    atomic_write_text(path, buffer.getvalue())
    return Path(path)
