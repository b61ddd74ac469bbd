"""Inverse dynamics: motion (+ ground reaction forces) -> generalized forces, frame by frame.

Pipeline: low-pass the coordinates (zero-lag Butterworth, :mod:`lbmsk.signal.filtering`), differentiate
them with quintic splines, resample and filter the external loads, then run Pinocchio's RNEA at
every frame with the loads passed through its external-force argument (spatial forces in the
joint frames).

Results: ``generalized_forces[:, i]`` in N for pelvis_tx/ty/tz and N*m for every rotation, in model
coordinate order. The six pelvis entries are the residual forces and moments that the external
loads failed to explain (the model has no trunk, arms or head, so they are never zero in gait).

With the upper body (``Subject(upper_body=True)``) and lumbar angles in the motion (``Motion.lumbar``)
the upper body moves on the prescribed lumbar joint (:mod:`lbmsk.dynamics.trunk`): the lumbar angles
are filtered and differentiated exactly as the coordinates, the pelvis entries include the posed upper
body's reaction, and ``lumbar_moments`` (n, 3) N*m are the lumbar joint's generalized forces.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Collection, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from lbmsk import _validate
from lbmsk.conventions import DEFAULT_FILTER_ORDER, DEFAULT_LOWPASS_HZ
from lbmsk.errors import ArgumentError, ExternalLoadsError, FilterError, InputError, TimeRangeWarning, refuse_path
from lbmsk.model.coordinates import COORDINATE_NAMES, COORDINATES
from lbmsk.model.loads import ExternalForce
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES
from lbmsk.model.motion import Motion
from lbmsk.model.multibody import Model
from lbmsk.model.upper_body import UpperBody
from lbmsk.signal.filtering import lowpass, resample, sample_rate, spline_derivatives, uniform_time_base

if TYPE_CHECKING:
    from lbmsk.dynamics.load_plausibility import LoadPlausibility

ProgressCallback = Callable[[int, int], None]  # (frames done, frames in all)
LUMBAR_MOMENT_LABELS: tuple[str, ...] = tuple(f"{name}_moment" for name in LUMBAR_COORDINATE_NAMES)


@dataclasses.dataclass
class ExternalWrench:
    """A load on one body, on the motion's time base: ``force`` (N) and ``moment`` (N*m, about the
    ground origin), both in ground, shape (n, 3). moment = point x force + free torque."""

    body: str
    force: np.ndarray
    moment: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        label = f"external wrench '{self.name or self.body}'"
        if not isinstance(self.body, str):
            raise ArgumentError(f"{label}: body", f"must be a body name (str), got {type(self.body).__name__}")
        for field in ("force", "moment"):
            value = _float_array(getattr(self, field), f"{label}: {field}")
            if value.ndim != 2 or value.shape[1] != 3:
                raise ArgumentError(f"{label}: {field}", f"must have shape (n, 3) (N or N*m in ground), got {value.shape}")
            _require_finite(value, f"{label}: {field}", "frame")
            setattr(self, field, value)
        if self.force.shape != self.moment.shape:
            raise ArgumentError(label, f"force {self.force.shape} and moment {self.moment.shape} differ in shape")


def _float_array(value, argument: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(argument, f"must be an array of numbers, got {type(value).__name__}") from None


def _require_finite(values: np.ndarray, argument: str, axis_name: str = "frame") -> None:
    """ArgumentError naming the first non-finite entry (its frame and column)."""
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        where = ", ".join(f"{axis_name if i == 0 else 'column'} {k}" for i, k in enumerate(bad[0]))
        raise ArgumentError(argument, f"{values[tuple(bad[0])]} at {where} (values must be finite)")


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
    unmeasured: tuple[str, ...] = ()  # the motion's coordinates its file did not determine (Motion.unmeasured)
    # The figures of the ground-reaction checks (lbmsk.dynamics.load_plausibility); None without loads.
    load_checks: LoadPlausibility | None = None
    # The prescribed lumbar joint (lbmsk.dynamics.trunk): the filtered angles (rad) and the lumbar
    # moments (N*m), each (n, 3) in LUMBAR_COORDINATE_NAMES order; None when the upper body is welded
    # (or the model has none). ``lumbar_origin`` says where the angles came from (for headers).
    lumbar: np.ndarray | None = None
    lumbar_moments: np.ndarray | None = None
    lumbar_origin: str = "none"
    upper_body_origin: str = ""  # the moving trunk's inertial parameters (lbmsk's HAT or a replacement); "" without

    @property
    def names(self) -> tuple[str, ...]:
        return self.coordinate_names

    @property
    def output_labels(self) -> list[str]:
        """The columns an output table has: :attr:`labels`, then ``lumbar_<dof>_moment`` (N*m, OpenSim's
        names) when the lumbar joint moved."""
        extra = list(LUMBAR_MOMENT_LABELS) if self.lumbar_moments is not None else []
        return self.labels + extra

    @property
    def output_values(self) -> np.ndarray:
        """(n, len(output_labels)): the generalized forces, then the lumbar moments when present."""
        if self.lumbar_moments is None:
            return self.generalized_forces
        return np.hstack([self.generalized_forces, self.lumbar_moments])

    @property
    def labels(self) -> list[str]:
        """Output column labels: ``<coordinate>_force`` (N) or ``<coordinate>_moment`` (N*m)."""
        return [f"{c.name}_force" if c.translational else f"{c.name}_moment" for c in COORDINATES]

    @property
    def pelvis_residuals(self) -> np.ndarray:
        """(n, 6): residual forces (N) along ground X, Y, Z and moments (N*m) about the pelvis axes."""
        return self.generalized_forces[:, :6]

    def column(self, name: str) -> np.ndarray:
        """A coordinate's generalized force (N or N*m), or a lumbar coordinate's moment (N*m)."""
        if self.lumbar_moments is not None and name in LUMBAR_COORDINATE_NAMES:
            return self.lumbar_moments[:, LUMBAR_COORDINATE_NAMES.index(name)]
        return self.generalized_forces[:, self.coordinate_names.index(name)]


def wrenches_from_external_forces(forces, time: np.ndarray, lowpass_hz: float | None,
                                  order: int = DEFAULT_FILTER_ORDER) -> list[ExternalWrench]:
    """Express each :class:`lbmsk.model.loads.ExternalForce` as a wrench about the ground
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
        base = uniform_time_base(ft)
        if base.kind == "rounded":  # e.g. OpenSim's GRF files: 600 Hz printed to 4 decimals
            ft = base.time
        half_step = 0.5 * (ft[-1] - ft[0]) / max(ft.size - 1, 1)
        if time[0] < ft[0] - half_step or time[-1] > ft[-1] + half_step:
            raise ExternalLoadsError(
                f"external force '{ext.name}' covers {ft[0]:g} to {ft[-1]:g} s, the motion {time[0]:g} to {time[-1]:g} s")
        if lowpass_hz:
            if base.kind == "irregular":
                data, ft = resample(ft, data, base.time), base.time
            try:
                data = lowpass(data, sample_rate(ft), lowpass_hz, order)
            except FilterError as exc:
                raise FilterError(f"external force '{ext.name}': {exc} (--no-filter-loads skips it)") from None
        if ft.shape == time.shape and np.array_equal(ft, time):
            on_time = data  # sampled with the motion: the interpolating spline would give the samples back
        else:
            on_time = resample(ft, data, np.clip(time, ft[0], ft[-1]))
        wrenches.append(ExternalWrench(ext.body, on_time[:, :3], on_time[:, 3:], ext.name))
    return wrenches


