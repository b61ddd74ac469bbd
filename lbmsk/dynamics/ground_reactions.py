"""Per-foot wrenches as OpenSim's ground reaction columns (``*_grf.mot``).

A foot's wrench in lbmsk is a force f (N) and a moment n0 about the ground origin (N·m), in ground.
OpenSim's gait GRF files give, per foot, the force ``ground_force_v{x,y,z}``, the centre of
pressure ``ground_force_p{x,y,z}`` (m, on the floor y = 0) and the free torque
``ground_torque_{x,y,z}`` about it, the left foot with the prefix ``1_`` (the columns of the Gait2354
walk's ``subject01_walk1_grf.mot``, whose ExternalLoads file applies the unprefixed set to calcn_r).
With p = (p_x, 0, p_z): n0 = p × f + τ and τ = (0, τ_y, 0) give p_x = n0_z / f_y, p_z = -n0_x / f_y
and τ_y = n0_y - (p_z f_x - p_x f_z). Below :data:`MIN_VERTICAL_N` the centre of pressure means
nothing (swing): p = 0 and τ = n0, so the file still holds the exact wrench.
"""

from __future__ import annotations

import numpy as np

MIN_VERTICAL_N = 1.0
PREFIXES = ("", "1_")  # right foot, left foot


def grf_columns(n_bodies: int = 2) -> list[str]:
    """The column labels (without time), per foot: force v, point p, then (after all feet's
    forces and points) the torques, as OpenSim's gait files order them."""
    forces = [f"{prefix}ground_force_{kind}{axis}" for prefix in PREFIXES[:n_bodies] for kind in ("v", "p") for axis in "xyz"]
    torques = [f"{prefix}ground_torque_{axis}" for prefix in PREFIXES[:n_bodies] for axis in "xyz"]
    return forces + torques


def grf_table(wrenches: np.ndarray) -> np.ndarray:
    """(frames, 18) in :func:`grf_columns` order from (frames, 2, 6) wrenches (right foot first)."""
    w = np.asarray(wrenches, dtype=float)
    frames, bodies = w.shape[0], w.shape[1]
    f, n0 = w[..., :3], w[..., 3:]
    fy = f[..., 1]
    loaded = np.abs(fy) >= MIN_VERTICAL_N
    safe = np.where(loaded, fy, 1.0)
    p = np.zeros_like(f)
    p[..., 0] = np.where(loaded, n0[..., 2] / safe, 0.0)
    p[..., 2] = np.where(loaded, -n0[..., 0] / safe, 0.0)
    torque = n0 - np.cross(p, f)
    forces = np.concatenate([f, p], axis=2).reshape(frames, bodies * 6)
    return np.hstack([forces, torque.reshape(frames, bodies * 3)])


def wrenches_from_grf_table(table: np.ndarray, n_bodies: int = 2) -> np.ndarray:
    """The inverse of :func:`grf_table`: (frames, bodies, 6) force and moment about the origin."""
    t = np.asarray(table, dtype=float)
    frames = t.shape[0]
    fp = t[:, : 6 * n_bodies].reshape(frames, n_bodies, 6)
    torque = t[:, 6 * n_bodies:].reshape(frames, n_bodies, 3)
    f, p = fp[..., :3], fp[..., 3:]
    return np.concatenate([f, np.cross(p, f) + torque], axis=2)
