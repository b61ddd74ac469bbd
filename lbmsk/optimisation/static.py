"""Static optimisation: inverse-dynamics torques -> MTG activations, reserves and excitations.

Per frame, the 14 joint torques of inverse dynamics minus the passive torques (Eq. 5) are split
between the 28 MTGs (Eq. 12) by :mod:`lbmsk.optimisation`; the 6 pelvis generalized forces have no
MTG and are reported as residuals. Excitations come from inverting Eq. 9 (decision 11) with da/dt
from second-order central differences of the activations (optionally low-passed first; a spline
would ring where an MTG switches on or off); an excitation outside [0, 1] means the activation
history is faster than Eq. 9 allows, and is reported, not clipped. ``solver="dynamic"``
(:mod:`lbmsk.optimisation.dynamic`) instead couples the frames through Eq. 9 and returns
excitations in [0, 1] from its own backward differences (its Solution's ``excitations``).

A ``locked`` joint coordinate (one the motion does not determine, e.g. ankle_adduction under the
opensim profile, whose angle the mapping sets to 0) gives its MTGs no target: its inverse-dynamics
torque minus its passive torque is a constraint torque (``constraint_torques``), not muscle work,
so MTG + passive + reserve + constraint torques rebuild the inverse-dynamics torques at every joint.

Arrays: per-MTG (2, n, 14) with index 0 the "+" MTG (positive torque) and 1 the "-" MTG; joint
arrays (n, 14) in :data:`lbmsk.model.coordinates.JOINT_NAMES` order; torques in N*m, time in s.
"""

from __future__ import annotations

import dataclasses
import os
import time as _time
from collections.abc import Mapping, Sequence

import numpy as np

from lbmsk import _validate
from lbmsk._version import __version__
from lbmsk.errors import ArgumentError, ResourceLimitError, refuse_path
from lbmsk.io.generalized_forces import generalized_forces_from_storage
from lbmsk.model.coordinates import COORDINATE_NAMES, JOINT_NAMES, JOINT_SLICE, PELVIS_NAMES, locked_coordinates
from lbmsk.muscle.activation import excitation_from_activation
from lbmsk.muscle.parameters import MTGParameters
from lbmsk.muscle.torques import mtg_terms
from lbmsk.optimisation import Problem, RateLimits, Solution, solve
from lbmsk.signal.filtering import lowpass, sample_rate

RESERVE_REPORT_THRESHOLD_NM = 1e-3  # reserves above this count as "non-zero" in the report
EXCITATION_TOLERANCE = 1e-3  # excitations beyond [0, 1] by more than this count as saturated


