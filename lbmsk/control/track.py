"""Tracking dynamic optimisation of a measured trial (paper §6.2: forward dynamic optimisation,
Eqs. 15-16 over the whole trial): ``lbmsk track``'s library API.

Given a motion (q(t) in model coordinates) and the measured external loads, find the states q, q̇,
a (20 + 20 + 28) and controls ȧ (28, Eq. 9 exactly, see :mod:`lbmsk.control.transcription`) on a
uniform mesh of ``nodes`` intervals that satisfy Eqs. 10-14 with the loads prescribed, stay within
Eq. 16's bounds (:mod:`lbmsk.control.bounds`) and minimise Eq. 15 (:mod:`lbmsk.control.weights`).
Six pelvis residual actuators (forces along ground X, Y, Z; moments about the pelvis axes) close
the balance where the loads and the model disagree; their cost keeps them small. Joint reserves
are off: every joint torque comes from the MTGs (Eq. 12). ``locked`` coordinates (those the motion
does not determine, :attr:`lbmsk.model.motion.Motion.unmeasured`, as ``lbmsk so`` locks them) are
held at their reference mean with q̇ = q̈ = 0, never rotated into another axis; the torque that holds
them is their MTGs' (reported). An ideal constraint torque, as ``so`` uses, would be an actuator the
cost does not see: measured on the shared walk it grew to 45 N·m at ankle eversion where static
optimisation's lock needs 3 N·m, so the MTGs hold the joint instead.

**The lumbar joint is prescribed.** With the upper body (``Subject(upper_body=True)``, the default of
``lbmsk track``) the head, arms and trunk (HAT) move on the lumbar joint (:mod:`lbmsk.model.lumbar`)
as the motion gives it: at every node the lumbar angles, and their first and second time derivatives
taken as the reference's are (low-pass, quintic spline), are parameters of the NLP; the pelvis link
carries its own inertia only and the HAT's reaction at the LJC (:func:`lbmsk.codegen.symbolic.rnea_branch_expr`)
enters the implicit dynamics (:mod:`lbmsk.control.transcription`). A motion without lumbar angles
holds the trunk at a constant posture (``lumbar_posture``, default neutral: the welded trunk). No MTG
acts at the lumbar joint (the paper has none for the trunk, and its muscles are not part of the model):
prescribing the joint and reporting the torque it needs (:attr:`TrackingResult.lumbar_moments`) is
what an ideal, residual-free torque actuator that tracks the measured trunk would do, and the trunk's
motion is then the measured one, not another unknown the residuals could trade against. On the shared
walk the trunk welded 19 deg off the measured posture left a 23 N·m RMS pelvis tilt residual.

Pipeline (:func:`tracking_problem`, then :func:`solve_tracking`):

1. inverse dynamics (:func:`lbmsk.dynamics.inverse.inverse_dynamics`: low-pass, spline derivatives,
   RNEA with the loads) over the window gives the reference q, q̇ and the initial guess of q̈ and
   the residuals;
2. ``static_optimization(..., solver="dynamic")`` on those torques gives activations Eq. 9 can
   realise: the initial guess of a and ȧ;
3. the NLP is built in CasADi from SX functions of one node mapped over the mesh, with the exact
   constraint Jacobian and Lagrangian Hessian derived once per node (:mod:`lbmsk.control.node_nlp`:
   4x and 2.5x faster than CasADi's whole-graph derivatives at 50 nodes, the same iterates), and
   solved by IPOPT with MUMPS (METIS ordering: measured twice as fast as the default on this banded
   KKT system); see :data:`ACCEPTABLE` for when a stalled solve counts as converged.

**Foot-floor contact** (``contact=``, a :class:`lbmsk.dynamics.foot_contact.ContactModel`; ``lbmsk
track --contact``): the ground reactions are the feet's smooth sphere-floor contact forces, functions
of (q, q̇) in the dynamics (:func:`lbmsk.control.transcription.contact_generalized_forces_expr`),
instead of prescribed; the measured loads, when given, only enter the cost (Wg, the
``ground_reaction`` weight of :mod:`lbmsk.control.weights`) and give the initial guess. The
reference's pelvis height is shifted so that the feet carry the body's weight on the floor
(:func:`lbmsk.dynamics.foot_contact.weight_bearing_shift`; ``pelvis_shift``), since a measured
pelvis height belongs to another model's feet. Without given weights, contact uses
:data:`CONTACT_WEIGHTS`: velocity tracking Wω = 1 instead of 0.01, because the contact forces
depend on velocities (Hunt-Crossley damping, the slip of the smooth friction) and trapezoidal
collocation leaves node-to-node alternations of q̇ almost free: on a motion lbmsk simulated with
contact, Wω = 0.01 let the fore-aft force ring by ±150 N from node to node (12 % body weight RMS),
Wω = 1 recovers every force component within 1.6 % body weight. The result holds the contact wrenches at the nodes
(:attr:`TrackingResult.ground_reactions`), written as ``grf.mot``.

Arrays on the mesh: time (N+1,) s; q, qd, qdd (N+1, 20) in model coordinate order (m, rad, ...);
per-MTG (2, N+1, 14) with index 0 the "+" MTG; residuals (N+1, 6) N and N·m; lumbar (N+1, 9) the
lumbar angles (rad), rates (rad/s) and accelerations (rad/s²), lumbar moments (N+1, 3) N·m.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import sys
import threading
import time as _time
from collections.abc import Callable, Collection, Iterator
from typing import Any

import numpy as np

from lbmsk import _validate
from lbmsk.control.bounds import Bounds
from lbmsk.control.bounds import bounds as eq16_bounds
from lbmsk.control.weights import TrackingWeights
from lbmsk.conventions import DEFAULT_FILTER_ORDER, DEFAULT_LOWPASS_HZ
from lbmsk.errors import ArgumentError, SolverError, refuse_path
from lbmsk.model.coordinates import COORDINATE_NAMES, N_COORDINATES, N_JOINT_COORDINATES

DEFAULT_NODES = 50
MIN_NODES = 2
MAX_NODES = 2000
DEFAULT_TOLERANCE = 1e-6
DEFAULT_MAX_ITER = 1000
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
# When IPOPT stalls: "Solved_To_Acceptable_Level" once, for 10 iterations in a row, the dynamics and
# defects hold to 1e-6, complementarity is 1e-6, the objective moves by less than 1e-7 relative and
# the dual infeasibility is below 1e-3 (the objective is O(10-100)). Eq. 8's torque-velocity curve has
# a kink at ω = 0 (its slope jumps when S != 1); where the optimum puts a joint at rest on it, the
# dual infeasibility cannot be driven to 1e-6: measured on the Gait2354 walk at 100 intervals, it
# cycled between 1.4e-4 and 2.3e-4 (ankle eversion, ω ≈ 1e-3 rad/s) for 1000 iterations while the
# cost stayed within 3e-8. Smoothing the kink made the Hessian indefinite and IPOPT much slower.
# Monotone barrier updates: on the Gait2354 walk with compiled derivatives, 31 iterations and 3.9 s at 50
# intervals and 39 and 14.3 s at 100, against 24 and 5.6 s and 48 and 20.4 s with the adaptive strategy
# (its quality-function oracle solves the KKT system several times per iteration; the probing and LOQO
# oracles took 62 iterations at 50 and did not converge at 100). With foot-floor contact the other way
# round: the walk at 50 intervals, monotone: 1000 iterations without converging; adaptive: converged in 224.
ACCEPTABLE = {"acceptable_tol": 1e-3, "acceptable_iter": 10, "acceptable_constr_viol_tol": 1e-6,
              "acceptable_compl_inf_tol": 1e-6, "acceptable_obj_change_tol": 1e-7}
_M = N_JOINT_COORDINATES
CONTACT_WEIGHTS = TrackingWeights(velocity=1.0)  # the default weights with contact (module doc)
# IPOPT's statuses when its callbacks were stopped: CasADi turns a KeyboardInterrupt in a callback
# into a C++ exception that IPOPT reports as "NonIpopt_Exception_Thrown" (measured: CasADi 3.8.2,
# its IPOPT 3.14), or, from an intermediate callback, "User_Requested_Stop" (lbmsk installs none).
INTERRUPTED = ("User_Requested_Stop",)


@contextlib.contextmanager
def _interrupts_seen() -> Iterator[list[int]]:
    """Record SIGINT and SIGTERM that reach a Python handler while the block runs, each then
    handled as before (Python's SIGINT handler raises KeyboardInterrupt, which CasADi swallows into
    an IPOPT status; ``lbmsk`` handles SIGTERM alike): IPOPT's return is then known to be an
    interruption, not a failure. Outside the main thread, records nothing (handlers are set only there)."""
    seen: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield seen
        return
    previous: dict[int, Callable[..., Any]] = {}

    def record(signum, frame):
        seen.append(signum)
        previous[signum](signum, frame)  # e.g. Python's SIGINT handler: raises KeyboardInterrupt

    for signum in (signal.SIGINT, signal.SIGTERM):
        current = signal.getsignal(signum)
        if callable(current):  # a Python handler (default or ignored signals stay as they are)
            previous[signum] = current
            signal.signal(signum, record)
    stderr = sys.stderr
    sys.stderr = _DropInterruptWarning(stderr)
    try:
        yield seen
    finally:
        sys.stderr = stderr
        for number, handler in previous.items():
            signal.signal(number, handler)


class _DropInterruptWarning:
    """sys.stderr without CasADi's line ``CasADi - <time> WARNING("KeyboardInterruptException") ...``
    (written in many pieces): an interrupted ``lbmsk track`` says so in one line of its own."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream
        self._held: str | None = None  # a CasADi line until its newline

    def write(self, text: str) -> int:
        if self._held is None and not text.startswith("CasADi"):
            return self._stream.write(text)
        self._held = (self._held or "") + text
        if "\n" in self._held:
            line, self._held = self._held, None
            if "KeyboardInterruptException" not in line:
                self._stream.write(line)
        return len(text)

    def flush(self) -> None:
        self._stream.flush()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@dataclasses.dataclass