def _rotated(columns: list[np.ndarray], axis: np.ndarray, sin: np.ndarray, cos: np.ndarray) -> list[np.ndarray]:
    """rotation @ Rot(axis, angle) given sin and cos of the angle (n,). A rotation is held as its
    three columns, each (3, n): about a coordinate axis (every lbmsk joint) one column is shared
    unchanged and the other two mix, with no copying of the rest."""
    nonzero = np.flatnonzero(axis)
    if nonzero.size == 1 and abs(axis[nonzero[0]]) == 1.0:
        i = int(nonzero[0])
        j, k = (i + 1) % 3, (i + 2) % 3  # right-handed: Rot(e_i, a) maps e_j -> c e_j + s e_k
        s = sin if axis[i] > 0 else -sin
        out = list(columns)
        out[j] = cos * columns[j] + s * columns[k]
        out[k] = cos * columns[k] - s * columns[j]
        return out
    skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    local = np.eye(3)[:, :, None] + sin * skew[:, :, None] + (1.0 - cos) * (skew @ skew)[:, :, None]
    return [sum((columns[a] * local[a, b] for a in range(3)), np.zeros_like(columns[0])) for b in range(3)]


def _walk(model: Model, q: np.ndarray, links: set[str], rotate_leaves: bool = True):
    """Yield (joint, rotation columns (3 x (3, n)), origin (3, n)) for the joints whose child link
    is in ``links``, parents first: ground_R_joint and ground_p_joint of every frame of q (n, 20).
    ``rotate_leaves=False``: a joint with no child link in ``links`` yields its parent's rotation,
    which maps the joint's axis as its own does (a rotation leaves its axis fixed), unrotated."""
    n = q.shape[0]
    has_child = {joint.parent for joint in model.skeleton.joints if joint.child in links}
    rotated = [joint for joint in model.skeleton.joints if joint.child in links and not joint.coordinate.translational
               and (rotate_leaves or joint.child in has_child)]
    # sin and cos (the costliest step) only of the rotations on the way to the wanted links
    rotations = sorted({joint.coordinate.index for joint in rotated})
    rotated_children = {joint.child for joint in rotated}
    angles = np.ascontiguousarray(q[:, rotations].T)
    sines = dict(zip(rotations, np.sin(angles)))
    cosines = dict(zip(rotations, np.cos(angles)))
    unit = [np.repeat(np.eye(3)[:, b:b + 1], n, axis=1) for b in range(3)]
    by_link = {"ground": (unit, np.zeros((3, n)))}
    for joint in model.skeleton.joints:
        if joint.child not in links:
            continue
        coord = joint.coordinate
        columns, position = by_link[joint.parent]
        if joint.origin.any():
            position = position + sum(columns[b] * joint.origin[b] for b in range(3) if joint.origin[b])
        axis = np.asarray(coord.axis, dtype=float)
        if coord.translational:
            position = position + sum(columns[b] * axis[b] for b in range(3) if axis[b]) * q[:, coord.index]
        elif joint.child in rotated_children:
            columns = _rotated(columns, axis, sines[coord.index], cosines[coord.index])
        by_link[joint.child] = (columns, position)
        yield joint, columns, position


