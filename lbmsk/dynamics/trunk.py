"""The trunk on a prescribed lumbar joint: the upper body's Newton-Euler wrench and the lumbar moments.

With ``Subject(upper_body=True)`` the model welds the lumped head, arms and trunk (HAT,
:mod:`lbmsk.model.upper_body`) to the pelvis in neutral standing. When the motion carries the lumbar
angles (``Motion.lumbar``, :mod:`lbmsk.model.lumbar`'s convention) the HAT is instead a separate rigid
body posed at pelvis_T_LJC * pelvis_R_upper_body(lumbar angles), its motion prescribed: the lumbar
joint is not one of the 20 coordinates. Then, per frame (vectorised):

- the HAT's velocity and acceleration follow from the pelvis's (q, qd, qdd of the 20) and the lumbar
  angles with their first and second derivatives, through the joint chain
  omega_k = omega_{k-1} + a_k qd_k, alpha_k = alpha_{k-1} + a_k qdd_k + omega_{k-1} x a_k qd_k
  (a_k the ground-frame axis of each rotation: pelvis tilt, list, rotation, then the three lumbar ones);
- the wrench the pelvis exerts on the HAT at the LJC is Newton-Euler's
  F = m (a_com - g),  M_LJC = I alpha + omega x I omega + c x F  (c = LJC -> COM, ground);
- the lumbar moments (the generalized forces of the three rotations, N*m) are
  lumbar_joint_axes(angles)^T ground_R_pelvis^T M_LJC;
- the pelvis carries only its own inertia and receives -(F, M_LJC) at the LJC. Inertia enters the
  dynamics linearly, so this equals the welded model's RNEA (pelvis + HAT fixed in neutral) plus the
  generalized forces J_pelvis^T (W - W_neutral) of the difference between the posed HAT's wrench and
  the neutral one's: :attr:`LumbarDynamics.correction`, exactly zero when the angles are zero.

Forces in N, moments in N*m, ground frame unless named otherwise.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lbmsk.dynamics.inverse import LUMBAR_MOMENT_LABELS, ExternalWrench, external_generalized_forces, joint_placements
from lbmsk.errors import ArgumentError
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES, lumbar_joint_axes, pelvis_R_upper_body
from lbmsk.model.multibody import Model
from lbmsk.model.upper_body import UpperBody

__all__ = ["LUMBAR_MOMENT_LABELS", "LumbarDynamics", "lumbar_dynamics", "upper_body_wrench"]

PELVIS_LINK = "pelvis"
_PELVIS_ROTATIONS = ("pelvis_tilt", "pelvis_list", "pelvis_rotation")  # in chain order (Z, X, Y)
_PELVIS_TRANSLATIONS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")


@dataclasses.dataclass(frozen=True)
class LumbarDynamics:
    """Per frame (n): ``force`` (N, ground) and ``moment`` (N*m about the LJC, ground) that the pelvis
    exerts on the upper body; ``moments`` (n, 3) N*m, the lumbar generalized forces (columns
    LUMBAR_COORDINATE_NAMES); ``correction`` (n, 20): what to add to the welded model's generalized
    forces (non-zero only in the six pelvis columns)."""

    force: np.ndarray
    moment: np.ndarray
    moments: np.ndarray
    correction: np.ndarray


def _pelvis_state(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
    """(ground_R_pelvis (n, 3, 3), ground_p_LJC (n, 3), its acceleration, omega, alpha (n, 3)) from the
    model's own pelvis chain (translations along ground axes, then the three rotations)."""
    placements = joint_placements(model, q, [*_PELVIS_TRANSLATIONS, *_PELVIS_ROTATIONS])
    index = model.q_index
    acceleration = np.zeros((q.shape[0], 3))
    for name in _PELVIS_TRANSLATIONS:  # the translations' frames are ground-aligned (they precede the rotations)
        rotation, _ = placements[name]
        acceleration += (rotation @ np.asarray(model.coordinate(name).axis, dtype=float)) * qdd[:, index[name], None]
    omega, alpha = np.zeros_like(acceleration), np.zeros_like(acceleration)
    for name in _PELVIS_ROTATIONS:
        rotation, _ = placements[name]
        axis = rotation @ np.asarray(model.coordinate(name).axis, dtype=float)
        rate = qd[:, index[name], None]
        alpha = alpha + axis * qdd[:, index[name], None] + np.cross(omega, axis) * rate
        omega = omega + axis * rate
    rotation, position = placements[_PELVIS_ROTATIONS[-1]]
    return rotation, position, acceleration, omega, alpha