class TrackingProblem:
    """One tracking problem on its mesh: everything :func:`solve_tracking` needs.

    ``time`` (N+1,) s, uniform; ``q_ref``/``qd_ref`` (N+1, 20) the reference; ``load_bodies`` the
    loaded bodies and ``wrenches`` (N+1, 6 len(load_bodies)) their force and moment about the
    ground origin (N, N·m, in ground) at the nodes; ``guess`` a dict of initial arrays (q, qd, qdd
    (N+1, 20), a, adot (N+1, 28), r (N+1, 6)); ``params`` the MTG parameters; ``bounds`` Eq. 16."""

    model: Any
    params: Any
    time: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    load_bodies: tuple[str, ...]
    wrenches: np.ndarray
    guess: dict[str, np.ndarray]
    weights: TrackingWeights = dataclasses.field(default_factory=TrackingWeights)
    bounds: Bounds | None = None
    tolerance: float = DEFAULT_TOLERANCE
    max_iter: int = DEFAULT_MAX_ITER
    print_level: int = 0
    notes: list[str] = dataclasses.field(default_factory=list)
    # generate and compile C for the node functions (lbmsk.control.node_nlp; cached), and evaluate
    # the nodes on two threads
    compile: bool = False
    parallel: bool = True
    ipopt_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    timing: dict[str, float] = dataclasses.field(default_factory=dict)
    locked: tuple[str, ...] = ()  # joint coordinates held at their reference mean (module doc)
    # phase messages (tracking_problem's progress): with compile, whether the C was compiled or loaded from cache
    progress: Callable[[str], None] | None = dataclasses.field(default=None, repr=False, compare=False)
    # (N+1, 9): the prescribed lumbar angles, rates, accelerations at the nodes (rad, rad/s, rad/s²), or
    # None when the model has no upper body (module doc); ``lumbar_source`` says where they came from
    lumbar: np.ndarray | None = None
    lumbar_source: str = ""
    # foot-floor contact (module doc): then ``load_bodies`` are contact.bodies and ``wrenches`` the
    # measured loads for the cost (zero columns without them); ``pelvis_shift_m`` the reference's shift
    contact: Any = None
    pelvis_shift_m: float = 0.0

    def __post_init__(self) -> None:
        self.tolerance = _validate.positive(self.tolerance, "tolerance", high=1.0)
        self.max_iter = _validate.integer(self.max_iter, "max_iter", 1)
        n = self.time.size
        if n < MIN_NODES + 1:
            raise ArgumentError("nodes", f"need at least {MIN_NODES} intervals, got {n - 1}")
        for name in ("q_ref", "qd_ref"):
            if getattr(self, name).shape != (n, N_COORDINATES):
                raise ArgumentError(name, f"must have shape ({n}, {N_COORDINATES}), got {getattr(self, name).shape}")
        if self.wrenches.shape != (n, 6 * len(self.load_bodies)):
            raise ArgumentError("wrenches", f"must have shape ({n}, {6 * len(self.load_bodies)}), got {self.wrenches.shape}")
        if self.lumbar is not None:
            self.lumbar = np.asarray(self.lumbar, dtype=float)
            if not has_upper_body(self.model):
                raise ArgumentError("lumbar", "the model has no upper body to move on the lumbar joint "
                                    "(Subject(upper_body=True))")
            if self.lumbar.shape != (n, 9) or not np.isfinite(self.lumbar).all():
                raise ArgumentError("lumbar", f"must be finite with shape ({n}, 9), got {self.lumbar.shape}")
        if self.bounds is None:
            self.bounds = eq16_bounds(self.model, self.params, self.q_ref)

    @property
    def lumbar_moving(self) -> bool:
        """Whether the lumbar joint leaves the neutral posture anywhere. When it does not, the NLP is
        built with the upper body welded (the branch at zero is that model exactly,
        tests/unit/codegen/test_lumbar_branch.py), so that a motion without lumbar angles gives the
        welded model's NLP byte for byte (the branch at zero has the same values but a larger graph),
        and its iterates."""
        return self.lumbar is not None and bool(np.any(self.lumbar))

    @property
    def nodes(self) -> int:
        """Mesh intervals N."""
        return self.time.size - 1

    @property
    def body_weight_n(self) -> float:
        return float(self.model.total_mass * np.linalg.norm(self.model.skeleton.gravity))


