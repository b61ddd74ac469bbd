"""The :class:`Storage` type: a table of time series as OpenSim Storage (``.sto``/``.mot``) or CSV
files hold it, its column labels (:func:`normalise_label`) and :func:`file_sha256` for provenance.

The file formats are read by :mod:`lbmsk.io.storage_reader` (:func:`~lbmsk.io.storage_reader.read_storage`:
legacy SIMM, Storage v1, STO v3 and CSV headers) and written by :mod:`lbmsk.io.storage_writer`
(:func:`~lbmsk.io.storage_writer.write_storage`: Storage v1, or CSV + JSON sidecar). The first column
is time, in s; values are kept in the file's units (:attr:`Storage.in_degrees` says which).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path

import numpy as np

from lbmsk.errors import ColumnNotFoundError, MotionFileError

__all__ = ["CSV_SUFFIXES", "STORAGE_SUFFIXES", "TIME_LABELS", "Storage", "file_sha256", "normalise_label"]

STORAGE_SUFFIXES = (".sto", ".mot")
CSV_SUFFIXES = (".csv",)
TIME_LABELS = ("time", "t")  # accepted (case-insensitive) as the first column label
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
