"""The lumbar angles from torso markers: the upper body's rotation about the lumbar joint centre.

The upper body (head, arms and trunk, :mod:`lbmsk.model.upper_body`) turns about the LJC, the pelvis
origin, by the lumbar angles of :mod:`lbmsk.model.lumbar`. Its markers (segment ``upper_body`` in a
marker map, positions in its frame) are fitted after the pelvis: given the pelvis pose of a frame
(ground_R_pelvis, ground_p_pelvis, from inverse kinematics or the static pose), the rotation R that
minimises sum_k w_k |ground_R_pelvis R u_k + ground_p_pelvis - y_k|^2 over the visible markers u_k is
an orthogonal Procrustes problem about a fixed point (no translation), solved in closed form for all
frames at once (batched SVD of sum_k w_k v_k u_k^T, v_k the marker in the pelvis frame); the angles
are :func:`lbmsk.model.lumbar.lumbar_angles` of it. A frame whose angles leave the bounds is refined
by a bounded Gauss-Newton on the three angles (vectorised over those frames, bound coordinates held).

Two visible markers determine the rotation (the LJC is the third point, as a joint centre is for
the thigh and foot); inverse kinematics solves the trunk only when the map has at least
:data:`MIN_TORSO_MARKERS` torso markers present in the trial, so that one missing marker leaves it
determined. The pelvis is fitted to its own and the leg markers only (the torso markers do not move
it, unlike OpenSim's joint fit), so the legs' result is the same with or without torso markers.

Bounds: +-90 deg for each angle, the range of OpenSim's Gait2354/Gait2392 ``back`` joint (the paper's
Table 4 has no trunk), which also keeps the bending away from the sequence's singularity.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES, lumbar_angles, lumbar_joint_axes, pelvis_R_upper_body
from lbmsk.model.rotations import zxy_matrix

TORSO_SEGMENT = "upper_body"  # marker-map segment of the upper body (lbmsk.model.upper_body.UPPER_BODY_LINK)
MIN_TORSO_MARKERS = 3  # in the map and the trial, for inverse kinematics to solve the trunk
MIN_VISIBLE = 2  # per frame: with the LJC, two markers fix the rotation
LUMBAR_BOUND_RAD = math.pi / 2 * (1.0 - 1e-9)  # OpenSim back joint's +-90 deg, just inside the singularity
MAX_ITERATIONS = 50
STEP_TOLERANCE = 1e-12  # rad


def lumbar_bounds() -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) (3,) rad for (extension, bending, rotation)."""
    return np.full(3, -LUMBAR_BOUND_RAD), np.full(3, LUMBAR_BOUND_RAD)


