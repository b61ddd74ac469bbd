"""Marker trajectories: what a TRC or C3D reader returns, in metres, in lbmsk's ground frame.

The readers (:mod:`lbmsk.io.trc`, :mod:`lbmsk.io.c3d`) convert the file's units (mm, cm, m) to m
and rotate the lab frame into lbmsk's ground (Y up, X forward; decision 1) with an explicit
``ground_R_lab`` rotation, never a guessed one. A missing sample (empty TRC cell, C3D residual < 0
or a gap) is NaN in all three components.
"""

from __future__ import annotations

from pathlib import Path

from lbmsk.errors import MarkerFileError
from lbmsk.io.lab_axes import ground_R_lab
from lbmsk.model.markers import MarkerTrajectories

MARKER_SUFFIXES = (".trc", ".c3d")


def is_marker_file(path: str | Path) -> bool:
    """True for a marker trajectory file (.trc, .c3d) rather than a coordinate file."""
    return Path(path).suffix.lower() in MARKER_SUFFIXES


def read_marker_file(path: str | Path, lab_axes: str | None = None, units: str | None = None) -> MarkerTrajectories:
    """Read a .trc or .c3d marker file by its suffix. ``lab_axes`` (see :data:`lbmsk.conventions.LAB_AXES_HELP`) names
    the lab frame: TRC defaults to Y up ('x,y,z', OpenSim's convention); C3D to what
    :mod:`lbmsk.io.c3d` reads from its header (an explicit spec wins). ``units`` (mm, cm or m) overrides a
    TRC header's ``Units``; a C3D file states its own (POINT:UNITS)."""

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".trc":
        # deferred for start-up: lbmsk.io.trc 2 ms
        from lbmsk.io.trc import TRC_DEFAULT_LAB_AXES, read_trc

        return read_trc(path, lab_axes or TRC_DEFAULT_LAB_AXES, units)
    if suffix == ".c3d":
        import importlib

        if units is not None:
            raise MarkerFileError(path, f"units '{units}': a C3D file states its own units (POINT:UNITS); the "
                                  "override is for TRC files")

        # imported by name, lazily: the C3D reader (and ezc3d) are needed only for C3D files
        try:
            c3d = importlib.import_module("lbmsk.io.c3d")
        except ModuleNotFoundError as exc:
            raise MarkerFileError(path, f"C3D files need lbmsk.io.c3d and ezc3d ({exc})") from None
        return c3d.read_c3d_markers(path, None if lab_axes is None else ground_R_lab(lab_axes, "--lab-axes"))
    raise MarkerFileError(path, f"unknown marker file extension '{path.suffix}' (expected .trc or .c3d)")
