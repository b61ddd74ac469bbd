"""Where the packaged tables (``data/``) and URDF templates (``urdf_templates/``) live.

In an installed wheel they are copied into the package (``lbmsk/_data``, ``lbmsk/_urdf_templates``);
in a source checkout they are the top-level folders of the repository.
"""

from __future__ import annotations

import csv
import functools
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from lbmsk.errors import DataFileError, LbmskError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

_PACKAGE_DIR = Path(__file__).resolve().parent


def _resource_dir(installed: str, source: str) -> Path:
    candidate = _PACKAGE_DIR / installed
    if candidate.is_dir():
        return candidate
    return _PACKAGE_DIR.parent / source


def data_dir() -> Path:
    return _resource_dir("_data", "data")


def templates_dir() -> Path:
    return _resource_dir("_urdf_templates", "urdf_templates")


@functools.cache
def read_table(name: str) -> tuple[dict[str, str], ...]:
    """Rows of ``data/<name>`` as dicts of strings (loaded once, cached; do not mutate)."""
    path = data_dir() / name
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = tuple(csv.DictReader(handle))
    except OSError as exc:
        raise DataFileError(f"{path}: cannot read packaged table ({exc.strerror})") from None
    if not rows:
        raise DataFileError(f"{path}: packaged table is empty")
    return rows


def parse_float(row: dict[str, str], column: str, table: str) -> float:
    """The float in ``row[column]``, or a DataFileError naming the table, row and column."""
    text = (row.get(column) or "").strip()
    try:
        return float(text)
    except ValueError:
        raise DataFileError(f"data/{table}: column '{column}' has no number ({text!r}) in row {dict(list(row.items())[:3])}") from None


@functools.cache
def constants() -> dict[str, float]:
    """The scalar model constants of ``data/constants.csv`` by name (SI units, see its unit column)."""
    return {row["name"]: parse_float(row, "value", "constants.csv") for row in read_table("constants.csv")}


def read_toml_table(path: str | Path, what: str, table: str | None = None,
                    error: Callable[[str], LbmskError] = LbmskError) -> dict[str, Any]:
    """A TOML file's ``[table]`` (or its top level when it has none) as a dict; every failure is
    ``error`` with a one-line message naming the file and ``what`` it is (e.g. "subject file")."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            document = tomllib.load(handle)
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
    found = document.get(table, document) if table else document
    if not isinstance(found, Mapping):
        raise error(f"{path}: '{table}' must be a table")
    return dict(found)