def ground_pose_of_pelvis(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ground_R_pelvis (n, 3, 3), ground_p_pelvis (n, 3) m) from q (n, 20): the pelvis translation and
    its body-fixed Z-X-Y rotations (decision 2; the lumbar joint's sequence too)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return zxy_matrix(q[:, 3:6]), q[:, :3].copy()


@dataclasses.dataclass
class LumbarFit:
    """``angles`` (n, 3) rad (NaN where fewer than :data:`MIN_VISIBLE` markers are visible);
    ``ground_p_model`` (n, m, 3) m the model markers; ``error`` (n, m) m (NaN where missing);
    ``rms`` (n,) m over the visible markers; ``iterations`` (n,) of the bounded refinement (0: the
    closed form was inside the bounds); ``visible`` (n,) markers seen."""

    angles: np.ndarray
    ground_p_model: np.ndarray
    error: np.ndarray
    rms: np.ndarray
    iterations: np.ndarray
    visible: np.ndarray


def fit_lumbar(ground_R_pelvis: np.ndarray, ground_p_pelvis: np.ndarray, upper_body_p_markers: np.ndarray,
               ground_p_measured: np.ndarray, weights: np.ndarray,
               bounds: tuple[np.ndarray, np.ndarray] | None = None) -> LumbarFit:
    """The lumbar angles of n frames: pelvis pose (n, 3, 3) and (n, 3) m, markers (m, 3) m in the upper
    body's frame, measured (n, m, 3) m in ground with NaN rows for missing markers, weights (m,) > 0.
    ``bounds`` (lower, upper) (3,) rad, default :func:`lumbar_bounds`."""
    lower, upper = lumbar_bounds() if bounds is None else (np.asarray(bounds[0], float), np.asarray(bounds[1], float))
    u = np.asarray(upper_body_p_markers, dtype=float)
    y = np.asarray(ground_p_measured, dtype=float)
    n = y.shape[0]
    seen = ~np.isnan(y).any(axis=2)
    w = np.where(seen, np.asarray(weights, dtype=float)[None, :], 0.0)  # (n, m)
    # the measured markers in the pelvis frame: v = R_p^T (y - p)
    v = np.einsum("nji,nmj->nmi", ground_R_pelvis, np.where(seen[..., None], y, 0.0) - ground_p_pelvis[:, None, :])
    # max trace(R^T B), B = sum w v u^T: R = U diag(1, 1, det) V^T (proper rotation)
    B = np.einsum("nm,nmi,mj->nij", w, v, u)
    U, _, Vt = np.linalg.svd(B)
    d = np.sign(np.linalg.det(U @ Vt))
    d[d == 0.0] = 1.0
    R = U @ (np.eye(3)[None] * np.stack([np.ones(n), np.ones(n), d], -1)[:, None, :]) @ Vt
    angles = lumbar_angles(R)
    iterations = np.zeros(n, dtype=int)
    outside = ((angles < lower) | (angles > upper)).any(axis=1)
    if outside.any():
        angles[outside], iterations[outside] = _bounded_refinement(np.clip(angles[outside], lower, upper), v[outside],
                                                                   u, w[outside], lower, upper)
    visible = seen.sum(axis=1)
    angles[visible < MIN_VISIBLE] = np.nan
    model = model_markers(ground_R_pelvis, ground_p_pelvis, np.nan_to_num(angles), u)
    # no error where a frame has no angles (fewer than MIN_VISIBLE markers): that frame is a gap
    error = np.where(seen & (visible >= MIN_VISIBLE)[:, None],
                     np.linalg.norm(model - np.where(seen[..., None], y, 0.0), axis=2), np.nan)
    with np.errstate(invalid="ignore"):
        rms = np.sqrt(np.nansum(error**2, axis=1) / np.maximum(visible, 1))
    rms[visible < MIN_VISIBLE] = np.nan
    return LumbarFit(angles, model, error, rms, iterations, visible)


def model_markers(ground_R_pelvis: np.ndarray, ground_p_pelvis: np.ndarray, angles: np.ndarray,
                  upper_body_p_markers: np.ndarray) -> np.ndarray:
    """(n, m, 3) m: the upper body's markers in ground at the pelvis poses and lumbar ``angles`` (n, 3)."""
    ground_R_upper = ground_R_pelvis @ pelvis_R_upper_body(angles)
    return np.einsum("nij,mj->nmi", ground_R_upper, upper_body_p_markers) + ground_p_pelvis[:, None, :]


def _bounded_refinement(angles: np.ndarray, v: np.ndarray, u: np.ndarray, w: np.ndarray, lower: np.ndarray,
                        upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton on the angles (k, 3) for frames whose closed-form solution leaves the box, in the
    pelvis frame (residual r_k = R(a) u_k - v_k); an angle at a bound whose descent points out is held,
    the step is clipped into the box and halved until the cost does not rise. Vectorised over frames."""
    k = angles.shape[0]
    sqrt_w = np.sqrt(w)[..., None]  # (k, m, 1)
    iterations = np.zeros(k, dtype=int)
    active = np.ones(k, dtype=bool)

    def residuals(a: np.ndarray, vv: np.ndarray, ww: np.ndarray) -> np.ndarray:
        return ww * (np.einsum("nij,mj->nmi", pelvis_R_upper_body(a), u) - vv)

    for _ in range(MAX_ITERATIONS):
        if not active.any():
            break
        a, vv, ww = angles[active], v[active], sqrt_w[active]
        R = pelvis_R_upper_body(a)
        p = np.einsum("nij,mj->nmi", R, u)  # (j, m, 3)
        r = ww * (p - vv)
        axes = lumbar_joint_axes(a)  # (j, 3, 3): column i the axis of angle i in the pelvis frame
        # d p / d a_i = axis_i x p
        J = ww[..., None] * np.cross(np.moveaxis(axes, -1, 1)[:, None, :, :], p[:, :, None, :])  # (j, m, 3 angles, 3)
        J = np.moveaxis(J, 2, -1).reshape(a.shape[0], -1, 3)  # (j, 3m, 3)
        g = np.einsum("nki,nk->ni", J, r.reshape(a.shape[0], -1))
        H = np.einsum("nki,nkj->nij", J, J)
        held = ((a <= lower + 1e-12) & (g > 0.0)) | ((a >= upper - 1e-12) & (g < 0.0))
        keep = ~held
        # held angles: their rows and columns out, a unit diagonal, so that their step is 0
        Hf = H * (keep[:, :, None] & keep[:, None, :]) + np.eye(3)[None] * (held[:, :, None] + 1e-12)
        step = -np.linalg.solve(Hf, (g * keep)[..., None])[..., 0]
        cost = 0.5 * np.sum(r**2, axis=(1, 2))
        scale = np.ones(a.shape[0])
        for _ in range(30):  # backtracking: the clipped step must not raise the cost
            trial = np.clip(a + scale[:, None] * step, lower, upper)
            worse = 0.5 * np.sum(residuals(trial, vv, ww) ** 2, axis=(1, 2)) > cost * (1 + 1e-15)
            if not worse.any():
                break
            scale[worse] *= 0.5
        new = np.clip(a + scale[:, None] * step, lower, upper)
        moved = np.max(np.abs(new - a), axis=1)
        index = np.flatnonzero(active)
        angles[index] = new
        iterations[index] += 1
        active[index[moved < STEP_TOLERANCE]] = False
    return angles, iterations


def static_lumbar_note(angles: np.ndarray, source: object) -> str:
    """The provenance note of a motion whose trunk is held at a calibrated static posture."""
    text = ", ".join(f"{name} {math.degrees(float(a)):.2f} deg" for name, a in zip(LUMBAR_COORDINATE_NAMES, angles))
    return f"lumbar angles held at the static posture of {source} ({text}): the motion has none"


def hold_static_lumbar(motion, angles: np.ndarray, source: object):
    """``motion`` (a :class:`~lbmsk.model.motion.Motion` without lumbar angles) with ``Motion.lumbar`` the
    static angles (3,) rad in every frame and a note saying so; a motion with lumbar angles is returned
    unchanged."""
    if motion.lumbar is not None:
        return motion
    static = np.asarray(angles, dtype=float).reshape(3)
    motion.lumbar = np.tile(static, (motion.n_frames, 1))
    motion.lumbar_origin = f"static posture ({source})"
    motion.notes.append(static_lumbar_note(static, source))
    return motion