@dataclasses.dataclass
class StaticOptimizationResult:
    time: np.ndarray  # s (n,)
    activations: np.ndarray  # (2, n, 14), in [0, 1]
    mtg_torques: np.ndarray  # (2, n, 14) N*m, a C
    passive_torques: np.ndarray  # (n, 14) N*m
    reserves: np.ndarray  # (n, 14) N*m
    excitations: np.ndarray  # (2, n, 14), not clipped
    residuals: np.ndarray  # (n, 6) pelvis generalized forces: N (tx, ty, tz), N*m (rotations)
    joint_torques: np.ndarray  # (n, 14) N*m, the inverse-dynamics torques
    solution: Solution
    timing: dict[str, float] = dataclasses.field(default_factory=dict)
    constraint_torques: np.ndarray | None = None  # (n, 14) N*m, tau_ID - tau_p at locked coordinates, 0 elsewhere
    locked: tuple[str, ...] = ()  # the locked joint coordinates

    def __post_init__(self) -> None:
        if self.constraint_torques is None:
            self.constraint_torques = np.zeros_like(self.reserves)

    @property
    def n_frames(self) -> int:
        return self.time.size

    def summary(self, *, include_timing: bool = True) -> dict:
        """Max reserve per DoF, saturation of excitations, solver, tolerances and timing (without
        ``timing_s`` when ``include_timing`` is False, so that equal inputs give equal summaries)."""
        n = max(self.n_frames, 1)
        outside = (self.excitations < -EXCITATION_TOLERANCE) | (self.excitations > 1.0 + EXCITATION_TOLERANCE)
        with_reserve = np.abs(self.reserves) > RESERVE_REPORT_THRESHOLD_NM
        assert self.constraint_torques is not None  # __post_init__ sets it
        summary = {
            "lbmsk_version": __version__,
            "frames": self.n_frames,
            "time_range_s": [float(self.time[0]), float(self.time[-1])] if self.n_frames else [],
            "solver": self.solution.solver,
            "solver_status": self.solution.status,
            "solver_settings": {k: v for k, v in self.solution.settings.items()},
            "cocontraction": self.solution.problem.cocontraction,
            "rate_limits": self.solution.problem.rate_limits is not None,
            "max_reserve_Nm": {name: float(np.abs(self.reserves[:, j]).max(initial=0.0)) for j, name in enumerate(JOINT_NAMES)},
            "frames_with_reserve": {name: int(with_reserve[:, j].sum()) for j, name in enumerate(JOINT_NAMES)},
            "reserve_threshold_Nm": RESERVE_REPORT_THRESHOLD_NM,
            "excitation_tolerance": EXCITATION_TOLERANCE,
            "percent_frames_excitation_outside_0_1": {
                "any": 100.0 * float(outside.any(axis=(0, 2)).sum()) / n,
                **{f"{name}_{d}": 100.0 * float(outside[i, :, j].sum()) / n
                   for i, d in enumerate(("pos", "neg")) for j, name in enumerate(JOINT_NAMES)},
            },
            "max_abs_residual": {name: float(np.abs(self.residuals[:, i]).max(initial=0.0)) for i, name in enumerate(PELVIS_NAMES)},
            "max_reconstruction_error_Nm": self.solution.equality_error,
            "excitation_range": {f"{name}_{d}": [float(self.excitations[i, :, j].min(initial=np.inf)),
                                                 float(self.excitations[i, :, j].max(initial=-np.inf))]
                                 for j, name in enumerate(JOINT_NAMES) for i, d in enumerate(("pos", "neg"))}
            if self.n_frames else {},
            "worst_excitation": self.worst_excitation(),
            "locked": list(self.locked),
            "max_constraint_torque_Nm": {name: float(np.abs(self.constraint_torques[:, JOINT_NAMES.index(name)]).max(initial=0.0))
                                         for name in self.locked},
        }
        if include_timing:
            summary["timing_s"] = self.timing
        return summary


    def worst_excitation(self) -> dict | None:
        """The excitation furthest outside [0, 1] beyond :data:`EXCITATION_TOLERANCE`: ``{"mtg":
        "<coordinate>_pos|neg", "value": u, "time_s": t}``, or None when all are inside."""
        u = self.excitations
        beyond = np.maximum(-u, u - 1.0)
        if beyond.size == 0 or beyond.max() <= EXCITATION_TOLERANCE:
            return None
        i, k, j = np.unravel_index(int(np.argmax(beyond)), beyond.shape)
        return {"mtg": f"{JOINT_NAMES[j]}_{('pos', 'neg')[i]}", "value": float(u[i, k, j]), "time_s": float(self.time[k])}