@dataclasses.dataclass
class TrackingResult:
    """The solution (or IPOPT's last iterate when ``success`` is False) on the problem's mesh."""

    problem: TrackingProblem
    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    activations: np.ndarray  # (2, N+1, 14)
    activation_rates: np.ndarray  # (2, N+1, 14) 1/s
    excitations: np.ndarray  # (2, N+1, 14), Eq. 9's exact inverse at the nodes, clipped to [0, 1]
    mtg_torques: np.ndarray  # (2, N+1, 14) N·m, a C
    joint_torques: np.ndarray  # (N+1, 14) N·m, Eq. 12 (passive included)
    residuals: np.ndarray  # (N+1, 6) N, N·m
    status: str
    success: bool
    iterations: int
    cost: float
    wall_time_s: float
    timing: dict[str, Any] = dataclasses.field(default_factory=dict)  # s; "ipopt_stats": IPOPT's own timings and counts
    excitation_clip: float = 0.0  # how far the unclipped excitations left [0, 1]
    # (N+1, 3) N·m: the generalized forces of the prescribed lumbar rotations (extension, bending,
    # rotation), and (N+1, 6) the upper body's wrench at the LJC (force N, moment N·m, pelvis frame);
    # None without the upper body
    lumbar_moments: np.ndarray | None = None
    lumbar_wrench: np.ndarray | None = None

    # with contact: (N+1, feet, 6) contact force (N) and moment about the ground origin (N·m), in ground
    ground_reactions: np.ndarray | None = None

    def held_excitations(self) -> np.ndarray:
        """(2, N+1, 14) excitations in [0, 1], each held over the interval before its node
        (:func:`lbmsk.muscle.activation.held_excitations`: Eq. 9's inverse at the interval's mean
        activation and mean rate), the reading of the written excitations
        (:data:`lbmsk.conventions.EXCITATION_ROWS_HELD`): a replay with ``lbmsk simulate --level
        excitation`` follows the trapezoidal activations to the transcriptions' difference."""
        # deferred for start-up: lbmsk.muscle.activation 5 ms
        from lbmsk.muscle.activation import held_excitations

        params = self.problem.params
        u = held_excitations(self.activations, np.diff(self.time), params.t_act, params.t_deact)
        return np.clip(u, 0.0, 1.0)

    def max_locked_torques(self) -> dict[str, float]:
        """Peak |joint torque| (N·m, its MTGs') that holds each locked coordinate."""
        return {name: float(np.abs(self.joint_torques[:, COORDINATE_NAMES.index(name) - 6]).max(initial=0.0))
                for name in self.problem.locked}

    def tracking_rms(self) -> dict[str, float]:
        """RMS of q - q_ref per coordinate over the nodes: degrees for rotations, m for translations."""
        err = self.q - self.problem.q_ref
        rms = np.sqrt(np.mean(err ** 2, axis=0))
        return {name: float(rms[i] if i < 3 else np.degrees(rms[i])) for i, name in enumerate(COORDINATE_NAMES)}

    def summary(self) -> dict[str, Any]:
        """What summary.json holds (see :mod:`lbmsk.control.track_summary`; written by :mod:`lbmsk.outputs.tracking`)."""
        # deferred for start-up: lbmsk.control.track_summary 1 ms
        from lbmsk.control.track_summary import summary

        return summary(self)


