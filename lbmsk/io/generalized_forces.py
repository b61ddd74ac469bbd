"""Generalized forces from a stored inverse-dynamics result (``lbmsk id``'s or OpenSim's table of
``<coordinate>_moment`` / ``<coordinate>_force`` columns), mapped onto the model's coordinates."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from lbmsk.errors import MotionFileError
from lbmsk.model.coordinates import COORDINATES


def generalized_forces_from_storage(storage, time: np.ndarray, profile: str = "none",
                                    counterparts: Mapping[str, tuple[str, float]] | None = None) -> np.ndarray:
    """(n, 20) generalized forces at ``time`` from a stored inverse-dynamics result (columns
    ``<coordinate>_moment`` / ``<coordinate>_force``), linearly interpolated. The 14 joint columns
    are required; absent pelvis columns are zero (no residuals known). With ``profile="opensim"``
    an OpenSim gait-model result maps as its motion does: ankle_eversion = -subtalar_angle (so its
    moment is minus the subtalar moment), ankle_adduction (no counterpart) 0. ``counterparts``
    (``Motion.counterparts`` of a motion mapped through its source model: lbmsk coordinate ->
    (source coordinate, gain)) maps each column from its source coordinate's, divided by the gain
    (Rajagopal's knee_angle_r_moment, + in flexion, becomes minus lbmsk's knee_angle_r_moment)."""
    columns = {name: i for i, name in enumerate(storage.column_names)}
    out = np.zeros((time.size, len(COORDINATES)))
    missing = []
    for c in COORDINATES:
        label, sign = (f"{c.name}_force" if c.translational else f"{c.name}_moment"), 1.0
        if counterparts:
            if c.name not in counterparts:
                continue  # no source coordinate: unmeasured, locked
            source, gain = counterparts[c.name]
            label, sign = (f"{source}_force" if c.translational else f"{source}_moment"), 1.0 / gain
        elif label not in columns and profile == "opensim" and c.joint == "ankle":
            if c.dof == "AEI" and f"subtalar_angle_{c.side}_moment" in columns:
                label, sign = f"subtalar_angle_{c.side}_moment", -1.0
            elif c.dof == "AAA":
                continue
        if label not in columns:
            if c.joint != "pelvis":
                missing.append(label)
            continue
        out[:, c.index] = sign * np.interp(time, storage.time, storage.data[:, columns[label]])
    if missing:
        raise MotionFileError(storage.path, f"missing joint torque column(s) {', '.join(missing)}"
                                            + ("" if profile == "opensim" else " (--profile opensim maps OpenSim results)"))
    slack = 0.5 * float(np.min(np.diff(storage.time))) if storage.time.size > 1 else 1e-9  # files print times rounded
    if time[0] < storage.time[0] - slack or time[-1] > storage.time[-1] + slack:
        raise MotionFileError(storage.path, f"covers {storage.time[0]:g} to {storage.time[-1]:g} s, the motion "
                                            f"{time[0]:g} to {time[-1]:g} s (use --time-range)")
    return out