def activation_rates(time: np.ndarray, activations: np.ndarray, lowpass_hz: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(a, da/dt), (2, n, 14) each, da/dt in 1/s: second-order central differences (one-sided at the
    ends) of the activations, low-passed first when ``lowpass_hz`` is given (then a is the
    low-passed activation too, so that the Eq. 9 inverse uses one consistent history)."""
    a = activations
    if lowpass_hz:
        flat = a.transpose(1, 0, 2).reshape(time.size, -1)
        a = lowpass(flat, sample_rate(time), lowpass_hz).reshape(time.size, 2, -1).transpose(1, 0, 2)
    if time.size < 3:
        return a, (np.zeros_like(a) if time.size < 2 else np.gradient(a, time, axis=1))
    return a, np.gradient(a, time, axis=1, edge_order=2)


def static_optimization(params: MTGParameters, time: np.ndarray, q: np.ndarray, qd: np.ndarray,
                        generalized_forces: np.ndarray, *, solver: str = "exact",
                        weights: Mapping[str, float] | float | np.ndarray = 1.0, cocontraction: float = 0.0,
                        rate_limits: bool = False, reserve_weight: float | None = None,
                        excitation_lowpass_hz: float | None = None, locked: str | Sequence[str] = (),
                        **solver_settings) -> StaticOptimizationResult:
    """Static optimisation of one trial. ``q``, ``qd`` (n, 20) in model coordinates (m, rad, rad/s),
    ``generalized_forces`` (n, 20) from inverse dynamics (N, N*m). ``weights``: per-MTG activation
    weights (a number, a (2, 14) array, or selectors as :func:`lbmsk.muscle.overrides.per_mtg_array`).
    ``solver="dynamic"`` takes Eq. 9's time constants from ``params`` and the steps from ``time``;
    ``reserve_weight`` is then its reserve penalty W. ``locked``: joint coordinates (names, or
    comma-separated) whose torque is a constraint torque, not the MTGs' (module doc)."""
    # deferred for start-up: lbmsk.muscle.overrides 2 ms
    from lbmsk.muscle.overrides import per_mtg_array

    timing: dict[str, float] = {}
    start = _time.perf_counter()
    time, q, qd, generalized_forces = _checked_inputs(params, time, q, qd, generalized_forces)
    theta, omega = np.ascontiguousarray(q[:, JOINT_SLICE]), np.ascontiguousarray(qd[:, JOINT_SLICE])
    joint_torques = generalized_forces[:, JOINT_SLICE]
    lock = _locked_joints(locked)
    terms = mtg_terms(params, theta, omega)  # capacities and passive torques in one pass
    capacity, passive = terms.capacity, terms.passive
    if isinstance(weights, np.ndarray):
        weight_array = np.broadcast_to(weights, (2, len(JOINT_NAMES)))
    else:
        weight_array = per_mtg_array(weights, 1.0, "weights")
    _check_weights(weight_array)
    _validate.real(cocontraction, "cocontraction")
    if reserve_weight is not None:
        _validate.weight(reserve_weight, "reserve_weight", zero=False)
    if excitation_lowpass_hz is not None:
        _validate.non_negative(excitation_lowpass_hz, "excitation_lowpass_hz", "Hz")
    limits = None
    dynamic = solver == "dynamic"
    if dynamic:
        if rate_limits:
            raise ArgumentError("rate_limits", "solver 'dynamic' imposes Eq. 9 between frames itself: leave rate_limits off")
        if excitation_lowpass_hz:
            raise ArgumentError("excitation_lowpass_hz", "solver 'dynamic' determines the excitations itself (nothing to low-pass)")
        if time.size < 2:
            raise ArgumentError("time", "solver 'dynamic' needs at least two frames")
        solver_settings = {"dt": np.diff(time), "t_act": params.t_act, "t_deact": params.t_deact, **solver_settings}
        if reserve_weight is not None:
            solver_settings["reserve_penalty"] = reserve_weight
    if rate_limits:
        if time.size < 2:
            raise ArgumentError("time", "rate limits need at least two frames")
        _check_rate_limited_memory(time.size)
        limits = RateLimits(np.diff(time), params.t_act, params.t_deact)
    options = {} if reserve_weight is None or dynamic else {"reserve_weight": reserve_weight}
    demand = joint_torques - passive
    constraint = np.zeros_like(demand)
    constraint[:, lock] = demand[:, lock]
    demand[:, lock] = 0.0  # no target for the MTGs of a locked coordinate
    problem = Problem(capacity, demand, weight_array, cocontraction, limits, **options)
    timing["mtg_s"] = _time.perf_counter() - start
    solution = solve(problem, solver, **solver_settings)
    timing["solve_s"] = solution.solve_seconds
    start = _time.perf_counter()
    activations, mtg_torques, reserves = solution.activations, solution.mtg_torques, solution.reserves
    if lock:  # exactly 0 (the solvers return ~1e-9 for a zero target; a cocontraction reward, a pair that cancels)
        activations, mtg_torques, reserves = activations.copy(), mtg_torques.copy(), reserves.copy()
        activations[:, :, lock] = 0.0
        mtg_torques[:, :, lock] = 0.0
        reserves[:, lock] = 0.0
    if solution.excitations is not None:  # the dynamic solver's, from its own backward differences
        excitations = solution.excitations
        if lock:
            excitations = excitations.copy()
            excitations[:, :, lock] = 0.0
    else:
        smoothed, rates = activation_rates(time, activations, excitation_lowpass_hz)
        excitations = excitation_from_activation(smoothed, rates, params.t_act, params.t_deact)
    timing["excitations_s"] = _time.perf_counter() - start
    return StaticOptimizationResult(time, activations, mtg_torques, passive, reserves, excitations,
                                    generalized_forces[:, :6].copy(), joint_torques.copy(), solution, timing,
                                    constraint, tuple(JOINT_NAMES[j] for j in lock))


UNMEASURED_REASON = "not determined by the motion: the mapping set them to 0"


def locked_note(locked: Sequence[str], why: str = "locked") -> str:
    """The output header's line on the locked coordinates: which, why, and where their torque went."""
    return (f"{', '.join(locked)} ({why}): their torque (ID minus passive) is a constraint torque "
            "(constraint_torques), the MTGs get no target there")


def _locked_joints(locked) -> list[int]:
    """Joint indices (0-13) of the ``locked`` coordinates, or an ArgumentError naming the bad one."""

    if isinstance(locked, str) and locked.strip().lower() == "none":
        return []
    names = locked_coordinates(locked, "locked")
    pelvis = [name for name in names if name not in JOINT_NAMES]
    if pelvis:
        raise ArgumentError("locked", f"'{pelvis[0]}' is a pelvis coordinate: it has no MTG (its generalized force is "
                            "already a residual); lock joint coordinates only")
    return sorted(JOINT_NAMES.index(name) for name in names)


def _checked_inputs(params, time, q, qd, generalized_forces):
    """The arrays as float64, or an ArgumentError naming the argument, coordinate and frame."""

    if not isinstance(params, MTGParameters):
        raise ArgumentError("params", f"must be MTGParameters (lbmsk.muscle.parameters.mtg_parameters(subject)), got {type(params).__name__}")
    arrays = []
    for name, value in (("time", time), ("q", q), ("qd", qd), ("generalized_forces", generalized_forces)):
        try:
            arrays.append(np.asarray(value, dtype=float))
        except (TypeError, ValueError):
            raise ArgumentError(name, f"must be an array of numbers, got {type(value).__name__}") from None
    time = arrays[0]
    if time.ndim != 1 or time.size < 1:
        raise ArgumentError("time", f"must be a non-empty 1-D array (s), got shape {time.shape}")
    n = time.size
    for name, array in zip(("q", "qd", "generalized_forces"), arrays[1:]):
        if array.shape != (n, len(COORDINATE_NAMES)):
            raise ArgumentError(name, f"must have shape ({n}, {len(COORDINATE_NAMES)}) (frames x model coordinates), got {array.shape}")
        bad = np.argwhere(~np.isfinite(array))
        if bad.size:
            frame, column = (int(i) for i in bad[0])
            raise ArgumentError(name, f"{array[frame, column]} for {COORDINATE_NAMES[column]} at frame {frame}: values must be finite")
    bad = np.flatnonzero(~np.isfinite(time))
    if bad.size:
        raise ArgumentError("time", f"{time[bad[0]]} at frame {bad[0]}: times must be finite")
    back = np.flatnonzero(np.diff(time) <= 0.0)
    if back.size:
        k = int(back[0]) + 1
        raise ArgumentError("time", f"{float(time[k])!r} s at frame {k} is not after {float(time[k - 1])!r} s (time must increase strictly)")
    return tuple(arrays)


# Weights outside this range make the QP's Hessian so ill-conditioned that the solvers report nonsense.
MAX_WEIGHT = _validate.MAX_WEIGHT


def _check_weights(weights: np.ndarray) -> None:
    bad = np.argwhere(~(np.isfinite(weights) & (weights > 0.0) & (weights <= MAX_WEIGHT)))
    if bad.size:
        direction, joint = (int(i) for i in bad[0])
        raise ArgumentError("weights", f"{weights[direction, joint]:g} for {JOINT_NAMES[joint]}:{'+-'[direction]} "
                            f"(activation weights must be > 0 and at most {MAX_WEIGHT:g})")


# The rate-limited batched QP (Clarabel's KKT factorisation) was measured at about 120 kB per frame.
RATE_LIMITED_BYTES_PER_FRAME = 120_000


def _available_memory_bytes() -> float:
    import resource

    limits = [float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))]
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        limits.append(float(soft))
    return min(limits)