def has_upper_body(model: Any) -> bool:
    """Whether the model carries the upper body (then tracking moves it on the prescribed lumbar joint)."""
    # deferred for start-up: lbmsk.model.upper_body 2 ms
    from lbmsk.model.upper_body import UPPER_BODY_LINK

    return any(body.link.name == UPPER_BODY_LINK for body in model.skeleton.fixed_bodies)


def lumbar_reference(motion: Any, lowpass: float | None, time_range: tuple[float | None, float | None] | None,
                     t: np.ndarray, filter_order: int = DEFAULT_FILTER_ORDER) -> np.ndarray:
    """(len(t), 9): the motion's lumbar angles (``motion.lumbar`` (n, 3) rad) and their first and second
    derivatives at times ``t``, exactly as inverse dynamics takes them and the coordinates'
    (:func:`lbmsk.dynamics.inverse.kinematics`: uniform time base, zero-lag low-pass at ``lowpass`` Hz,
    quintic spline derivatives, window after filtering), then interpolated linearly onto ``t`` as the
    reference is."""
    # deferred for start-up: lbmsk.dynamics.inverse 177 ms
    from lbmsk.dynamics.inverse import kinematics, window_mask

    if getattr(motion, "lumbar", None) is None:
        raise ArgumentError("motion", "has no lumbar angles (Motion.lumbar is None)")
    kin = kinematics(motion, lowpass, filter_order)
    assert kin.lumbar is not None and kin.lumbar_d is not None and kin.lumbar_dd is not None
    values, time = np.hstack([kin.lumbar, kin.lumbar_d, kin.lumbar_dd]), kin.time
    if time_range is not None:
        keep = window_mask(time, time_range, warn=False)
        time, values = time[keep], values[keep]
    return _window(time, values, t)


