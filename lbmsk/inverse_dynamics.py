"""Inverse dynamics: motion (+ ground reaction forces) -> generalized forces, frame by frame.

Pipeline: low-pass the coordinates (zero-lag Butterworth, :mod:`lbmsk.filtering`), differentiate
them with quintic splines, resample and filter the external loads, then run Pinocchio's RNEA at
every frame with the loads passed through its external-force argument (spatial forces in the
joint frames).

Results: ``generalized_forces[:, i]`` in N for pelvis_tx/ty/tz and N*m for every rotation, in model
coordinate order. The six pelvis entries are the residual forces and moments that the external
loads failed to explain (the model has no trunk, arms or head, so they are never zero in gait).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from .coordinates import COORDINATE_NAMES, COORDINATES
from .errors import ExternalLoadsError, LbmskError
from .filtering import is_uniform, lowpass, resample, sample_rate, spline_derivatives
from .model import Model
from .motion import Motion

DEFAULT_LOWPASS_HZ = 6.0
DEFAULT_FILTER_ORDER = 4
ProgressCallback = Callable[[int, int], None]  # (frames done, frames in all)


@dataclasses.dataclass
class ExternalWrench:
    """A load on one body, on the motion's time base: ``force`` (N) and ``moment`` (N*m, about the
    ground origin), both in ground, shape (n, 3). moment = point x force + free torque."""

    body: str
    force: np.ndarray
    moment: np.ndarray
    name: str = ""


@dataclasses.dataclass
class InverseDynamicsResult:
    """Per frame: q (m, rad), qd (m/s, rad/s), qdd (m/s^2, rad/s^2) and the generalized forces
    (N, N*m), all (n, 20) in model coordinate order; ``time`` in s."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    generalized_forces: np.ndarray
    lowpass_hz: float | None
    notes: list[str] = dataclasses.field(default_factory=list)
    coordinate_names: tuple[str, ...] = COORDINATE_NAMES

    @property
    def names(self) -> tuple[str, ...]:
        return self.coordinate_names

    @property
    def labels(self) -> list[str]:
        """Output column labels: ``<coordinate>_force`` (N) or ``<coordinate>_moment`` (N*m)."""
        return [f"{c.name}_force" if c.translational else f"{c.name}_moment" for c in COORDINATES]

    @property
    def pelvis_residuals(self) -> np.ndarray:
        """(n, 6): residual forces (N) along ground X, Y, Z and moments (N*m) about the pelvis axes."""
        return self.generalized_forces[:, :6]

    def column(self, name: str) -> np.ndarray:
        return self.generalized_forces[:, self.coordinate_names.index(name)]


def wrenches_from_external_forces(forces, time: np.ndarray, lowpass_hz: float | None,
                                  order: int = DEFAULT_FILTER_ORDER) -> list[ExternalWrench]:
    """Express each :class:`lbmsk.external_loads.ExternalForce` as a wrench about the ground
    origin, low-pass it at its own sample rate (``lowpass_hz`` None or 0: no filter), and resample
    it onto ``time``. Filtering force and moment, rather than the centre of pressure, keeps the
    wrench well defined when the foot is unloaded (the COP is meaningless there)."""
    wrenches = []
    for ext in forces:
        if ext.point is None:
            raise ExternalLoadsError(f"external force '{ext.name}' on {ext.body} has no point of application")
        force = np.asarray(ext.force, dtype=float)
        moment = np.cross(np.asarray(ext.point, dtype=float), force)
        if ext.torque is not None:
            moment = moment + np.asarray(ext.torque, dtype=float)
        ft, data = np.asarray(ext.time, dtype=float), np.hstack([force, moment])
        half_step = 0.5 * (ft[-1] - ft[0]) / max(ft.size - 1, 1)
        if time[0] < ft[0] - half_step or time[-1] > ft[-1] + half_step:
            raise ExternalLoadsError(
                f"external force '{ext.name}' covers {ft[0]:g} to {ft[-1]:g} s, the motion {time[0]:g} to {time[-1]:g} s")
        if lowpass_hz:
            if not is_uniform(ft):
                uniform = np.linspace(ft[0], ft[-1], ft.size)
                data, ft = resample(ft, data, uniform), uniform
            data = lowpass(data, sample_rate(ft), lowpass_hz, order)
        on_time = resample(ft, data, np.clip(time, ft[0], ft[-1]))
        wrenches.append(ExternalWrench(ext.body, on_time[:, :3], on_time[:, 3:], ext.name))
    return wrenches


