"""The static-optimisation problem and its solution.

Per frame k and joint DoF j (14 DoFs, :data:`lbmsk.model.coordinates.JOINT_NAMES`), unknowns a+ and a-
in [0, 1] (the activations of the DoF's two MTGs) and a reserve torque r (N*m) with

    a+ C+ + a- C- + r = tau          (tau = tau_ID - tau_passive, N*m)

C+ >= 0 and C- <= 0 are the MTG capacities at full activation (N*m, :func:`lbmsk.muscle.torques.capacities`).

Reserves come first: the reserve weight is infinite (lexicographic). A reserve of any size costs
more than all activations together, so r is exactly the torque beyond capacity,
r = tau - clip(tau, C-, C+), zero wherever the MTGs suffice; the activations then minimise

    sum_j  w+ (a+)^2 + w- (a-)^2 + c a+ a-          subject to  a+ C+ + a- C- = tau - r.

c (``cocontraction``) couples the two MTGs of a DoF: c > 0 penalises co-contraction, c < 0
rewards it (joint stiffening); |c| < 2 sqrt(w+ w-) keeps the problem convex.

With activation-rate limits (:class:`RateLimits`) a torque within capacity may still be out of
reach, so there the reserves are variables with the finite cost ``reserve_weight`` (r / R)^2, R the
DoF's peak capacity over the trial (default 1e3: a reserve of the DoF's peak capacity costs as much
as a thousand fully active MTGs, and one of 1 N*m on a 200 N*m joint 0.025, which is 400 times
the cost of producing it with that joint's MTG at full capacity). A weight per (N*m)^2 in the
1e6 range makes the problem too ill-conditioned for OSQP (measured: no convergence in 50,000
iterations on 120 frames, against 2,250 with the relative weight).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
from collections.abc import Iterator

import numpy as np

from lbmsk import _validate
from lbmsk.errors import ArgumentError, InputError, SolverError  # noqa: F401  (SolverError re-exported)
from lbmsk.muscle import equations as E

DEFAULT_RESERVE_WEIGHT = 1e3  # relative to the DoF's peak capacity, with rate limits only


@dataclasses.dataclass(frozen=True)
class RateLimits:
    """Activation-rate limits between consecutive frames from Eq. 9 (Euler form):
    -a_k (0.5 + 1.5 a_k) / t_deact <= (a_{k+1} - a_k) / dt_k <= (1 - a_k) / (t_act (0.5 + 1.5 a_k)),
    imposed through one tangent line each (the rise bound at a = 1, the fall bound at a = 0): a
    linear inner approximation, so every solution also meets the exact bounds, at the price of
    rates up to 4 times slower than Eq. 9 allows (see lbmsk.optimisation.batched)."""

    dt: np.ndarray  # s, (n - 1,)
    t_act: float  # s
    t_deact: float  # s

    def __post_init__(self) -> None:
        dt = _validate.finite_array(self.dt, "rate_limits.dt", ndim=1, unit="s")
        if np.any(dt <= 0.0):
            k = int(np.flatnonzero(dt <= 0.0)[0])
            raise ArgumentError("rate_limits.dt", f"{dt[k]:g} s at step {k} (time steps must be > 0)")
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "t_act", _validate.positive(self.t_act, "rate_limits.t_act", "s"))
        object.__setattr__(self, "t_deact", _validate.positive(self.t_deact, "rate_limits.t_deact", "s"))

    def rise_bound(self, a: np.ndarray, dt: np.ndarray) -> np.ndarray:
        """Largest a_{k+1} reachable from a_k = a (u = 1): a + dt ȧ(u = 1, a) of Eq. 9."""
        return a + E.activation_rise(dt * (1.0 - a), E.activation_factor(a), self.t_act)

    def fall_bound(self, a: np.ndarray, dt: np.ndarray) -> np.ndarray:
        """Smallest a_{k+1} reachable from a_k = a (u = 0): a + dt ȧ(u = 0, a) of Eq. 9."""
        return a + E.activation_fall(-(dt * a), E.activation_factor(a), self.t_deact)

    def rise_tangent(self, dt: np.ndarray) -> np.ndarray:
        """r in the tangent of :meth:`rise_bound` at a = 1, a_{k+1} <= a_k + r (1 - a_k): Eq. 9's
        rising branch with its activation factor frozen at a = 1, r = dt / (t_act f(1)) = dt / (2 t_act)."""
        return E.activation_rise(dt, E.activation_factor(1.0), self.t_act)

    def fall_tangent(self, dt: np.ndarray) -> np.ndarray:
        """s in the tangent of :meth:`fall_bound` at a = 0, a_{k+1} >= s a_k: Eq. 9's falling branch
        with its activation factor frozen at a = 0, s = 1 - dt f(0) / t_deact = 1 - 0.5 dt / t_deact."""
        return 1.0 + E.activation_fall(-dt, E.activation_factor(0.0), self.t_deact)


@dataclasses.dataclass(frozen=True)
class Problem:
    """All frames of one static optimisation. Arrays: ``capacity`` (2, n, m) N*m (index 0 the "+"
    MTG, >= 0; index 1 the "-" MTG, <= 0), ``target`` (n, m) N*m, ``weights`` (2, m)."""

    capacity: np.ndarray
    target: np.ndarray
    weights: np.ndarray | float = 1.0
    cocontraction: float = 0.0
    rate_limits: RateLimits | None = None
    reserve_weight: float = DEFAULT_RESERVE_WEIGHT

    def __post_init__(self) -> None:
        capacity = np.asarray(self.capacity, dtype=float)
        target = np.asarray(self.target, dtype=float)
        if target.ndim != 2 or capacity.shape != (2,) + target.shape:
            raise InputError(f"capacity {capacity.shape} and target {target.shape} must be (2, n, m) and (n, m)")
        weights = np.broadcast_to(_validate.weights(self.weights, "weights", zero=False), (2, target.shape[1])).copy()
        _validate.weight(self.reserve_weight, "reserve_weight", zero=False)
        _validate.real(self.cocontraction, "cocontraction")
        if not (np.all(np.isfinite(capacity)) and np.all(np.isfinite(target))):
            raise InputError("static optimisation inputs contain NaN or inf")
        if np.any(capacity[0] < 0) or np.any(capacity[1] > 0):
            raise InputError("capacities must be >= 0 for the + MTGs and <= 0 for the - MTGs")
        if not np.all(np.isfinite(weights)) or np.any(weights <= 0) or not (np.isfinite(self.reserve_weight) and self.reserve_weight > 0):
            raise InputError("activation and reserve weights must be positive")
        if not np.isfinite(self.cocontraction) or np.any(np.abs(self.cocontraction) >= 2.0 * np.sqrt(weights[0] * weights[1])):
            raise InputError(f"cocontraction weight {self.cocontraction:g} makes the problem non-convex "
                             "(need |c| < 2 sqrt(w+ w-))")
        if self.rate_limits is not None and np.asarray(self.rate_limits.dt).shape != (max(target.shape[0] - 1, 0),):
            raise InputError("rate limits need one time step per pair of consecutive frames")
        object.__setattr__(self, "capacity", capacity)
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "weights", weights)

    @property
    def n_frames(self) -> int:
        return self.target.shape[0]

    @property
    def n_dofs(self) -> int:
        return self.target.shape[1]

    @property
    def separable(self) -> bool:
        """True when the closed form applies (no co-contraction term, no rate limits)."""
        return self.cocontraction == 0.0 and self.rate_limits is None

    def shortfall(self) -> np.ndarray:
        """The torque beyond capacity, tau - clip(tau, C-, C+) (n, m) N*m: the reserves without rate limits."""
        return self.target - np.clip(self.target, self.capacity[1], self.capacity[0])


@dataclasses.dataclass
class Solution:
    """``activations`` (2, n, m) in [0, 1]; ``reserves`` (n, m) N*m; ``mtg_torques`` = a C (2, n, m);
    ``excitations`` (2, n, m) from solvers that determine them (``dynamic``), else None."""

    problem: Problem
    activations: np.ndarray
    reserves: np.ndarray
    solver: str
    solve_seconds: float
    settings: dict = dataclasses.field(default_factory=dict)
    status: str = "solved"
    excitations: np.ndarray | None = None

    @property
    def mtg_torques(self) -> np.ndarray:
        return self.activations * self.problem.capacity

    @property
    def equality_error(self) -> float:
        """Max |a+ C+ + a- C- + r - tau| over frames and DoFs (N*m)."""
        produced = self.mtg_torques.sum(axis=0) + self.reserves
        return float(np.abs(produced - self.problem.target).max()) if self.problem.n_frames else 0.0


def activations_from_torques(torques: np.ndarray, capacity: np.ndarray) -> np.ndarray:
    """a = t / C, clipped to [0, 1]; 0 where the capacity is 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(capacity != 0.0, torques / capacity, 0.0)
    return np.clip(a, 0.0, 1.0)


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence the C library's own prints (OSQP writes 'Polishing not needed...' to stdout even
    with verbose off) by pointing file descriptor 1 at /dev/null for the block."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real stdout (captured): nothing to silence
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)