def _window(values_time: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Columns of ``values`` (n, k) linearly interpolated at ``t``."""
    return np.column_stack([np.interp(t, values_time, values[:, j]) for j in range(values.shape[1])])


def tracking_problem(model: Any, motion: Any, external_loads: Any = None, *, nodes: int = DEFAULT_NODES,
                     time_range: tuple[float | None, float | None] | None = None,
                     lowpass: float | None = DEFAULT_LOWPASS_HZ, filter_loads: bool = True, params: Any = None,
                     weights: TrackingWeights | None = None, tolerance: float = DEFAULT_TOLERANCE,
                     max_iter: int = DEFAULT_MAX_ITER, progress: Callable[[str], None] | None = None,
                     free_floating: bool = False, accept_loads: Collection[str] = (),
                     locked: Collection[str] | None = None,
                     lumbar_posture: np.ndarray | None = None, contact: Any = None,
                     pelvis_shift: float | str = "auto") -> TrackingProblem:
    """The tracking problem of a trial: ``motion`` and ``external_loads`` as
    :func:`lbmsk.dynamics.inverse.inverse_dynamics` takes them (a Motion; None or a list of
    ExternalForce/ExternalWrench, read from files by :mod:`lbmsk.io`), ``time_range`` (t0, t1) s the
    window, ``nodes`` the mesh intervals N over it; ``params`` MTG parameters (default: the
    model's subject's). Runs inverse dynamics and dynamic static optimisation for the reference
    and the initial guess (module doc). Without loads the body floats free (its weight carried by
    the pelvis residuals): refused unless ``free_floating``. ``accept_loads`` as inverse dynamics takes it.
    ``locked``: joint coordinates held at their reference mean (default: those the motion does not
    determine, ``motion.unmeasured``; ``()`` locks nothing). With the upper body the lumbar joint is
    prescribed (module doc): from ``motion.lumbar`` when the motion has it, else held at
    ``lumbar_posture`` (3,) rad (extension, bending, rotation; default neutral, the welded trunk). ``contact``: foot-floor contact
    (module doc; the loads are then optional and tracked, not prescribed), ``pelvis_shift`` m added
    to the reference's pelvis_ty, or "auto" (the feet carry the weight)."""
    # deferred for start-up: lbmsk.dynamics.inverse 177 ms, lbmsk.muscle.parameters 30 ms, lbmsk.optimisation.static 392 ms
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.muscle.parameters import mtg_parameters
    from lbmsk.optimisation.static import static_optimization

    if isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)) or not MIN_NODES <= nodes <= MAX_NODES:
        raise ArgumentError("nodes", f"must be an integer from {MIN_NODES} to {MAX_NODES}, got {nodes!r}")
    if weights is not None and not isinstance(weights, TrackingWeights):
        raise ArgumentError("weights", f"must be TrackingWeights (lbmsk.control.weights), got {type(weights).__name__}")
    # checked before the inverse dynamics and static optimisation they would otherwise wait for
    _validate.positive(tolerance, "tolerance", high=1.0)
    _validate.integer(max_iter, "max_iter", 1)
    params = mtg_parameters(model.subject) if params is None else params
    say = progress or (lambda message: None)
    start = _time.perf_counter()
    say("inverse dynamics")
    # The loads are kept as read (ExternalForce) so that they can be resampled onto the mesh below.
    refuse_path(motion, "motion", "tracking_problem", "lbmsk.io.motion.read_motion(path, model)")
    refuse_path(external_loads, "external_loads", "tracking_problem", "lbmsk.io.external_loads.read_external_loads(path)")
    loads = None if external_loads is None else list(external_loads)
    if contact is not None and free_floating:
        raise ArgumentError("free_floating", "contradicts contact (the feet stand on the floor)")
    if not loads and not free_floating and contact is None:
        raise ArgumentError("external_loads", "none given: tracking without ground reactions has the pelvis residuals "
                            "carry the body's weight; give the loads (--loads/--grf), or free_floating=True "
                            "(--free-floating) to ask for a free-floating body")
    ident = inverse_dynamics(model, motion, loads, lowpass, filter_loads=filter_loads, time_range=time_range,
                             accept_loads=accept_loads)
    if ident.time.size < 2:
        raise ArgumentError("time_range", f"keeps {ident.time.size} frame(s) of the motion: tracking needs at least two")
    shift = 0.0
    if contact is not None:
        ident, shift = _contact_reference(model, ident, contact, pelvis_shift, measured=bool(loads))
    timing = {"inverse_dynamics_s": _time.perf_counter() - start}
    t = np.linspace(ident.time[0], ident.time[-1], int(nodes) + 1)
    q_ref, qd_ref = _window(ident.time, ident.q, t), _window(ident.time, ident.qd, t)
    bodies, wrenches = _node_wrenches(loads, t, lowpass if filter_loads else None)
    if contact is not None:
        bodies, wrenches = _measured_on_feet(contact, bodies, wrenches, t.size)
    say("dynamic static optimisation (initial guess)")
    start = _time.perf_counter()
    lock = tuple(getattr(motion, "unmeasured", ())) if locked is None else tuple(locked)
    unknown = [name for name in lock if name not in COORDINATE_NAMES[6:]]
    if unknown:
        raise ArgumentError("locked", f"not joint coordinates: {', '.join(unknown)}")
    so = static_optimization(params, ident.time, ident.q, ident.qd, ident.generalized_forces, solver="dynamic",
                             locked=lock)
    timing["initial_guess_so_s"] = _time.perf_counter() - start
    a_frames = np.concatenate([so.activations[0], so.activations[1]], axis=1)  # (n, 28)
    a = np.clip(_window(ident.time, a_frames, t), 0.0, 1.0)
    guess = {"q": q_ref.copy(), "qd": qd_ref.copy(), "qdd": _window(ident.time, ident.qdd, t), "a": a,
             "adot": np.gradient(a, t, axis=0), "r": _window(ident.time, ident.generalized_forces[:, :6], t)}
    lumbar, lumbar_source, lumbar_notes = _prescribed_lumbar(model, motion, lowpass, time_range, t, lumbar_posture)
    default = TrackingWeights() if contact is None else CONTACT_WEIGHTS
    problem = TrackingProblem(model, params, t, q_ref, qd_ref, bodies, wrenches, guess,
                              weights or default, None, tolerance, max_iter,
                              notes=list(ident.notes) + lumbar_notes, locked=lock, lumbar=lumbar,
                              lumbar_source=lumbar_source, progress=progress, contact=contact, pelvis_shift_m=shift)
    if contact is not None:
        problem.notes.append(f"foot-floor contact ({contact.n_spheres} spheres, data/contact.csv): the reference's "
                             f"pelvis_ty shifted by {1000.0 * shift:+.1f} mm so that the feet carry the weight"
                             + ("; the measured loads are tracked (weight ground_reaction), not prescribed" if loads
                                else "; no measured loads"))
    if problem.lumbar_moving:  # the residuals' guess from this model's own balance (the ID's has the trunk welded)
        problem.guess["r"] = reference_residuals(problem, guess["q"], guess["qd"], guess["qdd"])
    assert problem.bounds is not None  # __post_init__ sets it
    outside = problem.bounds.outside_range(q_ref, COORDINATE_NAMES)
    if outside:
        problem.notes.append("the reference leaves Table 4's range of motion at " + ", ".join(
            f"{name} (by {np.degrees(v):.1f} deg)" for name, v in outside.items()) + ": tracking stops at the bound")
    if lock:
        problem.notes.append("locked (held at the reference mean by their MTGs, as the motion does not "
                             "determine them): " + ", ".join(lock))
        index = [COORDINATE_NAMES.index(name) for name in lock]
        problem.guess["q"][:, index] = problem.q_ref[:, index].mean(axis=0)
        problem.guess["qd"][:, index] = 0.0
        problem.guess["qdd"][:, index] = 0.0
    problem.guess["q"] = problem.bounds.clip_q(problem.guess["q"])
    problem.guess["qd"] = problem.bounds.clip_qd(problem.guess["qd"])
    problem.guess["adot"] = np.clip(problem.guess["adot"], problem.bounds.rate_lower, problem.bounds.rate_upper)
    problem.timing = timing
    return problem


