"""Nonlinear model predictive control of the MTG-driven model (paper §6.2, Fig. 7, Eqs. 15-16).

Every control period ``period`` (s) the controller measures the plant (:mod:`lbmsk.control.plant`:
lbmsk's forward simulation at the excitation level), solves Eq. 15 under Eq. 16 over the next
``horizon`` seconds (``nodes`` intervals, :mod:`lbmsk.control.nmpc_ocp`), and sends the first
interval's excitations, held over the period. The API follows qpsolvers' style: an
:class:`NMPCProblem` in, :func:`solve_nmpc` runs the loop, an :class:`NMPCResult` out.

* **Task**: the pelvis is fixed (a seated or suspended task: no contact model, as in the paper);
  the joints in ``coordinates`` move and track the reference, every other joint is held at the
  reference's first value in the plant and the controller alike.
* **Lumbar joint**: a reference may carry lumbar angles (``Reference.lumbar``); they are accepted and
  not used. With the pelvis fixed, the trunk's motion (its wrench at the lumbar joint centre) goes into
  the fixed pelvis and changes neither the legs' dynamics nor their torques: every leg joint's torque
  is the balance of the bodies distal to it (tests/unit/control/test_nmpc_lumbar.py checks both the
  equations and a closed-loop run). The summary says so.
* **Measurements**: q and q̇ of the free joints (with the plant's sensor noise). Activations are
  not measured: the controller integrates Eq. 9 with the excitations it sent (an efference copy),
  which is exact when the plant's activation dynamics are the model's.
* **Warm start**: the previous solution shifted by one period (linear interpolation between the
  nodes when the period is not a whole number of intervals), the tail held.
* **Fixed iteration budget**: at most ``max_iter`` Gauss-Newton SQP steps per period (the first
  period, a cold start, gets ``first_iter``); with ``max_iter=1`` this is the real-time iteration.
* **Failure**: a QP that fails is counted and reported per step; with ``on_failure="continue"``
  (default) the loop applies the best iterate it has (the step's result if finite, else the
  shifted previous plan) and goes on; with ``"raise"`` it stops with :class:`SolverError` (exit 3).

Angles inside are radians; RMS errors are reported in degrees.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from lbmsk import _validate
from lbmsk.control.plant import Plant, Push, _PushTorque
from lbmsk.errors import ArgumentError, SolverError
from lbmsk.model.coordinates import COORDINATE_NAMES, JOINT_NAMES, N_COORDINATES, N_JOINT_COORDINATES, PELVIS_NAMES
from lbmsk.muscle.activation import activation_rate, excitation_from_activation

if TYPE_CHECKING:  # annotations only: no import at run time
    from lbmsk.control.weights import TrackingWeights
    from lbmsk.model.multibody import Model
    from lbmsk.muscle.parameters import MTGParameters

FAILURE_MODES = ("continue", "raise")
LUMBAR_NOTE = ("the reference's lumbar angles are not used: the pelvis is fixed, so the trunk's motion loads only the "
               "fixed pelvis and does not change the legs' dynamics or torques")


@dataclasses.dataclass
class Reference:
    """The motion to track: ``time`` (s, (n,)), ``q`` (n, 20) in coordinate order (m, rad) and
    optionally ``qd`` (n, 20) (default: the derivative of q, second-order differences) and ``lumbar``
    (n, 3) rad, the lumbar angles (accepted, not used: the pelvis is fixed, module doc)."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None = None
    lumbar: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, float)
        self.q = np.asarray(self.q, float)
        if self.time.ndim != 1 or self.time.size < 2 or self.q.shape != (self.time.size, N_COORDINATES):
            raise ArgumentError("reference", f"needs time (n >= 2,) and q (n, {N_COORDINATES}), got {self.time.shape} and {self.q.shape}")
        if not (np.isfinite(self.time).all() and np.isfinite(self.q).all()) or np.any(np.diff(self.time) <= 0.0):
            raise ArgumentError("reference", "time must increase strictly and every value be finite")
        if self.qd is None:
            self.qd = np.gradient(self.q, self.time, axis=0, edge_order=2 if self.time.size > 2 else 1)
        self.qd = np.asarray(self.qd, float)
        if self.lumbar is not None:
            self.lumbar = np.asarray(self.lumbar, float)
            if self.lumbar.shape != (self.time.size, 3) or not np.isfinite(self.lumbar).all():
                raise ArgumentError("reference", f"lumbar angles must be finite with shape ({self.time.size}, 3) rad, "
                                    f"got {self.lumbar.shape}")

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) at times ``t`` (m,), linear interpolation; after the end the last q at rest."""
        t = np.atleast_1d(np.asarray(t, float))
        q = np.stack([np.interp(t, self.time, self.q[:, i]) for i in range(N_COORDINATES)], axis=1)
        assert self.qd is not None  # __post_init__ sets it
        qd = np.stack([np.interp(t, self.time, self.qd[:, i]) for i in range(N_COORDINATES)], axis=1)
        qd[t > self.time[-1]] = 0.0
        return q, qd


# Intervals over one horizon: every control step solves a QP of this size; beyond it a run would
# take hours or exhaust memory (a horizon of 1e9 s at a 0.05 s period asked for 2e10).
MAX_NODES = 1000
# Beyond these a plant or a sensor is not a perturbation of the controller's model but another
# thing (and 1e300 overflowed the noise to inf): peak torques x100; noise SDs of 180 deg, 5730 deg/s.
MAX_PLANT_STRENGTH = 100.0
MAX_NOISE_SD = (math.pi, 100.0)


@dataclasses.dataclass
class NMPCProblem:
    """A closed-loop run. ``model`` (:class:`lbmsk.model.multibody.Model`) and ``params`` (MTG
    parameters) are the controller's internal model; the plant is the same model with
    ``plant_strength`` times the peak torques, the ``push`` and ``noise_sd`` (rad, rad/s).
    ``coordinates``: the joint coordinates that move and are tracked (default: the right hip
    flexion, knee and ankle). ``horizon`` and ``period`` in s; ``nodes`` the horizon's intervals;
    ``duration`` (s) of the run (default: the reference's span); ``weights``
    (:class:`lbmsk.control.weights.TrackingWeights`, default its defaults)."""

    model: Model
    params: MTGParameters
    reference: Reference
    horizon: float = 0.2
    period: float = 0.01
    nodes: int = 20
    coordinates: Sequence[str] = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
    duration: float | None = None
    weights: TrackingWeights | None = None
    plant_strength: float = 1.0
    push: Push | None = None
    noise_sd: tuple[float, float] = (0.0, 0.0)
    seed: int = 0
    max_iter: int = 2
    first_iter: int = 20
    qp_solver: str = "hpipm"
    compile: bool = False
    on_failure: str = "continue"
    plant_dt: float = 1e-3

    def check(self) -> None:
        """InputError (exit 2) for a problem that cannot run, naming the argument."""
        for name in ("horizon", "period", "plant_dt"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ArgumentError(name, f"must be a positive number of seconds, got {value!r}")
        if self.horizon < self.period:
            raise ArgumentError("horizon", f"{self.horizon:g} s is shorter than the control period {self.period:g} s")
        if not 1 <= int(self.nodes) <= MAX_NODES:
            raise ArgumentError("nodes", f"must be from 1 to {MAX_NODES} intervals over the horizon, got {self.nodes}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ArgumentError("seed", f"must be an integer >= 0, got {self.seed!r}")
        unknown = [c for c in self.coordinates if c not in JOINT_NAMES]
        if unknown or not self.coordinates:
            raise ArgumentError("coordinates", f"unknown joint coordinate(s) {', '.join(unknown) or '(none given)'} "
                                f"(joint coordinates: {', '.join(JOINT_NAMES)})")
        if len(set(self.coordinates)) != len(self.coordinates):
            raise ArgumentError("coordinates", "lists a coordinate twice")
        if self.on_failure not in FAILURE_MODES:
            raise ArgumentError("on_failure", f"must be one of {', '.join(FAILURE_MODES)}, got {self.on_failure!r}")
        _validate.integer(self.max_iter, "max_iter", 1)
        _validate.integer(self.first_iter, "first_iter", 1)
        _validate.positive(self.plant_strength, "plant_strength", high=MAX_PLANT_STRENGTH)
        if len(self.noise_sd) != 2:
            raise ArgumentError("noise_sd", f"must be (angle SD rad, velocity SD rad/s), got {self.noise_sd!r}")
        _validate.non_negative(self.noise_sd[0], "noise_sd angle", "rad", high=MAX_NOISE_SD[0])
        _validate.non_negative(self.noise_sd[1], "noise_sd velocity", "rad/s", high=MAX_NOISE_SD[1])
        span = float(self.reference.time[-1] - self.reference.time[0])
        duration = span if self.duration is None else float(self.duration)
        if not math.isfinite(duration):
            raise ArgumentError("duration", f"must be a finite number of seconds, got {duration:g}")
        if not duration >= self.period:
            raise ArgumentError("duration", f"{duration:g} s is shorter than one control period ({self.period:g} s)")
        if self.push is not None:
            self._check_push(float(self.reference.time[0]), duration)

    def _check_push(self, t0: float, duration: float) -> None:
        """ArgumentError for a push that cannot act: its interval misses the run, or its wrench does
        no work on the tracked coordinates at the reference's poses over the interval (a force along
        the axis of every free joint: the held joints take it all, and the run would be the
        unpushed one, byte for byte)."""
        push = self.push
        assert push is not None
        steps = int(math.floor(duration / self.period + 1e-9))
        t_end = t0 + steps * self.period
        if push.t_end <= t0 or push.t_start >= t_end:
            raise ArgumentError("push", f"acts from {push.t_start:g} to {push.t_end:g} s, outside the run ({t0:g} to {t_end:g} s): "
                                "it would change nothing (times are the reference's)")
        if push.body not in self.model.body_joint:
            raise ArgumentError("push", f"unknown body '{push.body}' (bodies: {', '.join(self.model.body_joint)})")
        times = np.linspace(max(push.t_start, t0), min(push.t_end, t_end), 5)
        q, _ = self.reference.at(times)
        free = [COORDINATE_NAMES.index(c) for c in self.coordinates]
        held = np.setdiff1d(np.arange(N_COORDINATES), free)
        q[:, held] = self.reference.q[0, held]  # as the plant holds them
        torque = _PushTorque(self.model, push)
        work = max(float(np.abs(torque(push.t_start, pose, np.zeros(N_COORDINATES))[free]).max()) for pose in q)
        scale = float(np.linalg.norm(push.force)) * 1.0 + float(np.linalg.norm(push.moment))  # N*m for a 1 m lever
        if work <= 1e-9 * scale:
            raise ArgumentError("push", f"force {tuple(push.force)} N, moment {tuple(push.moment)} N*m on {push.body} does no work "
                                f"on the tracked coordinates ({', '.join(self.coordinates)}): the held joints take it all "
                                "and the run would be the unpushed one (push across a free joint's axis)")


@dataclasses.dataclass
class NMPCResult:
    """The closed loop sampled at the control instants ``time`` (s, (K+1,)): the plant's true
    ``q``, ``qd`` (K+1, 20), activations ``a`` (K+1, 2, 14); the excitations applied ``u`` (K, 2, 14);
    the reference ``q_ref`` (K+1, 20); per step the solve time (s), its evaluation and QP parts,
    SQP iterations, QP status and success."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    a: np.ndarray
    u: np.ndarray
    q_ref: np.ndarray
    coordinates: tuple[str, ...]
    period: float
    horizon: float
    nodes: int
    solve_s: np.ndarray
    eval_s: np.ndarray
    qp_s: np.ndarray
    iterations: np.ndarray
    status: list[str]
    success: np.ndarray
    violation: np.ndarray
    setup_s: float = 0.0
    cpu_s: np.ndarray | None = None  # process CPU time per step (s): the solve time without the machine's load
    lumbar_note: str | None = None  # said when the reference carried lumbar angles (module doc)

    def rms_error_deg(self) -> dict[str, float]:
        """RMS of q - q_ref per tracked coordinate over the run, degrees."""
        err = np.degrees(self.q - self.q_ref)
        return {c: float(np.sqrt(np.mean(err[:, COORDINATE_NAMES.index(c)] ** 2))) for c in self.coordinates}

    def real_time_factor(self) -> dict[str, float]:
        """Period over solve time: at the median step and at the slowest (>= 1: real time)."""
        return {"median": float(self.period / np.median(self.solve_s)), "worst": float(self.period / np.max(self.solve_s))}

    @property
    def failures(self) -> int:
        return int(np.count_nonzero(~self.success))

    def summary(self) -> dict:
        statuses: dict[str, int] = {}
        for s in self.status:
            statuses[s] = statuses.get(s, 0) + 1
        return {
            "coordinates": list(self.coordinates),
            "rms_error_deg": self.rms_error_deg(),
            "max_abs_error_deg": {c: float(np.degrees(np.abs(self.q - self.q_ref)[:, COORDINATE_NAMES.index(c)]).max())
                                  for c in self.coordinates},
            "steps": int(self.u.shape[0]), "period_s": self.period, "horizon_s": self.horizon, "nodes": self.nodes,
            "solve_time_s": {"median": float(np.median(self.solve_s)), "max": float(np.max(self.solve_s)),
                             "mean": float(np.mean(self.solve_s))},
            "real_time_factor": self.real_time_factor(),
            "cpu_time_s": None if self.cpu_s is None else {"median": float(np.median(self.cpu_s)), "max": float(np.max(self.cpu_s))},
            "iterations": {"median": float(np.median(self.iterations)), "max": int(np.max(self.iterations))},
            "solver_statuses": statuses, "failed_steps": self.failures,
            "max_constraint_violation": float(np.max(self.violation)), "setup_s": self.setup_s,
            "lumbar": self.lumbar_note,
        }


