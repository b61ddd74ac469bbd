"""The MTG parameter set's layout: the seven DoF codes, the per-MTG, per-joint and scalar field
names of :class:`lbmsk.muscle.parameters.MTGParameters`, and the provenance keys of each entry.
Shared by the parameter builder and the overrides reader (which must not import each other).
"""

from __future__ import annotations

import numpy as np

from lbmsk.conventions import DIRECTIONS
from lbmsk.model.coordinates import JOINT_DOFS, JOINT_NAMES

__all__ = ["DOF_CODES", "JOINT_FIELDS", "MTG_FIELDS", "N_DOF", "N_JOINTS", "SCALAR_FIELDS", "SIGN", "provenance_keys"]

DOF_CODES: tuple[str, ...] = tuple(d[0] for d in JOINT_DOFS)  # HFE HAA HIER KFE ADPF AEI AAA
N_JOINTS = len(JOINT_NAMES)  # 14
N_DOF = len(DOF_CODES)  # 7
SIGN = np.array([1.0, -1.0])  # direction sign of τ0 and of the shortening velocity (decision 8)

MTG_FIELDS = ("tau0", "tau0_regression", "side_factor", "activity_factor", "temperature_factor",
              "omega_max", "gamma", "slope_s", "asymptote_r")
JOINT_FIELDS = ("k1", "k2", "k3", "k4", "damping", "theta_min", "theta_max")
SCALAR_FIELDS = ("t_act", "t_deact")


def provenance_keys(field: str, mask: np.ndarray) -> list[str]:
    if mask.ndim == 0:
        return [field]
    if mask.ndim == 1:
        return [f"{field}:{JOINT_NAMES[j]}" for j in np.flatnonzero(mask)]
    return [f"{field}:{JOINT_NAMES[j]}:{DIRECTIONS[i]}" for i, j in zip(*np.nonzero(mask))]