def _prescribed_lumbar(model: Any, motion: Any, lowpass: float | None,
                       time_range: tuple[float | None, float | None] | None, t: np.ndarray,
                       posture: np.ndarray | None) -> tuple[np.ndarray | None, str, list[str]]:
    """(the (N+1, 9) lumbar parameters or None, their source, notes) of :func:`tracking_problem`."""
    measured = getattr(motion, "lumbar", None)
    if not has_upper_body(model):
        if posture is not None:
            raise ArgumentError("lumbar_posture", "the model has no upper body (Subject(upper_body=True))")
        notes = ["the motion's lumbar angles are not used: the model has no upper body"] if measured is not None else []
        return None, "", notes
    if measured is not None:
        if posture is not None:
            raise ArgumentError("lumbar_posture", "the motion has lumbar angles of its own: give one or the other")
        return lumbar_reference(motion, lowpass, time_range, t), "motion", [
            "lumbar joint prescribed from the motion's lumbar angles (no MTG acts there; lumbar_moments is the torque it needs)"]
    angles = np.zeros(3) if posture is None else np.asarray(posture, dtype=float)
    if angles.shape != (3,) or not np.isfinite(angles).all():
        raise ArgumentError("lumbar_posture", f"must be 3 finite angles in rad (extension, bending, rotation), got {angles!r}")
    values = np.zeros((t.size, 9))
    values[:, :3] = angles
    source = "neutral" if posture is None else "constant"
    what = "neutral (the upper body as welded)" if posture is None else \
        "constant at " + ", ".join(f"{np.degrees(a):.1f}" for a in angles) + " deg"
    return values, source, [f"the motion has no lumbar angles: the lumbar joint is held {what}"]


