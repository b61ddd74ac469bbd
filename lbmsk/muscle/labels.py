"""Per-MTG tables: the 28 column labels and the (2, n, 14) <-> (n, 28) interleave, defined once.

Every per-MTG output (activations, excitations, MTG torques) has the columns
``<coordinate>_pos, <coordinate>_neg`` for each joint coordinate in turn
(:func:`lbmsk.conventions.mtg_labels` of :data:`lbmsk.model.coordinates.JOINT_NAMES`); in memory the
same values are per-MTG arrays (2, n, 14), index 0 the "+" MTG.
"""

from __future__ import annotations

import numpy as np

from lbmsk.conventions import mtg_labels
from lbmsk.model.coordinates import JOINT_NAMES

N_JOINTS = len(JOINT_NAMES)  # 14


def mtg_columns() -> list[str]:
    """Column labels of per-MTG outputs: ``<coordinate>_pos``, ``<coordinate>_neg`` per joint coordinate."""
    return mtg_labels(JOINT_NAMES)


def interleave(per_mtg: np.ndarray) -> np.ndarray:
    """(2, n, 14) -> (n, 28) in :func:`mtg_columns` order."""
    return np.stack([per_mtg[0], per_mtg[1]], axis=2).reshape(per_mtg.shape[1], -1)


def deinterleave(table: np.ndarray) -> np.ndarray:
    """(n, 28) in :func:`mtg_columns` order -> (2, n, 14) (a new array)."""
    return table.reshape(table.shape[0], N_JOINTS, 2).transpose(2, 0, 1).copy()
