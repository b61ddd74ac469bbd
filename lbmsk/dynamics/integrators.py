"""Time integration of a :class:`lbmsk.dynamics.forward.ForwardDynamics` system: the classic
fixed-step RK4 and scipy's ``solve_ivp`` (methods :data:`lbmsk.conventions.INTEGRATION_METHODS`).

With ``Integrator(max_angle_rad=...)`` (``lbmsk simulate`` sets :data:`DIVERGED_ANGLE_RAD`, one full
turn, where the motion readers also stop believing an angle) both stop with a
:class:`~lbmsk.errors.SimulationError` (exit code 4) as soon as a rotational coordinate passes it:
such a run has diverged, and integrating it on only wastes minutes.

Inputs held over the step before each row (:class:`lbmsk.dynamics.signals.Signal` with ``hold``,
excitation files with ``excitation_rows = held_over_preceding_step``) jump at their rows: RK4 gives
each step the row that covers its middle (exact where the steps nest in the rows, as the default
1 ms on a 1 kHz trial), and ``solve_ivp`` integrates from row to row with each row's value."""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from lbmsk.conventions import INTEGRATION_METHODS
from lbmsk.errors import InputError, SimulationError
from lbmsk.model.coordinates import COORDINATES, N_COORDINATES
from lbmsk.muscle.mtg_kernels import numba_available, simulation_kernels

if TYPE_CHECKING:
    from lbmsk.dynamics.forward import ForwardDynamics

_NQ = N_COORDINATES  # 20
DIVERGED_ANGLE_RAD = 2.0 * math.pi  # beyond one turn no joint (nor a walking pelvis) goes


def rotation_slots(system: ForwardDynamics, limit: float | None) -> np.ndarray:
    """Positions, in the state vector, of the free rotational coordinates (none without a limit)."""

    if limit is None:
        return np.zeros(0, dtype=int)
    return np.array([k for k, i in enumerate(system.free.tolist()) if not COORDINATES[i].translational], dtype=int)


def diverged_error(system: ForwardDynamics, t: float, x: np.ndarray, slots: np.ndarray, limit: float) -> SimulationError:
    """The error naming the coordinate (the largest) that passed one turn, its value and the time."""

    k = int(slots[np.argmax(np.abs(x[slots]))])
    name = COORDINATES[int(system.free[k])].name
    bound = math.copysign(math.degrees(limit), float(x[k]))
    return SimulationError(f"the simulation diverged: {name} passed {bound:+.0f} deg at t = {t:.6g} s: "
                           "the inputs do not hold the model "
                           "(an open-loop replay drifts; lock coordinates with --lock, or shorten --t-end)")


@dataclasses.dataclass(frozen=True)
class Integrator:
    """How to integrate: ``method`` "rk4" (fixed step ``dt``, s) or a scipy ``solve_ivp`` method
    with ``rtol``, ``atol`` and ``max_step`` (s). ``output_dt`` (s) is the sample interval of the
    result; default ``dt`` (with rk4 it is rounded to a whole number of steps). ``max_angle_rad``:
    a rotational coordinate beyond it stops the run as diverged (module doc)."""

    method: str = "RK45"
    rtol: float = 1e-6
    atol: float = 1e-8
    dt: float = 1e-3
    max_step: float = math.inf
    output_dt: float | None = None
    max_angle_rad: float | None = None  # stop (SimulationError) when a rotation passes it; None: never

    def __post_init__(self) -> None:
        if self.method not in INTEGRATION_METHODS:
            raise InputError(f"unknown integration method '{self.method}' (expected one of {', '.join(INTEGRATION_METHODS)})")
        for name in ("rtol", "atol", "dt", "max_step"):
            value = getattr(self, name)
            if not (value > 0.0):
                raise InputError(f"integrator {name} must be > 0, got {value}")
        if self.output_dt is not None and not (self.output_dt > 0.0 and math.isfinite(self.output_dt)):
            raise InputError(f"integrator output_dt must be > 0, got {self.output_dt}")
        if self.max_angle_rad is not None and not self.max_angle_rad > 0.0:
            raise InputError(f"integrator max_angle_rad must be > 0 (or None), got {self.max_angle_rad}")

    @property
    def sample_dt(self) -> float:
        return self.dt if self.output_dt is None else self.output_dt

    def describe(self) -> str:
        if self.method == "rk4":
            return f"rk4 dt={self.dt:g} s"
        return f"solve_ivp {self.method} rtol={self.rtol:g} atol={self.atol:g}"



