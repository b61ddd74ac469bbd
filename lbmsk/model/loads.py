"""External loads on the model's bodies (ground reactions): force, point and torque over time, in
ground. What the ExternalLoads/GRF and C3D readers return and what inverse dynamics takes.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["ExternalForce"]


@dataclasses.dataclass(eq=False)
class ExternalForce:
    """One external load on a body of the lbmsk model, sampled at the data file's times.

    ``time`` in s, shape (n,). ``force`` in N, shape (n, 3), in ground. ``point`` (m, (n, 3), in
    ground) is None when the load has no point identifier (OpenSim then applies it at the body's
    origin). ``torque`` (N*m, (n, 3), in ground; the free moment for a force plate) is None when
    the load has no torque identifier. The identifiers are the column-name prefixes the data came
    from (columns ``<identifier>x``, ``y``, ``z``); ``source`` the file they were read from (or None).
    """

    name: str
    body: str
    time: np.ndarray
    force: np.ndarray
    point: np.ndarray | None
    torque: np.ndarray | None
    force_identifier: str | None
    point_identifier: str | None
    torque_identifier: str | None
    source: str | None = None  # the data file the load was read from, for messages
