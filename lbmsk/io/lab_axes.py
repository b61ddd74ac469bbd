"""The lab frame of a marker or force-plate file, as a rotation into lbmsk's ground (Y up, X forward;
decision 1): an explicit axis spec such as ``'y,z,x'``, never a guessed one.
"""

from __future__ import annotations

import numpy as np

from lbmsk.conventions import LAB_AXES_HELP
from lbmsk.errors import ArgumentError

__all__ = ["ground_R_lab"]


def ground_R_lab(spec: str, argument: str = "lab_axes") -> np.ndarray:
    """Rotation matrix taking lab-frame vectors to lbmsk's ground from an axis spec such as 'y,z,x'.

    Row i of the result is the lab axis that ground axis i (X, Y, Z) is: ``ground_v = R @ lab_v``.
    The spec must name a proper rotation (a right-handed permutation of the lab axes with signs);
    a reflection is refused because it would mirror the subject (left limb becomes right).
    """
    parts = [p.strip().lower() for p in spec.split(",")]
    if len(parts) != 3:
        raise ArgumentError(argument, f"'{spec}': expected three comma-separated axes, {LAB_AXES_HELP}")
    rows = []
    for part in parts:
        sign = -1.0 if part.startswith("-") else 1.0
        axis = part.lstrip("+-")
        if axis not in ("x", "y", "z"):
            raise ArgumentError(argument, f"'{spec}': '{part}' is not one of x, y, z, -x, -y, -z")
        row = np.zeros(3)
        row["xyz".index(axis)] = sign
        rows.append(row)
    rotation = np.array(rows)
    if sorted(int(np.argmax(np.abs(r))) for r in rows) != [0, 1, 2]:
        raise ArgumentError(argument, f"'{spec}': each lab axis must appear once")
    if np.linalg.det(rotation) < 0:
        raise ArgumentError(argument, f"'{spec}' is a reflection (it would mirror left and right); flip one axis")
    return rotation
