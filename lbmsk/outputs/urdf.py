"""Writing a subject's URDF (:func:`lbmsk.codegen.urdf.urdf_string`) to a file."""

from __future__ import annotations

from pathlib import Path

from lbmsk.codegen.urdf import urdf_string
from lbmsk.io.atomic import atomic_write_text
from lbmsk.model.multibody import Model


def write_urdf(model: Model, path: str | Path) -> Path:
    """Write the URDF of a model atomically; returns the path."""
    path = Path(path)
    atomic_write_text(path, urdf_string(model))
    return path