def reference_residuals(problem: TrackingProblem, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """(N+1, 6) N, N·m: the pelvis residuals that balance the problem's model (with the prescribed lumbar
    joint, its loads) at the nodes for the kinematics q, q̇, q̈ (N+1, 20): the first six rows of
    :func:`lbmsk.control.transcription.implicit_dynamics_function` with r = 0 (they do not depend on a)."""
    # deferred for start-up: lbmsk.control.transcription 2 ms
    from lbmsk.control import transcription as T

    n1 = problem.time.size
    lumbar = problem.lumbar_moving
    contact = problem.contact
    prescribed = problem.load_bodies if contact is None else ()  # with contact the loads are only tracked
    dyn = T.implicit_dynamics_function(problem.model.skeleton, problem.params, prescribed, 1.0, lumbar=lumbar,
                                       contact=contact)
    w = problem.wrenches.T if contact is None else np.zeros((0, n1))
    args = [q.T, qd.T, qdd.T, np.zeros((T.N_MTG, n1)), np.zeros((T.N_RESIDUALS, n1)), w]
    if lumbar:
        assert problem.lumbar is not None
        args.append(problem.lumbar.T)
    return np.asarray(dyn.map(n1)(*args)).T[:, :T.N_RESIDUALS].copy()


def _contact_reference(model: Any, ident: Any, contact: Any, pelvis_shift: float | str, measured: bool):
    """(inverse dynamics on the shifted reference, shift m): pelvis_ty shifted (module doc); without
    measured loads the generalized forces are recomputed with the contact wrenches of the shifted
    reference (the initial guess of the residuals and, through static optimisation, of a)."""
    # deferred for start-up: lbmsk.dynamics.foot_contact 5 ms, pinocchio 150 ms
    import pinocchio as pin

    from lbmsk.dynamics.foot_contact import weight_bearing_shift

    if isinstance(pelvis_shift, str):
        if pelvis_shift != "auto":
            raise ArgumentError("pelvis_shift", f"must be a number (m) or 'auto', got {pelvis_shift!r}")
        shift = weight_bearing_shift(model, contact, ident.time, ident.q, ident.qd)
    else:
        shift = _validate.real(pelvis_shift, "pelvis_shift", unit="m", low=-1.0, high=1.0)
    q = ident.q.copy()
    q[:, COORDINATE_NAMES.index("pelvis_ty")] += shift
    forces = ident.generalized_forces
    if not measured:
        w = contact.wrenches(model, q, ident.qd)  # (n, feet, 6)
        pm, pd = model.pin_model, model.pin_model.createData()
        joints = [model.body_joint[body] for body in contact.bodies]
        forces = np.empty_like(q)
        for k in range(q.shape[0]):
            pin.forwardKinematics(pm, pd, q[k])
            fext = pin.StdVec_Force()
            for _ in range(pm.njoints):
                fext.append(pin.Force.Zero())
            for b, jid in enumerate(joints):
                fext[jid] = pd.oMi[jid].actInv(pin.Force(w[k, b, :3], w[k, b, 3:]))
            forces[k] = pin.rnea(pm, pd, q[k], ident.qd[k], ident.qdd[k], fext)
    return dataclasses.replace(ident, q=q, generalized_forces=forces), float(shift)


def _measured_on_feet(contact: Any, bodies: tuple[str, ...], wrenches: np.ndarray, n: int) -> tuple[tuple[str, ...], np.ndarray]:
    """The measured wrenches (N+1, 6 per body) rearranged onto ``contact.bodies`` (zeros without loads);
    a load on another body is an :class:`ArgumentError` (contact replaces the loads on the feet)."""
    out = np.zeros((n, 6 * len(contact.bodies)))
    for b, body in enumerate(bodies):
        if body not in contact.bodies:
            raise ArgumentError("external_loads", f"a load on '{body}': with contact only loads on the feet "
                                f"({', '.join(contact.bodies)}) can be tracked")
        k = contact.bodies.index(body)
        out[:, 6 * k: 6 * k + 6] += wrenches[:, 6 * b: 6 * b + 6]
    return tuple(contact.bodies), out


def _node_wrenches(loads, t: np.ndarray, lowpass_hz: float | None) -> tuple[tuple[str, ...], np.ndarray]:
    """(loaded bodies, (N+1, 6 per body) force and moment about the ground origin) at the nodes,
    the loads filtered at their own rate as inverse dynamics filters them."""
    # deferred for start-up: lbmsk.dynamics.inverse 177 ms
    from lbmsk.dynamics.inverse import ExternalWrench, wrenches_from_external_forces

    if not loads:
        return (), np.zeros((t.size, 0))
    if any(isinstance(load, ExternalWrench) for load in loads):
        raise ArgumentError("external_loads", "give ExternalForce objects (or an ExternalLoads XML): an ExternalWrench "
                            "is on the motion's frames, the tracking mesh needs the loads resampled")
    wrench_list = wrenches_from_external_forces(loads, t, lowpass_hz)
    bodies = tuple(dict.fromkeys(w.body for w in wrench_list))
    wrenches = np.zeros((t.size, 6 * len(bodies)))
    for w in wrench_list:
        b = bodies.index(w.body)
        wrenches[:, 6 * b: 6 * b + 3] += w.force
        wrenches[:, 6 * b + 3: 6 * b + 6] += w.moment
    return bodies, wrenches


def _nlp(problem: TrackingProblem):
    """(NodeNLP, lbx, ubx, lbg, ubg, x0) of the problem: the variables are the (122, N+1) matrix of
    :data:`lbmsk.control.transcription.NODE_LAYOUT` columns (column-major); the path rows per node are
    the 20 dynamics rows then the 56 Eq. 9 rate rows, then come the trapezoidal defects
    (:mod:`lbmsk.control.node_nlp`)."""
    # deferred for start-up: lbmsk.codegen.symbolic 33 ms, lbmsk.control.transcription 2 ms, lbmsk.control.node_nlp 3 ms
    from lbmsk.codegen.symbolic import require_casadi
    from lbmsk.control import transcription as T
    from lbmsk.control.node_nlp import node_nlp

    cs = require_casadi()
    n1, h = problem.time.size, float(problem.time[1] - problem.time[0])
    sl = T.node_slices()
    weight = problem.body_weight_n
    b = problem.bounds
    assert b is not None  # TrackingProblem.__post_init__ sets it
    z = cs.SX.sym("z", T.NODE_SIZE)
    q, qd, a, qdd, adot, r = (z[sl[name]] for name, _ in T.NODE_LAYOUT)
    n_w = problem.wrenches.shape[1]
    lumbar = problem.lumbar_moving
    n_l = T.N_LUMBAR_PARAMETERS if lumbar else 0
    p = cs.SX.sym("p", 2 * N_COORDINATES + n_w + n_l)  # q_ref, qd_ref, the loads' wrenches, the lumbar motion
    q_ref, qd_ref = p[:N_COORDINATES], p[N_COORDINATES:2 * N_COORDINATES]
    w = p[2 * N_COORDINATES:2 * N_COORDINATES + n_w]
    contact = problem.contact
    prescribed = problem.load_bodies if contact is None else ()  # with contact the loads are only tracked
    dyn = T.implicit_dynamics_function(problem.model.skeleton, problem.params, prescribed, weight, lumbar=lumbar,
                                       contact=contact)
    dyn_args = [q, qd, qdd, a, r, w if contact is None else cs.SX(0, 1)] + ([p[2 * N_COORDINATES + n_w:]] if lumbar else [])
    path = cs.vertcat(dyn(*dyn_args), T.rate_constraints_expr(a, adot, b.t_act, b.t_deact))
    integrand = T.cost_integrand_function(problem.weights, weight)
    node_l = integrand(q, qd, a, adot, r, q_ref, qd_ref)
    if contact is not None and problem.weights.ground_reaction > 0.0 and np.any(problem.wrenches):
        # deferred for start-up: lbmsk.control.weights 2 ms
        from lbmsk.control.weights import GROUND_REACTION_SCALE_BW

        grf = T.ground_reaction_cost_function(problem.model.skeleton, contact, problem.weights.ground_reaction,
                                              GROUND_REACTION_SCALE_BW * weight)
        node_l = node_l + grf(q, qd, w)
    node_cost = cs.Function("node_cost", [z, p], [node_l])
    node_path = cs.Function("node_path", [z, p], [path])
    data = np.vstack([problem.q_ref.T, problem.qd_ref.T, problem.wrenches.T]
                     + ([problem.lumbar.T] if lumbar and problem.lumbar is not None else []))
    duration = float(problem.time[-1] - problem.time[0])
    rows = lambda names: [i for k in names for i in range(sl[k].start, sl[k].stop)]  # noqa: E731
    states, derivatives = rows(("q", "qd", "a")), rows(("qd", "qdd", "adot"))

    def defects(Z):
        return cs.vec(T.trapezoidal_defects(Z[states, :], Z[derivatives, :], h))

    nlp = node_nlp(node_cost, node_path, data, T.trapezoidal_weights(n1, h) / duration, defects,
                   parallel=problem.parallel, compile=problem.compile, progress=problem.progress)
    n_dyn, n_rate = N_COORDINATES, 2 * T.N_MTG
    lbg = np.concatenate([np.zeros((n1, n_dyn + n_rate)).ravel(), np.zeros(nlp.n_linear)])
    ubg = np.concatenate([np.hstack([np.zeros((n1, n_dyn)), np.full((n1, n_rate), np.inf)]).ravel(), np.zeros(nlp.n_linear)])
    lower = np.concatenate([b.q_lower, b.qd_lower, np.zeros(T.N_MTG), np.full(N_COORDINATES, -np.inf),
                            np.full(T.N_MTG, b.rate_lower), np.full(T.N_RESIDUALS, -np.inf)])
    upper = np.concatenate([b.q_upper, b.qd_upper, np.ones(T.N_MTG), np.full(N_COORDINATES, np.inf),
                            np.full(T.N_MTG, b.rate_upper), np.full(T.N_RESIDUALS, np.inf)])
    lbx, ubx = np.tile(lower, n1), np.tile(upper, n1)
    for name in problem.locked:  # q = its reference mean, q̇ = q̈ = 0; its MTGs hold it
        i = COORDINATE_NAMES.index(name)
        held = float(np.clip(problem.q_ref[:, i].mean(), b.q_lower[i], b.q_upper[i]))
        for offset, value in ((sl["q"].start, held), (sl["qd"].start, 0.0), (sl["qdd"].start, 0.0)):
            lbx[offset + i::T.NODE_SIZE] = value
            ubx[offset + i::T.NODE_SIZE] = value
    x0 = np.vstack([problem.guess[name].T for name, _ in T.NODE_LAYOUT])
    x0 = np.clip(x0.ravel("F"), lbx, ubx)
    return nlp, lbx, ubx, lbg, ubg, x0


def solve_tracking(problem: TrackingProblem, *, raise_on_failure: bool = False) -> TrackingResult:
    """Solve ``problem`` with IPOPT. The result holds the solution, or IPOPT's last iterate with
    ``success`` False when it did not converge (``raise_on_failure``: raise :class:`SolverError`
    instead, the result attached as ``error.result``)."""
    # deferred for start-up: lbmsk.codegen.symbolic 33 ms, lbmsk.control.transcription 2 ms, lbmsk.muscle.activation 5 ms
    from lbmsk.codegen.symbolic import require_casadi
    from lbmsk.control import transcription as T
    from lbmsk.muscle.activation import excitation_from_activation

    cs = require_casadi()
    timing: dict[str, Any] = dict(problem.timing)  # seconds, and IPOPT's timing statistics
    start = _time.perf_counter()
    nlp, lbx, ubx, lbg, ubg, x0 = _nlp(problem)
    options = {**nlp.options, "print_time": False,
               "ipopt": {"print_level": int(problem.print_level), "sb": "yes", "linear_solver": "mumps",
                         "tol": float(problem.tolerance), "max_iter": int(problem.max_iter),
                         "mu_strategy": "monotone" if problem.contact is None else "adaptive", "mumps_pivot_order": 5,
                         **ACCEPTABLE, **problem.ipopt_options}}
    # deferred for start-up: lbmsk.optimisation.solver_progress 1 ms
    from lbmsk.optimisation.solver_progress import active, ipopt_iteration_callback

    progress = active()  # lbmsk track on a terminal: IPOPT's iterations as they go
    callback = None if progress is None else ipopt_iteration_callback(progress, x0.size, lbg.size, 0, lbg, ubg,
                                                                      f"track, IPOPT on {problem.time.size - 1} intervals")
    if callback is not None:
        options["iteration_callback"] = callback
    solver = cs.nlpsol("lbmsk_track", "ipopt", nlp.nlp, options)
    timing["build_s"] = _time.perf_counter() - start
    start = _time.perf_counter()
    with _interrupts_seen() as interrupted:
        solution = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    timing["solve_s"] = _time.perf_counter() - start
    if progress is not None:
        progress.close()
    stats = solver.stats()
    timing["ipopt_stats"] = {k: v for k, v in stats.items() if k.startswith("t_wall") or k.startswith("n_call")}
    status = str(stats.get("return_status", "unknown"))
    if interrupted or status in INTERRUPTED:  # Ctrl-C or SIGTERM that IPOPT swallowed: not a solver failure
        raise KeyboardInterrupt(f"IPOPT interrupted ({status})")
    success = status in CONVERGED
    x = np.asarray(solution["x"]).reshape(T.NODE_SIZE, -1, order="F")
    sl = T.node_slices()
    part = {name: x[sl[name], :].T.copy() for name, _ in T.NODE_LAYOUT}
    a, adot = part["a"], part["adot"]
    per_mtg = lambda v: np.stack([v[:, :_M], v[:, _M:]])  # noqa: E731 - (n, 28) -> (2, n, 14)
    u_raw = excitation_from_activation(np.clip(a, 0.0, 1.0), adot, problem.params.t_act, problem.params.t_deact)
    clip = float(np.maximum(u_raw - 1.0, -u_raw).max(initial=0.0))
    grf = None if problem.contact is None else problem.contact.wrenches(problem.model, part["q"], part["qd"])
    mtg = T.mtg_torque_function(problem.params).map(problem.time.size)
    tau, per = (np.asarray(v).T for v in mtg(part["q"].T, part["qd"].T, np.clip(a, 0.0, 1.0).T))
    lumbar_moments = lumbar_wrench = None
    if problem.lumbar is not None:
        moments = T.lumbar_moment_function(problem.model.skeleton).map(problem.time.size)
        lumbar_moments, lumbar_wrench = (np.asarray(v).T for v in moments(part["q"].T, part["qd"].T, part["qdd"].T,
                                                                         problem.lumbar.T))
    result = TrackingResult(
        problem, problem.time.copy(), part["q"], part["qd"], part["qdd"], per_mtg(np.clip(a, 0.0, 1.0)), per_mtg(adot),
        per_mtg(np.clip(u_raw, 0.0, 1.0)), per_mtg(per), tau, part["r"], status, success,
        int(stats.get("iter_count", -1)), float(solution["f"]), timing["build_s"] + timing["solve_s"], timing, max(clip, 0.0),
        lumbar_moments=lumbar_moments, lumbar_wrench=lumbar_wrench, ground_reactions=grf)
    if not success and raise_on_failure:
        error = SolverError(f"IPOPT did not converge ({status}) after {result.iterations} iterations")
        error.result = result  # type: ignore[attr-defined]
        raise error
    return result