def upper_body_wrench(hat: UpperBody, gravity: np.ndarray, ground_R_pelvis: np.ndarray, ground_a_ljc: np.ndarray,
                      omega_pelvis: np.ndarray, alpha_pelvis: np.ndarray, lumbar: np.ndarray, lumbar_d: np.ndarray,
                      lumbar_dd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(force N, moment N*m about the LJC), both (n, 3) in ground: the wrench the pelvis exerts on the
    HAT posed at the lumbar angles (n, 3) rad with rates (rad/s) and accelerations (rad/s^2), given the
    pelvis orientation, the LJC's acceleration (m/s^2), the pelvis's angular velocity and acceleration
    (rad/s, rad/s^2, ground) and gravity (m/s^2, ground)."""
    axes = ground_R_pelvis @ lumbar_joint_axes(lumbar)  # (n, 3, 3): column k is rotation k's axis in ground
    omega, alpha = omega_pelvis, alpha_pelvis
    for k in range(3):
        axis, rate = axes[:, :, k], lumbar_d[:, k, None]
        alpha = alpha + axis * lumbar_dd[:, k, None] + np.cross(omega, axis) * rate
        omega = omega + axis * rate
    ground_R_hat = ground_R_pelvis @ pelvis_R_upper_body(lumbar)
    c = ground_R_hat @ np.asarray(hat.com, dtype=float)  # LJC -> COM (the HAT frame's origin is the LJC)
    inertia = ground_R_hat @ np.asarray(hat.inertia, dtype=float) @ np.swapaxes(ground_R_hat, 1, 2)
    a_com = ground_a_ljc + np.cross(alpha, c) + np.cross(omega, np.cross(omega, c))
    force = hat.mass * (a_com - np.asarray(gravity, dtype=float))
    moment = (np.einsum("nij,nj->ni", inertia, alpha) + np.cross(omega, np.einsum("nij,nj->ni", inertia, omega))
              + np.cross(c, force))
    return force, moment


def _frames(value, argument: str, n: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (n, 3):
        raise ArgumentError(argument, f"has shape {array.shape}, expected ({n}, 3) (columns {', '.join(LUMBAR_COORDINATE_NAMES)})")
    if not np.all(np.isfinite(array)):
        frame, column = (int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise ArgumentError(argument, f"{array[frame, column]} for {LUMBAR_COORDINATE_NAMES[column]} at frame {frame} "
                            "(values must be finite)")
    return array


def lumbar_dynamics(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, lumbar: np.ndarray,
                    lumbar_d: np.ndarray, lumbar_dd: np.ndarray, upper_body: UpperBody | None = None) -> LumbarDynamics:
    """The posed upper body's wrench, the lumbar moments and the correction to the welded model's
    generalized forces (module doc), for q, qd, qdd (n, 20) of the model (SI) and the lumbar angles,
    rates and accelerations (n, 3; rad, rad/s, rad/s^2). ``upper_body``: the HAT's inertial parameters
    (default the model's own, :mod:`lbmsk.model.upper_body`); the welded part removed is always the
    model's own."""
    welded = model.anthropometry.upper_body
    if welded is None:
        raise ArgumentError("model", "has no upper body: lumbar angles need Subject(upper_body=True)")
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    n = q.shape[0]
    lumbar, lumbar_d, lumbar_dd = (_frames(x, name, n) for x, name in
                                   ((lumbar, "lumbar"), (lumbar_d, "lumbar_d"), (lumbar_dd, "lumbar_dd")))
    hat = welded if upper_body is None else upper_body
    gravity = model.skeleton.gravity
    rotation, position, acceleration, omega, alpha = _pelvis_state(model, q, qd, qdd)
    force, moment = upper_body_wrench(hat, gravity, rotation, acceleration, omega, alpha, lumbar, lumbar_d, lumbar_dd)
    zero = np.zeros((n, 3))
    neutral_force, neutral_moment = upper_body_wrench(welded, gravity, rotation, acceleration, omega, alpha, zero, zero, zero)
    pelvis_moment = np.einsum("nji,nj->ni", rotation, moment)  # ground -> pelvis frame
    moments = np.einsum("nji,nj->ni", lumbar_joint_axes(lumbar), pelvis_moment)
    correction = _pelvis_generalized_forces(model, q, force - neutral_force, moment - neutral_moment, position)
    return LumbarDynamics(force, moment, moments, correction)


def _pelvis_generalized_forces(model: Model, q: np.ndarray, force: np.ndarray, moment_ljc: np.ndarray,
                               ground_p_ljc: np.ndarray) -> np.ndarray:
    """(n, 20): J_pelvis^T (force, moment) for a wrench the pelvis must supply at the LJC (the pelvis
    coordinates carry it as they carry a load on the pelvis)."""
    about_origin = moment_ljc + np.cross(ground_p_ljc, force)
    return external_generalized_forces(model, q, [ExternalWrench(PELVIS_LINK, force, about_origin, "upper body")])