def _rotation_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations about a unit axis (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def joint_placements(model: Model, q: np.ndarray, joints: Sequence[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """ground_R_joint (n, 3, 3) and ground_p_joint (n, 3, m) of the named joints' frames for every frame
    of q (n, 20), vectorised over frames (the same tree as Pinocchio's forwardKinematics)."""
    n = q.shape[0]
    wanted = set(joints)
    placements: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    by_link: dict[str, tuple[np.ndarray, np.ndarray]] = {"ground": (np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3)))}
    for joint in model.skeleton.joints:
        coord = joint.coordinate
        rotation, position = by_link[joint.parent]
        position = position + rotation @ joint.origin
        axis = np.asarray(coord.axis)
        if coord.translational:
            position = position + (rotation @ axis) * q[:, coord.index, None]
        else:
            rotation = rotation @ _rotation_about(axis, q[:, coord.index])
        by_link[joint.child] = (rotation, position)
        if coord.name in wanted:
            placements[coord.name] = (rotation, position)
    return placements


def rnea_frames(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                wrenches: Sequence[ExternalWrench] = (), progress: ProgressCallback | None = None) -> np.ndarray:
    """Generalized forces (n, 20) from Pinocchio's RNEA at every frame, external wrenches applied
    through its ``fext`` argument (each expressed in its body's joint frame)."""
    n = q.shape[0]
    pm, pd = model.pin_model, model.pin_data
    tau = np.empty((n, pm.nv))
    q, qd, qdd = (np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd))
    if not wrenches:
        for k in range(n):
            tau[k] = pin.rnea(pm, pd, q[k], qd[k], qdd[k])
            if progress is not None and k % 2000 == 0:
                progress(k, n)
        return tau
    body_joint = model.body_joint
    unknown = [w.body for w in wrenches if w.body not in body_joint]
    if unknown:
        raise ExternalLoadsError(f"external loads on unknown bodies: {', '.join(unknown)} (model bodies: {', '.join(body_joint)})")
    joint_names = {w.body: model.skeleton.joints[body_joint[w.body] - 1].coordinate.name for w in wrenches}
    placements = joint_placements(model, q, list(joint_names.values()))
    # Sum the wrenches per joint, then express each in its joint frame: f_j = R^T f, n_j = R^T (n0 - p x f).
    local: dict[int, np.ndarray] = {}
    for w in wrenches:
        rotation, position = placements[joint_names[w.body]]
        rt = np.swapaxes(rotation, 1, 2)
        f_local = np.einsum("nij,nj->ni", rt, w.force)
        n_local = np.einsum("nij,nj->ni", rt, w.moment - np.cross(position, w.force))
        jid = body_joint[w.body]
        local[jid] = local.get(jid, 0.0) + np.hstack([f_local, n_local])
    fext = pin.StdVec_Force()
    for _ in range(pm.njoints):
        fext.append(pin.Force.Zero())
    # Views into the Force objects inside fext: writing them updates the loads in place (no allocation per frame).
    views = [(fext[jid].vector, np.ascontiguousarray(values)) for jid, values in local.items()]
    for k in range(n):
        for view, values in views:
            view[:] = values[k]
        tau[k] = pin.rnea(pm, pd, q[k], qd[k], qdd[k], fext)
        if progress is not None and k % 2000 == 0:
            progress(k, n)
    return tau