def _ancestor_links(model: Model, links: Sequence[str]) -> set[str]:
    """The given links and every link between them and ground."""
    parent = {joint.child: joint.parent for joint in model.skeleton.joints}
    out: set[str] = set()
    for link in links:
        while link in parent and link not in out:
            out.add(link)
            link = parent[link]
    return out


def joint_placements(model: Model, q: np.ndarray, joints: Sequence[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """ground_R_joint (n, 3, 3) and ground_p_joint (n, 3) in m of the named joints' frames for every
    frame of q (n, 20), vectorised over frames (the same tree as Pinocchio's forwardKinematics).
    Only the joints on the paths from ground to the named ones are computed."""
    child_of = {joint.coordinate.name: joint.child for joint in model.skeleton.joints}
    wanted = set(joints)
    placements = {}
    for joint, columns, position in _walk(model, q, _ancestor_links(model, [child_of[name] for name in wanted])):
        if joint.coordinate.name in wanted:
            placements[joint.coordinate.name] = (np.stack(columns, axis=2).transpose(1, 0, 2), position.T)
    return placements


def external_generalized_forces(model: Model, q: np.ndarray, wrenches: Sequence[ExternalWrench]) -> np.ndarray:
    """Q_ext (n, 20) = sum over loads of J_body(q)^T w: the generalized forces (N, N*m) that the
    external wrenches exert, from the world-frame joint axes a_i and origins p_i: a_i . (n0 - p_i x f)
    for a rotation, a_i . f for a translation, with (f, n0) the sum of the wrenches (force, moment
    about the ground origin) on the bodies beyond joint i."""
    _check_bodies(model, wrenches)
    n = q.shape[0]
    q_ext = np.zeros((n, model.nq))
    # In blocks of frames: every operation is per frame, so the numbers are those of one block,
    # and the temporaries (rotation columns and origins of every link, ~2 kB a frame) stay bounded.
    for start in range(0, n, EXTERNAL_CHUNK_FRAMES):
        stop = min(n, start + EXTERNAL_CHUNK_FRAMES)
        _external_block(model, q[start:stop], [(w.body, w.force[start:stop], w.moment[start:stop]) for w in wrenches],
                        q_ext[start:stop])
    return q_ext


EXTERNAL_CHUNK_FRAMES = 20_000


def _external_block(model: Model, q: np.ndarray, loads: Sequence[tuple[str, np.ndarray, np.ndarray]],
                    q_ext: np.ndarray) -> None:
    parent = {joint.child: joint.parent for joint in model.skeleton.joints}
    n = q.shape[0]
    # The loads beyond each link (those on it and on every link below it). Few links differ in that
    # set (both feet, one foot), so each set's summed wrench is computed once and shared.
    beyond: dict[str, tuple[int, ...]] = {}
    for i, (body, _, _) in enumerate(loads):
        link = body
        while link in parent:
            beyond[link] = (*beyond.get(link, ()), i)
            link = parent[link]
    sums: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
    # n0 - p x f, the moment about a joint's origin, is shared by the joints at one origin (hip,
    # ankle: an origin array is reused by _walk until an offset moves it; by_link keeps it alive).
    moments: dict[tuple[int, tuple[int, ...]], tuple[np.ndarray, ...]] = {}
    for joint, columns, position in _walk(model, q, set(beyond), rotate_leaves=False):
        key = beyond[joint.child]
        if key not in sums:  # (force, moment about the ground origin), each (3, n), contiguous rows
            force, moment = np.zeros((3, n)), np.zeros((3, n))
            for i in key:
                force += loads[i][1].T
                moment += loads[i][2].T
            sums[key] = (force, moment)
        f, n0 = sums[key]
        a = _world_axis(columns, joint.coordinate.axis)  # (3, n)
        if joint.coordinate.translational:
            q_ext[:, joint.coordinate.index] = a[0] * f[0] + a[1] * f[1] + a[2] * f[2]
            continue
        m = moments.get((id(position), key))
        if m is None:  # n0 - p x f
            p = position
            m = moments[(id(position), key)] = (n0[0] - (p[1] * f[2] - p[2] * f[1]), n0[1] - (p[2] * f[0] - p[0] * f[2]),
                                                n0[2] - (p[0] * f[1] - p[1] * f[0]))
        q_ext[:, joint.coordinate.index] = a[0] * m[0] + a[1] * m[1] + a[2] * m[2]


def _world_axis(columns: list[np.ndarray], axis) -> np.ndarray:
    """A joint's axis in ground (3, n) from its rotation columns: the column itself for a
    coordinate axis (every lbmsk joint), else the combination."""
    axis = np.asarray(axis, dtype=float)
    nonzero = np.flatnonzero(axis)
    if nonzero.size == 1 and axis[nonzero[0]] == 1.0:
        return columns[int(nonzero[0])]
    return sum((columns[b] * axis[b] for b in range(3) if axis[b]), np.zeros_like(columns[0]))


def _check_bodies(model: Model, wrenches: Sequence[ExternalWrench]) -> None:
    body_joint = model.body_joint
    unknown = [w.body for w in wrenches if w.body not in body_joint]
    if unknown:
        raise ExternalLoadsError(f"external loads on unknown bodies: {', '.join(unknown)} (model bodies: {', '.join(body_joint)})")


RNEA_CHUNK_FRAMES = 5000  # frames per rneaInParallel call (for progress reports on long trials)


def rnea_frames(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                wrenches: Sequence[ExternalWrench] = (), progress: ProgressCallback | None = None,
                method: str = "parallel") -> np.ndarray:
    """Generalized forces (n, 20) of every frame: the joint-space dynamics minus the generalized
    forces of the external wrenches.

    ``method="parallel"`` (default): Pinocchio's ``rneaInParallel`` over all frames (one thread per
    core) and the loads as J^T w, vectorised (:func:`external_generalized_forces`).
    ``method="fext"``: a loop over frames of ``pin.rnea`` with the loads passed through its
    external-force argument as spatial forces in the joint frames; the same numbers (tested to
    1e-9), about twice as slow.
    """
    q, qd, qdd = (np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd))
    if method == "fext":
        return _rnea_fext(model, q, qd, qdd, wrenches, progress)
    if method != "parallel":
        raise ArgumentError("method", f"unknown RNEA method '{method}' (expected 'parallel' or 'fext')")
    n = q.shape[0]
    tau = np.empty((n, model.nq))
    threads, pool = model.model_pool()
    for start in range(0, n, RNEA_CHUNK_FRAMES):
        stop = min(n, start + RNEA_CHUNK_FRAMES)
        block = np.empty((model.nq, stop - start), order="F")
        pin.rneaInParallel(threads, pool, q[start:stop].T, qd[start:stop].T, qdd[start:stop].T, block)
        tau[start:stop] = block.T
        if progress is not None:
            progress(stop, n)
    if wrenches:
        tau -= external_generalized_forces(model, q, wrenches)
    return tau


def _rnea_fext(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
               wrenches: Sequence[ExternalWrench], progress: ProgressCallback | None) -> np.ndarray:
    n = q.shape[0]
    pm, pd = model.pin_model, model.pin_data
    tau = np.empty((n, pm.nv))
    _check_bodies(model, wrenches)
    body_joint = model.body_joint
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
        if progress is not None and (k + 1) % RNEA_CHUNK_FRAMES == 0:
            progress(k + 1, n)
    if progress is not None:
        progress(n, n)
    return tau


def window_mask(time: np.ndarray, time_range: Sequence[float | None], warn: bool = True) -> np.ndarray:
    """Frames with t0 <= t <= t1 (s; None for an open end), to within 1e-9 s. The window is taken
    after filtering the whole record, so that its first and last frames are as accurate as the rest.
    A range that reaches more than half a frame beyond the record is clipped to it, saying so
    (``warn``: a :class:`~lbmsk.errors.TimeRangeWarning` naming the range kept); one that misses it
    entirely is refused."""
    lo, hi = _validate.time_range(time_range)
    lo = -np.inf if lo is None else lo
    hi = np.inf if hi is None else hi
    keep = (time >= lo - 1e-9) & (time <= hi + 1e-9)
    if not keep.any():
        raise InputError(f"time range {lo:g} to {hi:g} s is outside the motion ({time[0]:g} to {time[-1]:g} s)")
    half_step = 0.5 * (time[-1] - time[0]) / max(time.size - 1, 1)
    if warn and (lo < time[0] - half_step or hi > time[-1] + half_step):
        kept = time[keep]
        warnings.warn(f"time range {lo:g} to {hi:g} s reaches beyond the motion ({time[0]:g} to {time[-1]:g} s): "
                      f"kept {kept[0]:g} to {kept[-1]:g} s ({kept.size} frames)", TimeRangeWarning, stacklevel=2)
    return keep


@dataclasses.dataclass(frozen=True)
class Kinematics:
    """Filtered coordinates and their spline derivatives on a uniform time base: ``time`` (s, (n,)),
    ``q`` (m, rad), ``qd`` (m/s, rad/s), ``qdd`` (m/s^2, rad/s^2), each (n, 20) in model order;
    ``notes`` say how the time column was read (see :func:`uniform_motion`). ``lumbar``,
    ``lumbar_d``, ``lumbar_dd`` (n, 3; rad, rad/s, rad/s^2): the motion's lumbar angles filtered and
    differentiated the same way, or None."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    notes: tuple[str, ...] = ()
    lumbar: np.ndarray | None = None
    lumbar_d: np.ndarray | None = None
    lumbar_dd: np.ndarray | None = None


def uniform_motion(motion: Motion) -> Motion:
    """The motion on a uniform time base (:func:`lbmsk.signal.filtering.uniform_time_base`): a time
    column rounded to its printed precision becomes its exact grid; real jitter is resampled onto the
    uniform grid (cubic spline); exact times are kept as they are. A note says what was done."""
    base = uniform_time_base(motion.time)
    if base.kind == "exact":
        return motion
    q = motion.q if base.kind == "rounded" else resample(motion.time, motion.q, base.time)
    lumbar = motion.lumbar
    if lumbar is not None and base.kind != "rounded":
        lumbar = resample(motion.time, lumbar, base.time)
    assert base.note is not None  # None only for "exact"
    return Motion(base.time, q, source=motion.source, notes=[*motion.notes, base.note],
                  coordinate_names=motion.coordinate_names, unmeasured=motion.unmeasured, lumbar=lumbar,
                  lumbar_origin=motion.lumbar_origin)


def kinematics(motion: Motion, lowpass_hz: float | None, order: int = DEFAULT_FILTER_ORDER) -> Kinematics:
    """The motion on a uniform time base (:func:`uniform_motion`), low-passed at ``lowpass_hz``
    (None or 0: not filtered), and its velocities and accelerations from quintic splines."""
    motion = uniform_motion(motion)
    q, qd, qdd = _filtered_derivatives(motion, motion.q, lowpass_hz, order)
    if motion.lumbar is None:
        return Kinematics(motion.time, q, qd, qdd, tuple(motion.notes))
    # the lumbar angles separately, through the same filter and splines (the q columns stay bit-identical)
    lumbar, lumbar_d, lumbar_dd = _filtered_derivatives(motion, motion.lumbar, lowpass_hz, order)
    return Kinematics(motion.time, q, qd, qdd, tuple(motion.notes), lumbar, lumbar_d, lumbar_dd)


def _filtered_derivatives(motion: Motion, values: np.ndarray, lowpass_hz: float | None,
                          order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if lowpass_hz:
        try:
            values = lowpass(values, sample_rate(motion.time), lowpass_hz, order)
        except FilterError as exc:
            raise FilterError(f"{motion.source or 'motion'}: {exc}") from None
    try:
        return spline_derivatives(motion.time, values)
    except FilterError as exc:
        raise FilterError(f"{motion.source or 'motion'}: {exc}") from None


# Beyond these no lab records a body: pelvis translations (m) and rotations (rad).
MAX_TRANSLATION_M = 1e3
MAX_ROTATION_RAD = 2.0 * np.pi


def _check_physical_range(motion: Motion) -> None:
    """ArgumentError naming coordinate and frame for a value no body reaches (the arithmetic of
    inverse dynamics would overflow to NaN on it)."""
    limits = np.array([MAX_TRANSLATION_M if name in ("pelvis_tx", "pelvis_ty", "pelvis_tz") else MAX_ROTATION_RAD
                       for name in motion.coordinate_names])
    if motion.lumbar is not None and (np.abs(motion.lumbar) > MAX_ROTATION_RAD).any():
        k, j = (int(i) for i in np.argwhere(np.abs(motion.lumbar) > MAX_ROTATION_RAD)[0])
        raise ArgumentError("motion lumbar", f"{LUMBAR_COORDINATE_NAMES[j]} = {motion.lumbar[k, j]:.6g} rad at frame {k} "
                            f"(t = {motion.time[k]:g} s) is beyond any body's range (|value| > {MAX_ROTATION_RAD:g} rad)")
    if not (np.abs(motion.q) > limits).any():  # one pass over the table; the loop below words the error
        return
    for i, name in enumerate(motion.coordinate_names):
        limit = limits[i]
        beyond = np.flatnonzero(np.abs(motion.q[:, i]) > limit)
        if beyond.size:
            k = int(beyond[0])
            unit = "m" if limit == MAX_TRANSLATION_M else "rad"
            raise ArgumentError("motion q", f"{name} = {motion.q[k, i]:.6g} {unit} at frame {k} (t = {motion.time[k]:g} s) "
                                f"is beyond any body's range (|value| > {limit:g} {unit})")


def _lowpass_argument(lowpass_hz, argument: str = "lowpass") -> float | None:
    if lowpass_hz is None:
        return None
    if isinstance(lowpass_hz, bool) or not isinstance(lowpass_hz, (int, float, np.integer, np.floating)):
        raise ArgumentError(argument, f"must be a cutoff in Hz (a number) or None, got {lowpass_hz!r}")
    value = float(lowpass_hz)
    if not (value >= 0.0 and np.isfinite(value)):
        raise ArgumentError(argument, f"must be >= 0 Hz (0 or None: no filter), got {value:g}")
    return value


def inverse_dynamics(model: Model, motion: Motion,
                     external_loads: Sequence[ExternalForce | ExternalWrench] | None = None,
                     lowpass: float | None = DEFAULT_LOWPASS_HZ, *, filter_loads: bool = True,
                     time_range: tuple[float | None, float | None] | None = None,
                     filter_order: int = DEFAULT_FILTER_ORDER, progress: ProgressCallback | None = None,
                     accept_loads: Collection[str] = (), upper_body: UpperBody | None = None) -> InverseDynamicsResult:
    """Joint torques of a motion.

    ``motion``: a :class:`Motion` (from a file: :func:`lbmsk.io.motion.read_motion`).
    ``external_loads``: None or a sequence of :class:`lbmsk.model.loads.ExternalForce` /
    :class:`ExternalWrench` (from files: :func:`lbmsk.io.external_loads.read_external_loads` or
    :func:`~lbmsk.io.external_loads.external_loads_from_files`). ``lowpass``: Hz for the coordinates
    (None or 0: no filter); the loads are filtered at the same cutoff unless ``filter_loads`` is
    False. ``time_range``: (t0, t1) in s, applied after filtering the whole record. Files are not
    read here: a path is an ArgumentError naming the function that reads it.
    The loads are checked against the body and the motion first
    (:func:`lbmsk.dynamics.load_plausibility.check_load_plausibility`: COP on the foot, vertical force
    up and about the body weight); ``accept_loads`` names the checks to overrule ("cop_off_foot",
    "grf_vs_weight"), each then noted in the result.
    ``upper_body``: other inertial parameters for the moving trunk than the model's own HAT (e.g.
    :func:`lbmsk.model.source_mapping.source_upper_body`, the source model's torso); needs a model with
    the upper body, replaces its HAT in the dynamics (neutral lumbar angles when the motion has none)
    and is noted in the result (``upper_body_origin``).
    """
    if not isinstance(model, Model):
        raise ArgumentError("model", f"must be an lbmsk Model (lbmsk.build_model(subject)), got {type(model).__name__}")
    lowpass = _lowpass_argument(lowpass)
    filter_order = _validate.filter_order(filter_order)
    if time_range is not None:
        time_range = _validate.time_range(time_range)
    refuse_path(motion, "motion", "inverse_dynamics", "lbmsk.io.motion.read_motion(path, model)")
    if not isinstance(motion, Motion):
        raise ArgumentError("motion", f"must be a Motion (lbmsk.io.motion.read_motion or motion_from_storage), "
                            f"got {type(motion).__name__}")
    _check_physical_range(motion)
    notes_lumbar: list[str] = []
    if upper_body is not None:
        motion, notes_lumbar = _with_upper_body(model, motion, upper_body)
    if motion.lumbar is not None and model.anthropometry.upper_body is None:
        notes_lumbar.append(f"lumbar angles ignored: the model has no upper body ({', '.join(LUMBAR_COORDINATE_NAMES)} "
                            "pose the trunk of the --upper-body model)")
        motion = dataclasses.replace(motion, lumbar=None)
    kin = kinematics(motion, lowpass, filter_order)
    time, q, qd, qdd = kin.time, kin.q, kin.qd, kin.qdd
    lumbar: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    if kin.lumbar is not None and kin.lumbar_d is not None and kin.lumbar_dd is not None:
        lumbar = (kin.lumbar, kin.lumbar_d, kin.lumbar_dd)
    if time_range is not None:
        keep = window_mask(time, time_range)
        time, q, qd, qdd = time[keep], q[keep], qd[keep], qdd[keep]
        if lumbar is not None:
            lumbar = (lumbar[0][keep], lumbar[1][keep], lumbar[2][keep])
    wrenches = _wrenches(external_loads, time, lowpass if filter_loads else None, filter_order)
    checks = None
    notes = list(kin.notes)
    if external_loads is not None:
        # deferred for start-up: lbmsk.dynamics.load_plausibility 1 ms (it imports this module)
        from lbmsk.dynamics.load_plausibility import check_load_plausibility

        checks = check_load_plausibility(model, time, q, [f for f in external_loads if isinstance(f, ExternalForce)],
                                         accept_loads)
        notes += list(checks.notes)
    tau = rnea_frames(model, q, qd, qdd, wrenches, progress)
    notes += notes_lumbar
    lumbar_angles, lumbar_moments, origin = None, None, "none"
    if model.anthropometry.upper_body is not None:
        origin = "none: upper body welded to the pelvis in neutral standing"
    if lumbar is not None:
        # deferred for start-up: lbmsk.dynamics.trunk 1 ms (it imports this module)
        from lbmsk.dynamics.trunk import lumbar_dynamics

        trunk = lumbar_dynamics(model, q, qd, qdd, *lumbar, upper_body=upper_body)
        tau = tau + trunk.correction
        lumbar_angles, lumbar_moments = lumbar[0], trunk.moments
        origin = motion.lumbar_origin or "the motion's lumbar angles (Motion.lumbar)"
    hat = upper_body or model.anthropometry.upper_body
    return InverseDynamicsResult(time.copy(), q, qd, qdd, tau, lowpass or None, notes,
                                 unmeasured=tuple(motion.unmeasured), load_checks=checks,
                                 lumbar=lumbar_angles, lumbar_moments=lumbar_moments, lumbar_origin=origin,
                                 upper_body_origin="" if hat is None else _describe(hat))


def _describe(hat: UpperBody) -> str:
    com, centre = (", ".join(f"{float(x):.4f}" for x in v) for v in (hat.com, hat.joint_centre))
    return f"{hat.origin}: {hat.mass:.3f} kg, COM ({com}) m, lumbar joint centre ({centre}) m in the pelvis frame"


def _with_upper_body(model: Model, motion: Motion, upper_body) -> tuple[Motion, list[str]]:
    """The motion with lumbar angles (neutral when it has none) for other upper-body inertial parameters."""
    if not isinstance(upper_body, UpperBody):
        raise ArgumentError("upper_body", f"must be None or an UpperBody (lbmsk.model.upper_body), got {type(upper_body).__name__}")
    own = model.anthropometry.upper_body
    if own is None:
        raise ArgumentError("upper_body", "needs a model with the upper body (Subject(upper_body=True)) to replace")
    notes = [f"upper body inertia: {_describe(upper_body)}, in place of lbmsk's HAT ({own.mass:.3f} kg); "
             f"the model weighs {model.total_mass - own.mass + upper_body.mass:.3f} kg"]
    if motion.lumbar is None:
        notes.append("no lumbar angles: the replaced upper body stands neutral")
        motion = dataclasses.replace(motion, lumbar=np.zeros((motion.n_frames, len(LUMBAR_COORDINATE_NAMES))),
                                     lumbar_origin="none (neutral standing)")
    return motion, notes


def _wrenches(external_loads, time: np.ndarray, lowpass_hz: float | None, order: int) -> list[ExternalWrench]:
    if external_loads is None:
        return []
    refuse_path(external_loads, "external_loads", "inverse_dynamics",
                "lbmsk.io.external_loads.read_external_loads(path) (or external_loads_from_files)")
    try:
        loads = list(external_loads)
    except TypeError:
        raise ArgumentError("external_loads", "must be None or a list of ExternalForce / ExternalWrench, "
                            f"got {type(external_loads).__name__}") from None
    for i, load in enumerate(loads):
        if not isinstance(load, (ExternalWrench, ExternalForce)):
            raise ArgumentError(f"external_loads[{i}]", f"must be an ExternalForce or ExternalWrench, got {type(load).__name__}")
        if isinstance(load, ExternalWrench) and load.force.shape[0] != time.size:
            raise ArgumentError(f"external_loads[{i}]", f"wrench on {load.body} has {load.force.shape[0]} frames, "
                                f"the motion {time.size} (an ExternalWrench is on the motion's time base)")
    ready = [w for w in loads if isinstance(w, ExternalWrench)]
    raw = [f for f in loads if not isinstance(f, ExternalWrench)]
    return ready + wrenches_from_external_forces(raw, time, lowpass_hz, order)
