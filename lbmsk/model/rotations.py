"""The body-fixed Z-X-Y rotation sequence shared by the pelvis (decision 2) and the lumbar joint
(OpenSim's back joint): R = Rz(a) @ Rx(b) @ Ry(c), angles in rad, vectorised over leading axes."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


def zxy_factors(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rz(a), Rx(b), Ry(c), each (..., 3, 3), for ``angles`` (..., 3) = (a, b, c) rad."""
    import numpy as np

    a = np.asarray(angles, dtype=float)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones(a.shape[:-1]), np.zeros(a.shape[:-1])
    rz = np.stack([np.stack([c[..., 0], -s[..., 0], zero], -1),
                   np.stack([s[..., 0], c[..., 0], zero], -1),
                   np.stack([zero, zero, one], -1)], -2)
    rx = np.stack([np.stack([one, zero, zero], -1),
                   np.stack([zero, c[..., 1], -s[..., 1]], -1),
                   np.stack([zero, s[..., 1], c[..., 1]], -1)], -2)
    ry = np.stack([np.stack([c[..., 2], zero, s[..., 2]], -1),
                   np.stack([zero, one, zero], -1),
                   np.stack([-s[..., 2], zero, c[..., 2]], -1)], -2)
    return rz, rx, ry


def zxy_matrix(angles: np.ndarray) -> np.ndarray:
    """(..., 3, 3): Rz(a) @ Rx(b) @ Ry(c) for ``angles`` (..., 3) = (a, b, c) rad."""
    rz, rx, ry = zxy_factors(angles)
    return rz @ rx @ ry


def zxy_angles(R: np.ndarray) -> np.ndarray:
    """(..., 3) rad: (a, b, c) with R = Rz(a) Rx(b) Ry(c) for R (..., 3, 3); b in [-pi/2, pi/2] (the
    sequence is singular at +-90 deg)."""
    import numpy as np

    r = np.asarray(R, dtype=float)
    # Rz(a) Rx(b) Ry(c): r[2,1] = sin b, r[0,1] = -sin a cos b, r[1,1] = cos a cos b,
    # r[2,0] = -cos b sin c, r[2,2] = cos b cos c.
    b = np.arcsin(np.clip(r[..., 2, 1], -1.0, 1.0))
    a = np.arctan2(-r[..., 0, 1], r[..., 1, 1])
    c = np.arctan2(-r[..., 2, 0], r[..., 2, 2])
    return np.stack([a, b, c], -1)