def kinematics(motion: Motion, lowpass_hz: float | None, order: int = DEFAULT_FILTER_ORDER) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filtered q and its spline derivatives (n, 20) each."""
    q = motion.q
    if lowpass_hz:
        if not is_uniform(motion.time):
            raise LbmskError(f"{motion.source or 'motion'}: time steps are not uniform, cannot low-pass filter (use --lowpass 0)")
        try:
            q = lowpass(q, sample_rate(motion.time), lowpass_hz, order)
        except ValueError as exc:
            raise LbmskError(f"{motion.source or 'motion'}: {exc}") from None
    return spline_derivatives(motion.time, q)


def inverse_dynamics(model: Model, motion, external_loads=None, lowpass: float | None = DEFAULT_LOWPASS_HZ, *,
                     filter_loads: bool = True, time_range: tuple[float | None, float | None] | None = None,
                     filter_order: int = DEFAULT_FILTER_ORDER, progress: ProgressCallback | None = None,
                     **mapping_options) -> InverseDynamicsResult:
    """Joint torques of a motion.

    ``motion``: a :class:`Motion`, a :class:`lbmsk.motion_io.Storage` or a path (.mot/.sto/.csv;
    ``mapping_options`` as :func:`lbmsk.motion.motion_from_storage`: profile, missing, in_degrees,
    source_hip_offset, source_model). ``external_loads``: None, an ExternalLoads XML path, or a
    list of :class:`lbmsk.external_loads.ExternalForce` / :class:`ExternalWrench`. ``lowpass``: Hz
    for the coordinates (None or 0: no filter); the loads are filtered at the same cutoff unless
    ``filter_loads`` is False. ``time_range``: (t0, t1) in s, applied after filtering the whole record.
    """
    from .motion import motion_from_storage
    from .motion_io import Storage, read_storage

    if isinstance(motion, (str, Path)):
        motion = read_storage(motion)
    if isinstance(motion, Storage):
        motion = motion_from_storage(motion, model, **mapping_options)
    elif mapping_options:
        raise LbmskError(f"mapping options {sorted(mapping_options)} apply to motion files, not to a Motion")
    q, qd, qdd = kinematics(motion, lowpass, filter_order)
    time = motion.time
    if time_range is not None:
        lo, hi = time_range
        keep = (time >= (-np.inf if lo is None else lo) - 1e-9) & (time <= (np.inf if hi is None else hi) + 1e-9)
        if keep.sum() < 1:
            raise LbmskError(f"time range {lo}..{hi} s is outside the motion ({time[0]:g} to {time[-1]:g} s)")
        time, q, qd, qdd = time[keep], q[keep], qd[keep], qdd[keep]
    wrenches = _wrenches(external_loads, time, lowpass if filter_loads else None, filter_order)
    tau = rnea_frames(model, q, qd, qdd, wrenches, progress)
    notes = list(motion.notes)
    return InverseDynamicsResult(time.copy(), q, qd, qdd, tau, lowpass or None, notes)


def _wrenches(external_loads, time: np.ndarray, lowpass_hz: float | None, order: int) -> list[ExternalWrench]:
    if external_loads is None:
        return []
    if isinstance(external_loads, (str, Path)):
        from .external_loads import read_external_loads

        external_loads = read_external_loads(external_loads)
    loads = list(external_loads)
    ready = [w for w in loads if isinstance(w, ExternalWrench)]
    raw = [f for f in loads if not isinstance(f, ExternalWrench)]
    return ready + wrenches_from_external_forces(raw, time, lowpass_hz, order)


def provenance_header(model: Model, inputs: Sequence[tuple[str, str | Path]] = (), **items) -> dict[str, str]:
    """Header items recording how a result was made: lbmsk version, subject, inputs and their SHA-256."""
    from ._version import __version__
    from .motion_io import file_sha256

    header = {"lbmsk_version": __version__, "subject": model.subject.describe()}
    for role, path in inputs:
        header[f"{role}_file"] = str(path)
        header[f"{role}_sha256"] = file_sha256(path)
    header.update({key: str(value) for key, value in items.items() if value is not None})
    return header


def write_inverse_dynamics(result: InverseDynamicsResult, path: str | Path, header: dict[str, str] | None = None) -> Path:
    """Write generalized forces as Storage v1 (.sto/.mot) or CSV (.csv), atomically, with a
    provenance header; columns ``<coordinate>_force`` (N) / ``<coordinate>_moment`` (N*m)."""
    from .motion_io import write_storage

    items = dict(header or {})
    items["lowpass_hz"] = f"{result.lowpass_hz:g}" if result.lowpass_hz else "none"
    if result.time.size > 1:
        items["sample_rate_hz"] = f"{sample_rate(result.time):.6g}"
    items["units"] = "forces in N, moments in N*m, time in s"
    for i, note in enumerate(result.notes, 1):
        items[f"note_{i}"] = note
    write_storage(path, result.time, result.labels, result.generalized_forces,
                  name="Inverse Dynamics Generalized Forces", in_degrees=False, header=items)
    return Path(path)
