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

Other inertial parameters may replace the model's HAT (``upper_body``, e.g. a source model's torso,
:func:`lbmsk.model.source_mapping.source_upper_body`, ``lbmsk id --trunk-inertia source``); such a body
may turn about another point than the LJC (``UpperBody.joint_centre``, pelvis frame), the lumbar
moments then being taken about that point. The welded part removed is always the model's own HAT.

Forces in N, moments in N*m, ground frame unless named otherwise.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lbmsk.errors import ArgumentError
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES, lumbar_joint_axes, pelvis_R_upper_body
from lbmsk.model.multibody import Model
from lbmsk.model.upper_body import UpperBody

__all__ = ["LumbarDynamics", "lumbar_dynamics", "lumbar_line", "lumbar_moment_figures", "upper_body_wrench"]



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


def _axis_rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations by ``angle`` (n,) rad about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def _pelvis_chain(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
    """Walk the model's ground -> pelvis joints (its six 1-DoF joints, all at the pelvis origin):
    (ground_R_pelvis (n, 3, 3), ground_p_LJC (n, 3) m, its acceleration (m/s^2), omega (rad/s), alpha
    (rad/s^2), and each pelvis coordinate's (index, ground axis (n, 3), translational))."""
    n = q.shape[0]
    rotation = np.broadcast_to(np.eye(3), (n, 3, 3))
    position, acceleration = np.zeros((n, 3)), np.zeros((n, 3))
    omega, alpha = np.zeros((n, 3)), np.zeros((n, 3))
    axes = []
    for joint in model.skeleton.joints:
        coord = joint.coordinate
        if coord.joint != "pelvis":
            continue
        if np.any(joint.origin):
            raise ArgumentError("model", f"pelvis joint {coord.name} is offset from the pelvis origin ({joint.origin} m)")
        unit = np.asarray(coord.axis, dtype=float)
        axis = rotation @ unit  # the joint's axis in ground (a rotation leaves its own axis fixed)
        i = coord.index
        if coord.translational:
            # translations precede the rotations: the LJC moves with them, no Coriolis term
            position = position + axis * q[:, i, None]
            acceleration = acceleration + axis * qdd[:, i, None]
        else:
            alpha = alpha + axis * qdd[:, i, None] + np.cross(omega, axis) * qd[:, i, None]
            omega = omega + axis * qd[:, i, None]
            rotation = rotation @ _axis_rotations(unit, q[:, i])
        axes.append((i, axis, coord.translational))
    return rotation, position, acceleration, omega, alpha, axes


def upper_body_wrench(hat: UpperBody, gravity: np.ndarray, ground_R_pelvis: np.ndarray, ground_a_ljc: np.ndarray,
                      omega_pelvis: np.ndarray, alpha_pelvis: np.ndarray, lumbar: np.ndarray, lumbar_d: np.ndarray,
                      lumbar_dd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(force N, moment N*m about the LJC, moment N*m about the lumbar joint centre), each (n, 3) in
    ground: the wrench the pelvis exerts on the HAT posed at the lumbar angles (n, 3) rad with rates
    (rad/s) and accelerations (rad/s^2), given the pelvis orientation, the LJC's acceleration (m/s^2),
    the pelvis's angular velocity and acceleration (rad/s, rad/s^2, ground) and gravity (m/s^2, ground).
    The HAT turns about ``hat.joint_centre`` (the LJC for lbmsk's own): its COM is at
    R_pelvis b + R_hat (com - b) from the LJC, b the joint centre."""
    axes = ground_R_pelvis @ lumbar_joint_axes(lumbar)  # (n, 3, 3): column k is rotation k's axis in ground
    omega, alpha = omega_pelvis, alpha_pelvis
    for k in range(3):
        axis, rate = axes[:, :, k], lumbar_d[:, k, None]
        alpha = alpha + axis * lumbar_dd[:, k, None] + np.cross(omega, axis) * rate
        omega = omega + axis * rate
    ground_R_hat = ground_R_pelvis @ pelvis_R_upper_body(lumbar)
    centre = np.asarray(hat.joint_centre, dtype=float)
    b = ground_R_pelvis @ centre  # LJC -> lumbar joint centre, rigid on the pelvis
    d = ground_R_hat @ (np.asarray(hat.com, dtype=float) - centre)  # joint centre -> COM, rigid on the HAT
    inertia = ground_R_hat @ np.asarray(hat.inertia, dtype=float) @ np.swapaxes(ground_R_hat, 1, 2)
    a_centre = ground_a_ljc + np.cross(alpha_pelvis, b) + np.cross(omega_pelvis, np.cross(omega_pelvis, b))
    a_com = a_centre + np.cross(alpha, d) + np.cross(omega, np.cross(omega, d))
    force = hat.mass * (a_com - np.asarray(gravity, dtype=float))
    about_centre = (np.einsum("nij,nj->ni", inertia, alpha) + np.cross(omega, np.einsum("nij,nj->ni", inertia, omega))
                    + np.cross(d, force))
    return force, about_centre + np.cross(b, force), about_centre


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
    rotation, _, acceleration, omega, alpha, pelvis_axes = _pelvis_chain(model, q, qd, qdd)
    force, moment, joint_moment = upper_body_wrench(hat, gravity, rotation, acceleration, omega, alpha, lumbar, lumbar_d,
                                                    lumbar_dd)
    zero = np.zeros((n, 3))
    neutral_force, neutral_moment, _ = upper_body_wrench(welded, gravity, rotation, acceleration, omega, alpha, zero, zero,
                                                         zero)
    pelvis_moment = np.einsum("nji,nj->ni", rotation, joint_moment)  # ground -> pelvis frame
    moments = np.einsum("nji,nj->ni", lumbar_joint_axes(lumbar), pelvis_moment)
    # J_pelvis^T of the wrench difference: every pelvis joint is at the LJC, so a translation carries
    # axis . force and a rotation axis . moment about the LJC
    correction = np.zeros((n, model.nq))
    d_force, d_moment = force - neutral_force, moment - neutral_moment
    for index, axis, translational in pelvis_axes:
        correction[:, index] = np.einsum("ni,ni->n", axis, d_force if translational else d_moment)
    return LumbarDynamics(force, moment, moments, correction)


def lumbar_moment_figures(moments: np.ndarray, origin: str = "") -> dict[str, object]:
    """Per lumbar coordinate of ``moments`` (n, 3) N*m: mean, RMS and peak |value| (N*m), and where the
    angles came from; for summaries (the lumbar joint has no muscles: these are reported, not optimised)."""
    values = np.asarray(moments, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(LUMBAR_COORDINATE_NAMES):
        raise ArgumentError("moments", f"must be (n, {len(LUMBAR_COORDINATE_NAMES)}), got {values.shape}")
    figures: dict[str, object] = {
        name: {"unit": "N*m", "mean": float(values[:, k].mean()), "rms": float(np.sqrt(np.mean(values[:, k] ** 2))),
               "peak": float(np.abs(values[:, k]).max())}
        for k, name in enumerate(LUMBAR_COORDINATE_NAMES)}
    figures["lumbar_angles"] = origin
    return figures


def lumbar_line(figures: dict[str, object]) -> str:
    """One line for stdout: each lumbar moment's mean and RMS."""
    parts = []
    for name in LUMBAR_COORDINATE_NAMES:
        item = figures[name]
        assert isinstance(item, dict)
        parts.append(f"{name.removeprefix('lumbar_')} mean {item['mean']:.1f}, RMS {item['rms']:.1f}")
    return f"lumbar moments (N*m): {'; '.join(parts)}"
