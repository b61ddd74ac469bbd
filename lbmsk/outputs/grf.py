"""Writing per-foot contact wrenches as an OpenSim ground reaction file (``grf.mot``: the columns of
:func:`lbmsk.dynamics.ground_reactions.grf_columns`, the right foot unprefixed, the left ``1_``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from lbmsk.dynamics.ground_reactions import grf_columns, grf_table
from lbmsk.io.storage_writer import write_storage


def write_grf(time: np.ndarray, wrenches: np.ndarray, path: str | Path, header: Mapping[str, object] | None = None) -> Path:
    """Write (frames, 2, 6) wrenches (force N and moment about the ground origin N·m, in ground;
    right foot first) at ``time`` (s) as Storage v1 / CSV with OpenSim's GRF columns."""
    items = {"contents": "contact ground reactions: force N, centre of pressure m (floor y = 0), free torque N*m, "
                         "in ground; right foot unprefixed, left foot 1_", **dict(header or {})}
    write_storage(path, np.asarray(time, float), grf_columns(wrenches.shape[1]), grf_table(wrenches),
                  name="lbmsk ground reactions", in_degrees=False, header=items)
    return Path(path)
