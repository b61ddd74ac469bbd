"""The columns of a motion file lbmsk writes (IK, tracking): the 20 coordinates in model order (angles in
degrees, translations in m) and, when the motion carries them, the lumbar angles (degrees) under
OpenSim's names, so that ``lbmsk id --upper-body`` reads them back as ``Motion.lumbar``."""

from __future__ import annotations

import numpy as np

from lbmsk.errors import ArgumentError
from lbmsk.model.coordinates import COORDINATE_NAMES, COORDINATES
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES

__all__ = ["motion_table"]


def motion_table(q: np.ndarray, lumbar: np.ndarray | None = None) -> tuple[list[str], np.ndarray]:
    """(column labels, values) for q (n, 20; m, rad) and the optional lumbar angles (n, 3; rad): rotations
    in degrees (the file boundary), translations in m."""
    values = np.array(q, dtype=float)
    rotational = np.array([not c.translational for c in COORDINATES])
    values[:, rotational] = np.degrees(values[:, rotational])
    labels = list(COORDINATE_NAMES)
    if lumbar is None:
        return labels, values
    lumbar = np.asarray(lumbar, dtype=float)
    if lumbar.shape != (values.shape[0], len(LUMBAR_COORDINATE_NAMES)):
        raise ArgumentError("lumbar", f"has shape {lumbar.shape}, expected ({values.shape[0]}, {len(LUMBAR_COORDINATE_NAMES)}) (rad)")
    return labels + list(LUMBAR_COORDINATE_NAMES), np.hstack([values, np.degrees(lumbar)])