def _check_rate_limited_memory(n_frames: int) -> None:
    """Refuse up front a rate-limited problem that would not fit in half the available memory
    (it would abort the process instead of raising)."""
    need = RATE_LIMITED_BYTES_PER_FRAME * n_frames
    available = _available_memory_bytes()
    if need > 0.5 * available:
        raise ResourceLimitError(f"rate-limited static optimisation of {n_frames} frames needs about {need / 1e9:.1f} GB, "
                                 f"more than half the {available / 1e9:.1f} GB available: split the trial "
                                 "(--time-range) or drop --rate-limits")


def inputs_from_stored_torques(motion, torques, lowpass_hz: float | None,
                               time_range: tuple[float | None, float | None] | None = None,
                               profile: str = "none") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(time in s, q, qd, generalized forces) for :func:`static_optimization` from a motion and a
    stored inverse-dynamics result (``lbmsk so --torques``): q and qd from the motion filtered at
    ``lowpass_hz`` (as inverse dynamics filters them), the window ``time_range`` taken after
    filtering, and the torques (a :class:`lbmsk.io.storage.Storage`, read by
    :func:`lbmsk.io.storage_reader.read_storage`) interpolated at the kept frames
    (:func:`lbmsk.io.generalized_forces.generalized_forces_from_storage`). ``motion``: a
    :class:`lbmsk.model.motion.Motion`."""
    # deferred for start-up: lbmsk.dynamics.inverse 107 ms, lbmsk.io.storage 2 ms
    from lbmsk.dynamics.inverse import kinematics, window_mask
    from lbmsk.io.storage import Storage

    refuse_path(motion, "motion", "inputs_from_stored_torques", "lbmsk.io.motion.read_motion(path, model)")
    refuse_path(torques, "torques", "inputs_from_stored_torques", "lbmsk.io.storage_reader.read_storage(path)")
    if not isinstance(torques, Storage):
        raise ArgumentError("torques", f"must be a Storage (lbmsk.io.storage_reader.read_storage), got {type(torques).__name__}")
    kin = kinematics(motion, lowpass_hz)
    t, q, qd = kin.time, kin.q, kin.qd
    if time_range:
        keep = window_mask(t, tuple(time_range))
        t, q, qd = t[keep], q[keep], qd[keep]
    return t, q, qd, generalized_forces_from_storage(torques, t, profile=profile, counterparts=getattr(motion, "counterparts", None))
