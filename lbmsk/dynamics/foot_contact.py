"""Foot-floor contact of a subject's model: a few spheres per foot (``data/contact.csv``) placed
from the foot's landmarks, and their forces (:mod:`lbmsk.dynamics.contact_force`) as one wrench
per foot.

Placement (``data/contact.csv``, one row per sphere, the same on both feet): the sphere's centre
lies at its landmark's X and Z in the foot frame (the skeleton's landmarks, scaled with the subject
and mirrored for the left foot), moved ``along_x_radii`` radii along the foot's X axis (the heel
sphere forward of the calcaneus, the toe sphere behind the toe tip), and one radius above the sole
plane, ``sole_y_pct_height`` % of the height (times the foot's segment scale factor) below the
ankle joint centre (Winter 2009: the ankle is 0.039 H above the floor; Table 2 gives no sole). At
q = 0 the foot frame is level, so every sphere touches the floor y = 0 when the ankle joint centre
is 0.039 H above it. Radii and force parameters are Falisse et al. 2019's (PredSim's gait models:
r = 0.032 m, E = 1e6 N/m², c = 2 s/m, μ_s = μ_d = 0.8, μ_v = 0.5, v_t = 0.2 m/s), not scaled.

:class:`ContactModel` holds the spheres; :meth:`ContactModel.wrenches` evaluates the per-foot
wrenches from Pinocchio's kinematics (numpy, vectorised over the spheres and frames), and
:func:`lbmsk.codegen.contact_expr.contact_wrench_expr` builds the same from the symbolic kinematics
for CasADi. A wrench is a force (N) and a moment about the ground origin (N·m), both in ground, as
lbmsk's external loads are; the floor is y = 0 in ground.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from lbmsk.dynamics.contact_force import NUMPY_OPS, ContactParameters, sphere_floor_forces, wrenches_about_origin
from lbmsk.errors import DataFileError, InputError
from lbmsk.model.coordinates import SIDES
from lbmsk.resources import parse_float, read_table

TABLE = "contact.csv"
# contact.csv column -> ContactParameters field
_COLUMNS = {"stiffness": "stiffness_N_per_m2", "dissipation": "dissipation_s_per_m", "static_friction": "static_friction",
            "dynamic_friction": "dynamic_friction", "viscous_friction": "viscous_friction_s_per_m",
            "transition_velocity": "transition_velocity_m_per_s", "constant_contact_force": "constant_contact_force_N",
            "hertz_smoothing": "hertz_smoothing_per_m", "hunt_crossley_smoothing": "hunt_crossley_smoothing_s_per_m"}


@dataclasses.dataclass(frozen=True)
class ContactModel:
    """Contact spheres on bodies: ``names`` (n,), ``bodies`` the distinct bodies (feet, right
    first), ``body_index`` (n,) which of them carries each sphere, ``centres`` (3, n) m in that
    body's frame, ``radii`` (n,) m, ``parameters`` per sphere (n,) arrays."""

    names: tuple[str, ...]
    bodies: tuple[str, ...]
    body_index: np.ndarray
    centres: np.ndarray
    radii: np.ndarray
    parameters: ContactParameters

    def __post_init__(self) -> None:
        n = len(self.names)
        if n == 0:
            raise InputError("a contact model needs at least one sphere")
        if self.centres.shape != (3, n) or self.radii.shape != (n,) or self.body_index.shape != (n,):
            raise InputError(f"contact model: centres (3, {n}), radii and body_index ({n},) expected")
        if not (np.isfinite(self.centres).all() and (self.radii > 0.0).all()):
            raise InputError("contact model: sphere centres must be finite and radii > 0")
        object.__setattr__(self, "_tiled", {})  # frames -> (parameters, radii) tiled over the frames

    def _over_frames(self, frames: int) -> tuple[ContactParameters, np.ndarray]:
        """The parameters and radii repeated for ``frames`` frames of all spheres (cached: the
        forward simulation asks for one frame at every evaluation)."""
        cache: dict[int, tuple[ContactParameters, np.ndarray]] = self._tiled  # type: ignore[attr-defined]
        if frames not in cache:
            tiled = lambda x: np.tile(np.asarray(x, float), frames) if np.ndim(x) else x  # noqa: E731
            cache[frames] = (ContactParameters(**{name: tiled(getattr(self.parameters, name)) for name in _COLUMNS}),
                             np.tile(self.radii, frames))
        return cache[frames]

    @property
    def n_spheres(self) -> int:
        return len(self.names)

    def membership(self) -> np.ndarray:
        """(n spheres, n bodies) 0/1: summing sphere columns into body columns."""
        out = np.zeros((self.n_spheres, len(self.bodies)))
        out[np.arange(self.n_spheres), self.body_index] = 1.0
        return out

    def sphere_wrenches_in_ground(self, rotations: np.ndarray, origins: np.ndarray, v0: np.ndarray,
                                  omega: np.ndarray) -> np.ndarray:
        """(frames, 6, n spheres) wrenches from the bodies' placements and spatial velocities per
        frame: ``rotations`` (frames, n bodies, 3, 3) ground_R_body, ``origins`` (frames, n bodies, 3)
        m, ``v0`` (frames, n bodies, 3) m/s the velocity of the body point at the ground origin and
        ``omega`` (frames, n bodies, 3) rad/s, all in ground (Plücker form: v_p = v0 + ω × p)."""
        b = self.body_index
        frames = rotations.shape[0]
        # (3, frames, n): components first, so the formula sees (3, frames n) after one reshape
        centre = np.einsum("fsij,js->ifs", rotations[:, b], self.centres) + origins[:, b].transpose(2, 0, 1)
        w = omega[:, b].transpose(2, 0, 1)
        velocity = v0[:, b].transpose(2, 0, 1) + _cross(w, centre)
        params, radii = self._over_frames(frames)
        force, point = sphere_floor_forces(NUMPY_OPS, centre.reshape(3, -1), velocity.reshape(3, -1), w.reshape(3, -1),
                                           radii, params)
        return wrenches_about_origin(NUMPY_OPS, force, point).reshape(6, frames, -1).transpose(1, 0, 2)

    def wrenches(self, model: Any, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """(frames, n bodies, 6): per body the contact force (N) and its moment about the ground
        origin (N·m), in ground, at coordinates ``q`` and speeds ``qd`` ((frames, 20) or (20,); a
        :class:`lbmsk.model.multibody.Model`, with Pinocchio's kinematics)."""
        q2, qd2 = np.atleast_2d(np.asarray(q, float)), np.atleast_2d(np.asarray(qd, float))
        rot, org, v0, om = body_motion(model, self.bodies, q2, qd2)
        per_sphere = self.sphere_wrenches_in_ground(rot, org, v0, om)  # (frames, 6, n)
        out = np.einsum("fks,sb->fbk", per_sphere, self.membership())
        return out[0] if np.ndim(q) == 1 else out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the first axis (3, ...): np.cross costs more than the arithmetic at these sizes."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def body_motion(model: Any, bodies: Sequence[str], q: np.ndarray, qd: np.ndarray):
    """Per frame and body: ground_R_body (frames, b, 3, 3), origin (frames, b, 3), the spatial
    velocity's v0 (velocity of the body point at the ground origin) and ω (frames, b, 3), in ground,
    from Pinocchio (the body frame is its joint's frame in lbmsk's models)."""
    # deferred for start-up: pinocchio 150 ms
    import pinocchio as pin

    pm = model.pin_model
    pd = pm.createData()
    joints = [model.body_joint[body] for body in bodies]
    n, b = q.shape[0], len(bodies)
    rot, org, v0, om = np.empty((n, b, 3, 3)), np.empty((n, b, 3)), np.empty((n, b, 3)), np.empty((n, b, 3))
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for f in range(n):
        pin.forwardKinematics(pm, pd, q[f], qd[f])
        for k, jid in enumerate(joints):
            placement = pd.oMi[jid]
            rot[f, k], org[f, k] = placement.rotation, placement.translation
            velocity = pin.getVelocity(pm, pd, jid, world)  # linear: of the joint origin
            om[f, k] = velocity.angular
            v0[f, k] = velocity.linear - np.cross(velocity.angular, placement.translation)
    return rot, org, v0, om


def contact_model(skeleton: Any, subject: Any, table: Sequence[dict[str, str]] | None = None,
                  spheres: Sequence[str] | None = None) -> ContactModel:
    """The spheres of ``data/contact.csv`` (or ``table``, rows of the same columns) on both feet of
    a subject's skeleton (module doc); ``spheres`` keeps only those rows (by name). Sphere names
    are ``<row>_<side>``, e.g. ``heel_r``."""
    rows = list(read_table(TABLE) if table is None else table)
    if spheres is not None:
        unknown = [name for name in spheres if name not in {row["sphere"] for row in rows}]
        if unknown:
            raise InputError(f"unknown contact sphere(s) {', '.join(unknown)} (data/{TABLE} has "
                             f"{', '.join(row['sphere'] for row in rows)})")
        rows = [row for row in rows if row["sphere"] in spheres]
    landmarks = {(lm.parent, lm.name): np.asarray(lm.position, float) for lm in skeleton.landmarks}
    names, body_index, centres, radii = [], [], [], []
    params: dict[str, list[float]] = {name: [] for name in _COLUMNS}
    bodies = tuple(f"foot_{side}" for side in SIDES)
    for k, body in enumerate(bodies):
        side = body.rsplit("_", 1)[1]
        for row in rows:
            key = (body, f"{side}_{row['landmark']}")
            if key not in landmarks:
                raise DataFileError(f"data/{TABLE}: sphere '{row['sphere']}': the foot has no landmark '{row['landmark']}'")
            radius = parse_float(row, "radius_m", TABLE)
            sole = parse_float(row, "sole_y_pct_height", TABLE) / 100.0 * subject.height * subject.segment_factor(body)
            centre = landmarks[key].copy()
            centre[0] += parse_float(row, "along_x_radii", TABLE) * radius
            centre[1] = sole + radius
            names.append(f"{row['sphere']}_{side}")
            body_index.append(k)
            centres.append(centre)
            radii.append(radius)
            for name, column in _COLUMNS.items():
                params[name].append(parse_float(row, column, TABLE))
    return ContactModel(tuple(names), bodies, np.array(body_index), np.array(centres).T, np.array(radii),
                        ContactParameters(**{name: np.array(values) for name, values in params.items()}))


def model_contact(model: Any, spheres: Sequence[str] | None = None) -> ContactModel:
    """:func:`contact_model` of a :class:`lbmsk.model.multibody.Model` (its skeleton and subject)."""
    return contact_model(model.skeleton, model.subject, spheres=spheres)


def standing_pelvis_height(model: Any, contact: ContactModel) -> float:
    """pelvis_ty (m) at which, in the neutral posture, the spheres' lowest points touch the floor."""
    q = np.zeros(20)
    rot, org, _, _ = body_motion(model, contact.bodies, q[None], q[None])
    b = contact.body_index
    lowest = np.einsum("sij,js->is", rot[0, b], contact.centres)[1] + org[0, b, 1] - contact.radii
    return float(-lowest.min())


MAX_HEIGHT_SHIFT_M = 0.3


def weight_bearing_shift(model: Any, contact: ContactModel, time: np.ndarray, q: np.ndarray, qd: np.ndarray) -> float:
    """Δ (m) to add to pelvis_ty so that the feet's mean vertical contact force over the motion
    equals what the centre of mass needs, m (g + (v_com,y(T) - v_com,y(0)) / T): a measured motion
    carried onto the model's feet (its pelvis height comes from another model, whose soles lie
    elsewhere). Raises :class:`InputError` when no shift within ±0.3 m balances the weight."""
    # deferred for start-up: pinocchio 150 ms, scipy.optimize 60 ms
    import pinocchio as pin
    from scipy.optimize import brentq

    q, qd = np.atleast_2d(q), np.atleast_2d(qd)
    rot, org, v0, om = body_motion(model, contact.bodies, q, qd)
    pm, pd = model.pin_model, model.pin_model.createData()
    vcom = []
    for k in (0, -1):
        pin.centerOfMass(pm, pd, q[k], qd[k])
        vcom.append(float(pd.vcom[0][1]))
    span = float(time[-1] - time[0])
    g = float(np.linalg.norm(model.skeleton.gravity))
    target = model.total_mass * (g + ((vcom[1] - vcom[0]) / span if span > 0 else 0.0))
    up = np.array([0.0, 1.0, 0.0])

    def excess(shift: float) -> float:
        # a rigid lift: the origins rise and v0 = v_origin - ω × origin changes by -ω × (shift ŷ)
        moved_v0 = v0 - np.cross(om, shift * up)
        w = contact.sphere_wrenches_in_ground(rot, org + shift * up, moved_v0, om)
        return float(w[:, 1, :].sum(axis=1).mean() - target)

    low, high = -MAX_HEIGHT_SHIFT_M, MAX_HEIGHT_SHIFT_M
    if excess(low) < 0.0 or excess(high) > 0.0:
        raise InputError(f"the motion's feet cannot carry its weight on the floor y = 0 with a pelvis height shift "
                         f"within ±{MAX_HEIGHT_SHIFT_M:g} m: check the motion's pelvis_ty and the floor")
    return float(brentq(excess, low, high, xtol=1e-6))