MAX_RHS_EVALUATIONS = 500_000  # 10-25 s of right-hand sides; a 10 s gait simulation needs about 60,000


class _BudgetExhausted(Exception):
    pass


def output_times(t0: float, t_end: float, dt: float) -> np.ndarray:
    n = int(math.floor((t_end - t0) / dt + 1e-9))
    times = t0 + dt * np.arange(n + 1)
    if t_end - times[-1] > 1e-9 * max(1.0, abs(t_end)):
        times = np.append(times, t_end)
    times[-1] = min(times[-1], t_end)
    return times


def integrate_rk4(system: ForwardDynamics, t0: float, t_end: float, x0: np.ndarray, dt: float,
                  every: int = 1, record: bool = False, max_angle_rad: float | None = None):
    """Classic fixed-step RK4 from t0 to t_end (a shorter last step lands on t_end); returns the
    sample times and states (every ``every``-th step, the first and the last always) and, with
    ``record``, also x' and the generalized forces at each sample (the first stage of the next step
    is that evaluation, so recording costs one extra evaluation in all)."""
    n_steps = max(1, int(math.ceil((t_end - t0) / dt - 1e-9)))
    n_out = -(-n_steps // every) + 1
    times = np.empty(n_out)
    states = np.empty((n_out, x0.size))
    derivs = np.empty((n_out, x0.size)) if record else None
    forces = np.empty((n_out, _NQ)) if record else None
    x = np.array(x0, dtype=float)
    k1, k2, k3, k4, xs = (np.empty_like(x) for _ in range(5))
    f = system.rhs_unchecked  # the state is checked once per step instead
    if numba_available() and system.kernel != "numpy":
        kernels = simulation_kernels()
        axpy, update = kernels.axpy, kernels.rk4_update
    else:
        axpy = update = None
    tau = system._tau
    slots = rotation_slots(system, max_angle_rad)
    signal = system.signal
    held = signal.hold  # excitations held over the step before each row: one value per step
    j = 0
    try:
        for i in range(n_steps):
            t = t0 + i * dt
            h = dt if i < n_steps - 1 else t_end - t
            if held:  # the step's four stages see the row that covers its middle (exact where steps nest in rows)
                signal.freeze(t + 0.5 * h)
            f(t, x, k1)
            if i % every == 0:
                times[j], states[j] = t, x
                if record:
                    assert derivs is not None and forces is not None
                    derivs[j], forces[j] = k1, tau
                j += 1
            if axpy is not None:  # fused stage sums: each numpy op costs about as much as the arithmetic
                axpy(x, k1, 0.5 * h, xs)
                f(t + 0.5 * h, xs, k2)
                axpy(x, k2, 0.5 * h, xs)
                f(t + 0.5 * h, xs, k3)
                axpy(x, k3, h, xs)
                f(t + h, xs, k4)
                update(x, k1, k2, k3, k4, h)
            else:
                np.multiply(k1, 0.5 * h, out=xs)
                xs += x
                f(t + 0.5 * h, xs, k2)
                np.multiply(k2, 0.5 * h, out=xs)
                xs += x
                f(t + 0.5 * h, xs, k3)
                np.multiply(k3, h, out=xs)
                xs += x
                f(t + h, xs, k4)
                k2 += k3
                k2 *= 2.0
                k1 += k2
                k1 += k4
                k1 *= h / 6.0
                x += k1
            if not math.isfinite(float(x.sum())):
                system._non_finite(t + h, x, k1)
            if slots.size and np.abs(x[slots]).max() > max_angle_rad:
                assert max_angle_rad is not None  # no slots without a limit
                raise diverged_error(system, t + h, x, slots, max_angle_rad)
    finally:
        signal.freeze(None)  # a run that stops (diverged) leaves the signal as it was
    times[j], states[j] = t_end, x
    if record:
        assert derivs is not None and forces is not None
        derivs[j] = system.rhs_into(t_end, x, k1)
        forces[j] = tau
        return times, states, derivs, forces
    return times, states


def integrate_solve_ivp(system: ForwardDynamics, t0: float, t_end: float, x0: np.ndarray,
                        integrator: Integrator) -> tuple[np.ndarray, np.ndarray, Any]:
    """scipy solve_ivp with the integrator's method and tolerances, sampled every sample_dt."""
    from scipy.integrate import solve_ivp

    t_eval = output_times(t0, t_end, integrator.sample_dt)
    calls = [0]
    reached = [t0]
    budget = MAX_RHS_EVALUATIONS  # read at call time, so that tests can lower it

    def rhs(t, x):  # a budget: a stiff or diverging system otherwise makes no progress for minutes
        calls[0] += 1
        reached[0] = max(reached[0], t)
        if calls[0] > budget:
            raise _BudgetExhausted
        return system.rhs(t, x)

    limit = integrator.max_angle_rad
    slots = rotation_slots(system, limit)

    def turned(t, x):  # a terminal event on accepted steps: > 0 while every rotation is within the limit
        return limit - float(np.abs(x[slots]).max())

    turned.terminal = True  # type: ignore[attr-defined]  # solve_ivp reads an event's terminal attribute
    # A held signal (excitations held over the step before each row) jumps at its rows: integrate
    # from row to row with the step's one value, so that no step straddles a jump (error control
    # across a discontinuity either fails to see it or refines to the floor at every row).
    signal = system.signal
    tol = 1e-9 * max(1.0, abs(t_end))  # s: a row and an output time this close are the same instant
    jumps = signal.breakpoints(t0 + tol, t_end - tol)
    edges = np.concatenate([[t0], jumps, [t_end]])
    pieces_t, pieces_y = [t_eval[:1]], [np.asarray(x0, dtype=float)[:, None]]
    x = np.asarray(x0, dtype=float)
    solution = None
    try:
        for a, b in zip(edges[:-1], edges[1:]):
            inside = t_eval[(t_eval > a + tol) & (t_eval < b - tol)]
            at_end = t_eval[np.abs(t_eval - b) <= tol]
            if signal.hold:
                signal.freeze(0.5 * (a + b))
            solution = _solve_piece(solve_ivp, rhs, a, b, x, np.append(inside, b), turned if slots.size else None,
                                    integrator, system, slots)
            x = solution.y[:, -1]
            pieces_t += [inside, at_end[:1]]
            pieces_y += [solution.y[:, :inside.size], solution.y[:, -1:][:, :at_end[:1].size]]
    except _BudgetExhausted:
        raise SimulationError(f"solve_ivp ({integrator.method}) reached only t = {reached[0]:.6g} s of {t_end:g} s in "
                              f"{budget:,} evaluations: the system is stiff or diverging (inputs of "
                              "1e12 N*m?); check the inputs, or try --method Radau, BDF or LSODA") from None
    finally:
        signal.freeze(None)
    times = np.concatenate(pieces_t)
    states = np.concatenate(pieces_y, axis=1).T
    if not np.isfinite(states).all():
        system._non_finite(float(times[np.argmin(np.isfinite(states).all(axis=1))]), states[-1], states[-1])
    return times, states, solution


def _solve_piece(solve_ivp, rhs, a: float, b: float, x: np.ndarray, t_eval: np.ndarray, event, integrator: Integrator,
                 system: ForwardDynamics, slots: np.ndarray):
    """One solve_ivp call from ``a`` to ``b``; a diverged or failed run raises SimulationError."""
    # LSODA's own warnings (e.g. "repeated convergence failures") go into the error of a failed
    # run instead of being printed as lbmsk's; a run that succeeds despite them needs no word.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        solution = solve_ivp(rhs, (a, b), x, method=integrator.method, t_eval=t_eval, events=event,
                             rtol=integrator.rtol, atol=integrator.atol, max_step=integrator.max_step)
    for item in caught:
        if not issubclass(item.category, UserWarning) or "lsoda" not in str(item.message).lower():
            warnings.warn_explicit(item.message, item.category, item.filename, item.lineno)
    if solution.status == 1:  # the divergence event ended the run
        t_hit, x_hit = float(solution.t_events[0][0]), solution.y_events[0][0]
        assert integrator.max_angle_rad is not None  # the event is only given with a limit
        raise diverged_error(system, t_hit, x_hit, slots, integrator.max_angle_rad)
    if not solution.success:
        reached_t = np.asarray(solution.t, dtype=float)  # a list when the method failed on its first step
        stopped = float(reached_t[-1]) if reached_t.size else a
        said = "; ".join(" ".join(str(item.message).split()) for item in caught if "lsoda" in str(item.message).lower())
        raise SimulationError(f"solve_ivp ({integrator.method}) stopped at t = {stopped:.6g} s: {solution.message}"
                              + (f" ({said})" if said else ""))
    return solution