def _shift(states: np.ndarray, inputs: np.ndarray, nodes: float) -> tuple[np.ndarray, np.ndarray]:
    """The plan moved ``nodes`` intervals earlier (fractional: linear interpolation), tail held."""
    def along(values: np.ndarray) -> np.ndarray:
        k = np.arange(values.shape[0]) + nodes
        base = np.arange(values.shape[0])
        return np.stack([np.interp(k, base, values[:, j]) for j in range(values.shape[1])], axis=1)

    return along(states), along(inputs)


def _efference_copy(a: np.ndarray, u: np.ndarray, duration: float, t_act: float, t_deact: float) -> np.ndarray:
    """Activations after ``duration`` (s) of Eq. 9 under constant excitations ``u`` (RK4, 1 ms steps)."""

    steps = max(1, int(math.ceil(duration / 1e-3)))
    dt = duration / steps
    for _ in range(steps):
        k1 = activation_rate(u, a, t_act, t_deact)
        k2 = activation_rate(u, a + 0.5 * dt * k1, t_act, t_deact)
        k3 = activation_rate(u, a + 0.5 * dt * k2, t_act, t_deact)
        k4 = activation_rate(u, a + dt * k3, t_act, t_deact)
        a = np.clip(a + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), 0.0, 1.0)
    return a


def solve_nmpc(problem: NMPCProblem, progress=None) -> NMPCResult:
    """Run the closed loop of the module doc; ``progress(done, total)`` after each period."""
    # deferred for start-up: lbmsk.control.bounds 2 ms, lbmsk.control.nmpc_ocp 8 ms, lbmsk.control.weights 2 ms
    from lbmsk.control.bounds import bounds
    from lbmsk.control.nmpc_ocp import HorizonProblem
    from lbmsk.control.weights import TrackingWeights

    problem.check()
    ref = problem.reference
    t0 = float(ref.time[0])
    duration = float(ref.time[-1] - t0) if problem.duration is None else float(problem.duration)
    steps = int(math.floor(duration / problem.period + 1e-9))
    N = int(problem.nodes)
    h = problem.horizon / N
    free = tuple(problem.coordinates)
    q_hold = ref.q[0].copy()
    weights = problem.weights if problem.weights is not None else TrackingWeights()
    limits = bounds(problem.model, problem.params, ref.q)
    start = time.perf_counter()
    ocp = HorizonProblem(problem.model, problem.params, free, q_hold, N, h, weights, limits,
                         qp_solver=problem.qp_solver, compile=problem.compile)
    setup_s = time.perf_counter() - start
    n = ocp.n
    qi, mi = ocp.q_index, ocp.mtg_index
    held = list(PELVIS_NAMES) + [c for c in JOINT_NAMES if c not in free]
    q0, qd0 = ref.at(np.array([t0]))
    plant = Plant(problem.model, problem.params, q0[0], qd0[0] * np.isin(np.arange(N_COORDINATES), qi), None, t0=t0,
                  strength=problem.plant_strength, push=problem.push, noise_sd=problem.noise_sd, seed=problem.seed,
                  dt=problem.plant_dt, locked=held)
    t_act, t_deact = float(problem.params.t_act), float(problem.params.t_deact)

    times = t0 + problem.period * np.arange(steps + 1)
    Q, QD, A = np.zeros((steps + 1, N_COORDINATES)), np.zeros((steps + 1, N_COORDINATES)), np.zeros((steps + 1, 2, 14))
    U = np.zeros((steps, 2, N_JOINT_COORDINATES))
    solve_s, eval_s, qp_s, cpu_s = np.zeros(steps), np.zeros(steps), np.zeros(steps), np.zeros(steps)
    iterations, success, violation = np.zeros(steps, int), np.zeros(steps, bool), np.zeros(steps)
    status: list[str] = []
    a_est = np.zeros(2 * n)  # the free MTGs' activations as the controller believes them
    plan = None
    for k in range(steps):
        Q[k], QD[k], A[k] = plant.state
        seen = plant.measure()
        x0 = np.concatenate([seen.q[qi], seen.qd[qi], a_est])
        node_t = times[k] + h * np.arange(N + 1)
        q_ref, qd_ref = ref.at(node_t)
        target = ocp.target(q_ref[:, qi], qd_ref[:, qi])
        if plan is None:
            states = np.concatenate([q_ref[:, qi], qd_ref[:, qi], np.tile(a_est, (N + 1, 1))], axis=1)
            guess, budget = ocp.join(states, np.zeros((N, ocp.nu))), problem.first_iter
        else:
            guess, budget = ocp.join(*_shift(*plan, problem.period / h)), problem.max_iter
        guess[ocp.state_slice(0)] = x0
        step = ocp.solve(x0, guess, target, budget)
        solve_s[k], eval_s[k], qp_s[k], cpu_s[k] = step.solve_s, step.eval_s, step.qp_s, step.cpu_s
        iterations[k], success[k], violation[k] = step.iterations, step.success, step.violation
        status.append(step.status)
        if not step.success:
            if problem.on_failure == "raise":
                raise SolverError(f"NMPC step {k} at t = {times[k]:.4g} s: the QP solver ({problem.qp_solver}) returned "
                                  f"'{step.status}' after {step.iterations} iterations")
        usable = np.isfinite(step.w).all()
        w = step.w if usable else guess
        plan = ocp.split(w)
        a_first = w[ocp.state_slice(0)][2 * n:]
        rate_first = w[ocp.input_slice(0)][: 2 * n]
        u_free = np.clip(excitation_from_activation(a_first, rate_first, t_act, t_deact), 0.0, 1.0)
        u_full = np.zeros(2 * N_JOINT_COORDINATES)
        u_full[mi] = u_free
        U[k] = u_full.reshape(2, N_JOINT_COORDINATES)
        plant.step(U[k], problem.period)
        a_est = _efference_copy(a_est, u_free, problem.period, t_act, t_deact)
        if progress is not None:
            progress(k + 1, steps)
    Q[steps], QD[steps], A[steps] = plant.state
    q_ref_all, _ = ref.at(times)
    return NMPCResult(times, Q, QD, A, U, q_ref_all, free, problem.period, problem.horizon, N, solve_s, eval_s, qp_s,
                      iterations, status, success, violation, setup_s, cpu_s,
                      LUMBAR_NOTE if ref.lumbar is not None else None)
