"""Forward dynamics: the paper's four model levels (Section 5, Eqs. 10-14), integrated in time.

Levels (``level=``)
-------------------
``"torque"``      joint-torque-driven (Eq. 10): the generalized forces Q are the input.
``"active"``      active-torque-driven (Eqs. 10-11): Q_joints = τa + τp(θ, ω); τa is the input.
``"activation"``  activation-driven (Eqs. 10, 12): Q_joints = a+ C+ + a- C- + τp, a± the input.
``"excitation"``  excitation-driven (Eqs. 13-14): as "activation", with the 28 activations in the
                  state, driven by the excitations u± through Eq. 9.

The state is x = [q (20), qd (20)] (+ a (28) at the excitation level), in
:data:`lbmsk.model.coordinates.COORDINATE_NAMES` order, SI units: m and m/s for ``pelvis_t*``, rad and
rad/s otherwise; activations are ordered as ``a.reshape(2, 14)`` -- row 0 the "+" MTGs, row 1 the
"-" MTGs, over :data:`lbmsk.model.coordinates.JOINT_NAMES` (the MTG module's convention). Gravity is
(0, -9.80665, 0) m/s² in ground (ISB, Y up). Accelerations come from Pinocchio's ABA; coordinates
held with ``locked=`` are ideal constraints instead (zero velocity and acceleration) and the free
ones follow M_FF q̈_F = Q_F - h_F(q, qd, f_ext), with M from CRBA and h from RNEA.

**There is no contact model** (the paper has none either): without prescribed external loads the
body is in free flight and falls under gravity. Ground reaction forces enter only as prescribed
loads (``loads=``, as in inverse dynamics: force and moment about the ground origin, in ground), or
the pelvis is held (``locked=PELVIS_NAMES``) for limb movements.

Inputs
------
Per level, ``inputs`` is either samples over time, linearly interpolated (``(time, values)``, or a
:class:`Signal`), or a callable -- ``f(t)`` or ``f(t, q, qd)`` (a feedback law), t in s, q and qd
the full 20-vectors:

* torque, active: values (n, 20) -- all generalized forces, N for ``pelvis_t*`` and N·m otherwise
  (the pelvis entries act as residual actuators; the paper has none) -- or (n, 14), the joint
  torques only; a callable returns (20,) or (14,).
* activation, excitation: values (2, n, 14) (the MTG module's per-MTG layout), in [0, 1]; a
  callable returns (2, 14).

Integration
-----------
:class:`Integrator` selects a scipy ``solve_ivp`` method (``"RK45"``, ``"DOP853"``, ``"Radau"``,
``"BDF"``, ``"LSODA"``; ``rtol``/``atol``/``max_step`` passed on) or ``"rk4"``, the classic fixed-step
Runge-Kutta at step ``dt``. Results are sampled every ``output_dt`` (default: ``dt``). A state or
derivative that becomes non-finite stops the run with a :class:`~lbmsk.errors.SimulationError`
naming the time and coordinate.

Files
-----
:func:`write_simulation` writes a motion as Storage v1 (``.sto``/``.mot``) or CSV: time, then the
20 coordinates (named as the model's, so ``lbmsk id`` reads the file as a motion), the 20
``<coordinate>_speed`` columns and, at the activation and excitation levels, the 28 activations
``<coordinate>_pos`` / ``<coordinate>_neg``. Angles are written in **radians** with
``inDegrees=no`` by default (lossless: floats are written in shortest round-trip form);
``in_degrees=True`` writes rotational coordinates in degrees and their speeds in deg/s with
``inDegrees=yes``, as OpenSim motions usually are. Translations stay in m and m/s, activations in
0-1.

Speed
-----
The MTG torques and activation rates are evaluated by small compiled kernels (numba) when numba is
installed (``kernel="auto"``); otherwise by :mod:`lbmsk.muscle.mtg`'s vectorised numpy functions, which
are the reference (the kernels are tested against them). See ``benchmarks/bench_simulation.py``.
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import inspect
import math
import time as _time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from lbmsk.model.coordinates import (
    BY_NAME,
    COORDINATE_NAMES,
    COORDINATES,
    JOINT_NAMES,
    N_COORDINATES,
    PELVIS_NAMES,
)
from lbmsk.errors import LbmskError, MotionFileError, SimulationError
from lbmsk.model.multibody import Model
from lbmsk.muscle.mtg import MTGBuffers, MTGParameters, activation_rate, mtg_parameters, mtg_terms

LEVELS = ("torque", "active", "activation", "excitation")
SOLVE_IVP_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
METHODS = ("rk4",) + SOLVE_IVP_METHODS
KERNELS = ("auto", "numba", "numpy")
N_JOINTS = len(JOINT_NAMES)  # 14
N_MTG = 2 * N_JOINTS  # 28
_NQ = N_COORDINATES  # 20
_JOINTS = slice(6, _NQ)
PELVIS = PELVIS_NAMES  # ``locked=PELVIS`` holds the pelvis (limb movements without a contact model)

__all__ = [
    "KERNELS", "LEVELS", "METHODS", "PELVIS", "ForwardDynamics", "Integrator", "PrescribedLoads", "Signal",
    "SimulationResult", "activation_columns", "energy", "initial_state_from_storage", "input_columns",
    "inputs_from_storage", "integrate_rk4", "integrate_solve_ivp", "numba_available", "passive_potential_energy",
    "simulate", "simulation_columns", "write_simulation",
]


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Integrator:
    """How to integrate: ``method`` "rk4" (fixed step ``dt``, s) or a scipy ``solve_ivp`` method
    with ``rtol``, ``atol`` and ``max_step`` (s). ``output_dt`` (s) is the sample interval of the
    result; default ``dt`` (with rk4 it is rounded to a whole number of steps)."""

    method: str = "RK45"
    rtol: float = 1e-6
    atol: float = 1e-8
    dt: float = 1e-3
    max_step: float = math.inf
    output_dt: float | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise LbmskError(f"unknown integration method '{self.method}' (expected one of {', '.join(METHODS)})")
        for name in ("rtol", "atol", "dt", "max_step"):
            value = getattr(self, name)
            if not (value > 0.0):
                raise LbmskError(f"integrator {name} must be > 0, got {value}")
        if self.output_dt is not None and not (self.output_dt > 0.0 and math.isfinite(self.output_dt)):
            raise LbmskError(f"integrator output_dt must be > 0, got {self.output_dt}")

    @property
    def sample_dt(self) -> float:
        return self.dt if self.output_dt is None else self.output_dt

    def describe(self) -> str:
        if self.method == "rk4":
            return f"rk4 dt={self.dt:g} s"
        return f"solve_ivp {self.method} rtol={self.rtol:g} atol={self.atol:g}"


def _level(level: str) -> str:
    if level not in LEVELS:
        raise LbmskError(f"unknown model level '{level}' (expected one of {', '.join(LEVELS)})")
    return level


def _input_width(level: str) -> int:
    return _NQ if level in ("torque", "active") else N_MTG


# --------------------------------------------------------------------------------------------
# Inputs over time
# --------------------------------------------------------------------------------------------


class Signal:
    """A vector input u(t): samples linearly interpolated (held constant outside their span), or a
    callable ``f(t)`` / ``f(t, q, qd)``. ``width`` is the length of the returned vector.

    Calling a Signal as ``signal(t, q, qd)`` returns a (width,) float array (a buffer reused by the
    next call for sampled signals: copy it to keep it)."""

    def __init__(self, time: np.ndarray | None = None, values: np.ndarray | None = None,
                 func: Callable[..., Any] | None = None, width: int | None = None):
        if func is not None:
            if time is not None or values is not None:
                raise ValueError("give either samples (time, values) or a callable, not both")
            self.func = func
            self.time = None
            self.values = None
            self.width = width
            self._stateful = _takes_state(func)
            return
        t = np.asarray(time, dtype=float)
        v = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise LbmskError(f"input time must be a non-empty 1-D array, got shape {t.shape}")
        if v.ndim != 2 or v.shape[0] != t.size:
            raise LbmskError(f"input values must have shape ({t.size}, k), got {v.shape}")
        if not (np.isfinite(t).all() and np.isfinite(v).all()):
            raise LbmskError("input samples must be finite")
        if t.size > 1 and np.any(np.diff(t) <= 0.0):
            raise LbmskError("input time must increase strictly")
        self.func = None
        self.time = t
        self.values = np.ascontiguousarray(v)
        self.width = v.shape[1]
        self._tlist = t.tolist()
        self._slope = np.diff(v, axis=0) / np.diff(t)[:, None] if t.size > 1 else np.zeros((0, v.shape[1]))
        self._out = np.empty(v.shape[1])
        steps = np.diff(t)
        # A uniform time base lets the sample index be computed instead of searched.
        self._inv_dt = (t.size - 1) / (t[-1] - t[0]) if t.size > 1 and np.allclose(steps, steps.mean(), rtol=1e-9, atol=0.0) else None

    @property
    def span(self) -> tuple[float, float] | None:
        """(first, last) sample time in s, None for a callable."""
        return None if self.time is None else (float(self.time[0]), float(self.time[-1]))

    def sample(self, times: np.ndarray, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> np.ndarray:
        """Values at many times (n,) as a new (n, width) array; a stateful callable gets q[k], qd[k]
        (n, 20) for time k. Sampled signals are interpolated vectorised, as :meth:`__call__` does."""
        times = np.asarray(times, dtype=float)
        if self.func is not None:
            return np.array([np.array(self(float(t), None if q is None else q[k], None if qd is None else qd[k]))
                             for k, t in enumerate(times)]).reshape(times.size, -1)
        if self.time.size == 1:
            return np.repeat(self.values[:1], times.size, axis=0)
        i = np.clip(np.searchsorted(self.time, times, side="right") - 1, 0, self.time.size - 2)
        out = self.values[i] + (times - self.time[i])[:, None] * self._slope[i]
        out[times <= self.time[0]] = self.values[0]
        out[times >= self.time[-1]] = self.values[-1]
        return out

    def __call__(self, t: float, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> np.ndarray:
        if self.func is not None:
            value = self.func(t, q, qd) if self._stateful else self.func(t)
            return np.asarray(value, dtype=float).reshape(-1)
        times = self._tlist
        n = len(times)
        if n == 1 or t <= times[0]:
            return self.values[0]
        if t >= times[-1]:
            return self.values[-1]
        if self._inv_dt is not None:
            i = min(int((t - times[0]) * self._inv_dt), n - 2)
            if t < times[i]:  # rounding at a sample boundary
                i -= 1
            elif t >= times[i + 1] and i < n - 2:
                i += 1
        else:
            i = bisect.bisect_right(times, t) - 1
        out = self._out
        np.multiply(self._slope[i], t - times[i], out=out)
        out += self.values[i]
        return out


def _takes_state(func: Callable[..., Any]) -> bool:
    """True when ``func`` takes (t, q, qd), False when it takes (t) only."""
    try:
        params = [p for p in inspect.signature(func).parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.VAR_POSITIONAL)]
    except (TypeError, ValueError):  # builtins without a signature: assume f(t, q, qd)
        return True
    if any(p.kind is p.VAR_POSITIONAL for p in params):
        return True
    required = [p for p in params if p.default is p.empty]
    return len(params) >= 3 and len(required) != 1


def _as_signal(level: str, inputs: Any) -> Signal:
    """The level's input as a Signal of width 20 (torque, active) or 28 (activations (2, 14) raveled)."""
    width = _input_width(level)
    if isinstance(inputs, Signal):
        signal = inputs
    elif callable(inputs):
        signal = Signal(func=inputs, width=width)
    else:
        try:
            time, values = inputs
        except (TypeError, ValueError):
            raise LbmskError("inputs must be (time, values), a Signal or a callable") from None
        time = np.asarray(time, dtype=float)
        values = np.asarray(values, dtype=float)
        if level in ("activation", "excitation"):
            if values.shape != (2, time.size, N_JOINTS):
                raise LbmskError(f"{level} inputs must have shape (2, {time.size}, {N_JOINTS}) (the MTG layout), got {values.shape}")
            values = values.transpose(1, 0, 2).reshape(time.size, N_MTG)
        elif values.shape == (time.size, N_JOINTS):
            values = np.hstack([np.zeros((time.size, 6)), values])
        elif values.shape != (time.size, _NQ):
            raise LbmskError(f"{level} inputs must have shape ({time.size}, {_NQ}) or ({time.size}, {N_JOINTS}), got {values.shape}")
        signal = Signal(time, values)
    if signal.func is None:
        if signal.width != width:
            raise LbmskError(f"{level} inputs have {signal.width} columns, expected {width}")
        return signal
    if level in ("torque", "active"):
        inner = signal

        def padded(t, q, qd):  # a callable may return the 14 joint torques only
            value = inner(t, q, qd)
            if value.size == N_JOINTS:
                full = np.zeros(_NQ)
                full[_JOINTS] = value
                return full
            return value

        return Signal(func=padded, width=width)
    signal.width = width
    return signal


# --------------------------------------------------------------------------------------------
# Prescribed external loads
# --------------------------------------------------------------------------------------------


class PrescribedLoads:
    """External wrenches given over time: per body, force (N) and moment about the ground origin
    (N·m), both in ground, ``(n, 3)`` on ``time`` (s, (n,)); linearly interpolated, held outside.

    Build from :class:`lbmsk.dynamics.inverse.ExternalWrench` lists (their own time base) with
    ``PrescribedLoads(time, wrenches)``, or from ExternalLoads data with :meth:`from_external_forces`."""

    def __init__(self, time: np.ndarray, wrenches: Sequence[Any]):
        self.time = np.asarray(time, dtype=float)
        per_body: dict[str, np.ndarray] = {}
        for w in wrenches:
            data = np.hstack([np.asarray(w.force, float), np.asarray(w.moment, float)])
            if data.shape != (self.time.size, 6):
                raise LbmskError(f"external wrench on {w.body}: force and moment must be ({self.time.size}, 3) each")
            per_body[w.body] = per_body.get(w.body, 0.0) + data
        self.bodies = tuple(per_body)
        # One Signal of 6 values per body: the wrench about the ground origin (f, n0).
        self.signals = {body: Signal(self.time, values) for body, values in per_body.items()}

    @classmethod
    def from_external_forces(cls, forces: Sequence[Any], time: np.ndarray | None = None,
                             lowpass_hz: float | None = None) -> PrescribedLoads:
        """From :class:`lbmsk.io.external_loads.ExternalForce` objects (an ExternalLoads file's),
        resampled onto ``time`` (default: the first force's own times); ``lowpass_hz`` as in ID."""
        from lbmsk.dynamics.inverse import wrenches_from_external_forces

        forces = list(forces)
        if not forces:
            raise LbmskError("no external forces given")
        base = np.asarray(forces[0].time if time is None else time, dtype=float)
        return cls(base, wrenches_from_external_forces(forces, base, lowpass_hz))

    @classmethod
    def from_file(cls, path: str | Path, lowpass_hz: float | None = None) -> PrescribedLoads:
        """From an OpenSim ExternalLoads XML file (and the data file it names)."""
        from lbmsk.io.external_loads import read_external_loads

        return cls.from_external_forces(read_external_loads(path), lowpass_hz=lowpass_hz)

    @property
    def span(self) -> tuple[float, float]:
        return float(self.time[0]), float(self.time[-1])


def _as_loads(loads: Any) -> PrescribedLoads | None:
    if loads is None or isinstance(loads, PrescribedLoads):
        return loads
    if isinstance(loads, (str, Path)):
        return PrescribedLoads.from_file(loads)
    return PrescribedLoads.from_external_forces(loads)


# --------------------------------------------------------------------------------------------
# Compiled kernels (optional numba) and their numpy reference
# --------------------------------------------------------------------------------------------


@functools.cache
def numba_available() -> bool:
    """True when numba can be imported (the compiled kernels are then used by default)."""
    try:
        import numba  # noqa: F401  (importing, not finding: a numba built for another NumPy fails here)
    except ImportError:
        return False
    return True


# The kernels are plain functions here, compiled by _numba_kernels(). They call each other through
# module globals, which _numba_kernels() rebinds to the compiled versions: that keeps them cacheable
# on disk (a kernel calling another through a closure variable is recompiled in every process).


def _k_mtg_torque(theta, omega, act, cm, cj, passive, out):  # pragma: no cover - compiled
    # Eqs. 5, 7, 8, 12 for one frame. cm (8, 2, 14): τ0, p1, p2, p3, x_scale, Γ, z_scale, R;
    # cj (5, 14): the passive exponents' gains and offsets, c. act (28,) = a.reshape(28).
    for j in range(theta.size):
        th = theta[j]
        om = omega[j]
        total = 0.0
        for d in range(2):
            tt = (cm[3, d, j] * th + cm[2, d, j]) * th + cm[1, d, j]
            # Clamps written as ifs, not max(): a NaN passes through, as np.maximum lets it in lbmsk.muscle.mtg.
            if tt < 0.0:
                tt = 0.0
            x = cm[4, d, j] * om
            if x < 0.0:
                x = 0.0
            f1 = (1.0 - x) / (1.0 + cm[5, d, j] * x)
            if f1 < 0.0:
                f1 = 0.0
            z = cm[6, d, j] * om
            if z < 0.0:
                z = 0.0
            f2 = (1.0 + cm[7, d, j] * z) / (1.0 + z)
            total += act[d * theta.size + j] * f1 * f2 * tt * cm[0, d, j]
        if passive:
            total += math.exp(cj[0, j] * th + cj[1, j]) - math.exp(cj[2, j] * th + cj[3, j]) - cj[4, j] * om
        out[j] = total


def _k_activation_rate(u, a, t_act, t_deact, out):  # pragma: no cover - compiled
    for i in range(a.size):  # Eq. 9
        f = 0.5 + 1.5 * a[i]
        d = u[i] - a[i]
        out[i] = d / (t_act * f) if d >= 0.0 else d * f / t_deact


def _k_excitation_terms(theta, omega, a, u, cm, cj, t_act, t_deact, passive, tau, rate):  # pragma: no cover
    # One call per evaluation of the excitation level: joint torques and Eq. 9 rates.
    _k_mtg_torque(theta, omega, a, cm, cj, passive, tau)
    _k_activation_rate(u, a, t_act, t_deact, rate)


def _k_lerp(times, values, slopes, t, out):  # pragma: no cover - compiled
    # Signal.__call__ for samples: linear interpolation, held constant outside the span.
    n = times.size
    if n == 1 or t <= times[0]:
        out[:] = values[0]
        return
    if t >= times[n - 1]:
        out[:] = values[n - 1]
        return
    lo, hi = 0, n - 1  # bisection: times[lo] <= t < times[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if times[mid] <= t:
            lo = mid
        else:
            hi = mid
    dt = t - times[lo]
    for k in range(out.size):
        out[k] = values[lo, k] + dt * slopes[lo, k]


def _k_lerp_table(times, table, t, out):  # pragma: no cover - compiled
    # _k_lerp with values and slopes side by side in one (n, 2w) table (one argument fewer).
    w = out.size
    _k_lerp(times, table[:, :w], table[:, w:], t, out)


def _k_free_state_terms(x, t, times, table, inputs, coef, tau, out):  # pragma: no cover - compiled
    # Everything of x' = f(t, x) but the accelerations, for 20 free coordinates: tau (20,) gets the
    # joint torques (pelvis 0), out[:20] the speeds and, at the excitation level, out[40:] da/dt.
    # ``inputs`` are the activations (activation level) or the excitations (excitation level),
    # interpolated here from ``table`` when ``times`` is not empty. ``coef`` packs the constants
    # (numba's dispatch costs about 0.07 us per argument): t_act, t_deact, passive, excitation,
    # then cm (8, 2, 14) and cj (5, 14) raveled.
    if times.size:
        _k_lerp_table(times, table, t, inputs)
    n = tau.size
    m = n - 6
    t_act, t_deact, passive, excitation = coef[0], coef[1], coef[2] != 0.0, coef[3] != 0.0
    cm = coef[4: 4 + 16 * m].reshape((8, 2, m))
    cj = coef[4 + 16 * m: 4 + 21 * m].reshape((5, m))
    for i in range(6):
        tau[i] = 0.0
    act = x[2 * n:] if excitation else inputs
    _k_mtg_torque(x[6:n], x[n + 6: 2 * n], act, cm, cj, passive, tau[6:])
    if excitation:
        _k_activation_rate(inputs, act, t_act, t_deact, out[2 * n:])
    for i in range(n):
        out[i] = x[n + i]


def _k_axpy(x, k, h, out):  # pragma: no cover - compiled
    for i in range(x.size):
        out[i] = x[i] + h * k[i]


def _k_rk4_update(x, k1, k2, k3, k4, h):  # pragma: no cover - compiled
    c = h / 6.0
    for i in range(x.size):
        x[i] += c * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


_KERNEL_NAMES = ("_k_mtg_torque", "_k_activation_rate", "_k_excitation_terms", "_k_axpy", "_k_rk4_update",
                 "_k_free_state_terms", "_k_lerp", "_k_lerp_table")


@functools.cache
def _numba_kernels():
    """Compile (or load from numba's on-disk cache) the per-evaluation kernels, in the order of
    _KERNEL_NAMES. They re-state Eqs. 5, 7, 8, 9 of :mod:`lbmsk.muscle.mtg` for one frame as scalar
    loops; tests check them against it."""
    import numba

    module = globals()
    # Callees first, so that each caller finds the compiled version under its global name.
    for name in ("_k_mtg_torque", "_k_activation_rate", "_k_lerp", "_k_lerp_table", "_k_axpy", "_k_rk4_update",
                 "_k_excitation_terms", "_k_free_state_terms"):
        if not isinstance(module[name], numba.core.registry.CPUDispatcher):
            module[name] = numba.njit(cache=True, nogil=True)(module[name])
    return tuple(module[name] for name in _KERNEL_NAMES)


def _kernel_coefficients(params: MTGParameters) -> tuple[np.ndarray, np.ndarray]:
    """The per-MTG (8, 2, 14) and per-joint (5, 14) constants of the compiled kernel, from the
    public parameter fields (the same algebra as lbmsk.muscle.mtg's precomputed coefficients)."""
    sign = np.array([1.0, -1.0])[:, None]
    gamma, r = params.gamma, params.asymptote_r
    cm = np.stack([
        params.tau0, params.poly[..., 0], params.poly[..., 1], params.poly[..., 2],
        sign / params.omega_max,  # ω -> normalised shortening velocity x = v / |ωmax|
        gamma,
        sign * params.slope_s * (gamma + 1.0) / ((1.0 - r) * params.omega_max),  # ω -> z (> 0 eccentric)
        r,
    ])
    with np.errstate(divide="ignore"):  # k = 0 gives ln 0 = -inf: that exponential is 0
        ln_k1, ln_k3 = np.log(params.k1), np.log(params.k3)
    cj = np.stack([-params.k2, params.k2 * params.theta_min + ln_k1, params.k4, -params.k4 * params.theta_max + ln_k3,
                   params.damping])
    return np.ascontiguousarray(cm), np.ascontiguousarray(cj)


class _MTGEvaluator:
    """Joint torques a+ C+ + a- C- (+ τp) and Eq. 9 rates for one frame, by kernel or numpy."""

    def __init__(self, params: MTGParameters, kernel: str):
        if kernel not in KERNELS:
            raise LbmskError(f"unknown kernel '{kernel}' (expected one of {', '.join(KERNELS)})")
        if kernel == "numba" and not numba_available():
            raise LbmskError("kernel 'numba' asked for but numba is not installed (pip install numba)")
        self.params = params
        self.kernel = "numba" if kernel == "numba" or (kernel == "auto" and numba_available()) else "numpy"
        self.t_act, self.t_deact = float(params.t_act), float(params.t_deact)
        self._zero_act = np.zeros(N_MTG)
        if self.kernel == "numba":
            self._mtg, self._rate, self._fused = _numba_kernels()[:3]
            self._cm, self._cj = _kernel_coefficients(params)
        else:
            self._buffers = MTGBuffers(())

    def torque(self, theta: np.ndarray, omega: np.ndarray, act: np.ndarray | None, passive: bool, out: np.ndarray) -> None:
        """Writes the 14 joint torques (N·m) into ``out``; ``act`` (28,) or None for passive only."""
        if self.kernel == "numba":
            self._mtg(theta, omega, self._zero_act if act is None else act, self._cm, self._cj, passive, out)
            return
        terms = mtg_terms(self.params, theta, omega, (self._zero_act if act is None else act).reshape(2, N_JOINTS),
                          out=self._buffers)
        if passive:
            out[:] = terms.joint_torque
        else:
            np.subtract(terms.joint_torque, terms.passive, out=out)

    def torque_and_rate(self, theta: np.ndarray, omega: np.ndarray, a: np.ndarray, u: np.ndarray, passive: bool,
                        tau: np.ndarray, rate: np.ndarray) -> None:
        """:meth:`torque` with activations ``a`` and :meth:`rate` for excitations ``u`` in one go."""
        if self.kernel == "numba":
            self._fused(theta, omega, a, u, self._cm, self._cj, self.t_act, self.t_deact, passive, tau, rate)
        else:
            self.torque(theta, omega, a, passive, tau)
            self.rate(u, a, rate)

    def rate(self, u: np.ndarray, a: np.ndarray, out: np.ndarray) -> None:
        """Writes da/dt (1/s) of Eq. 9 for the 28 activations into ``out``."""
        if self.kernel == "numba":
            self._rate(u, a, self.t_act, self.t_deact, out)
        else:
            out[:] = activation_rate(u, a, self.t_act, self.t_deact)


# --------------------------------------------------------------------------------------------
# The right-hand side
# --------------------------------------------------------------------------------------------


class ForwardDynamics:
    """One level's state equation x' = f(t, x) for a subject's model (the system object).

    ``level`` one of :data:`LEVELS`; ``inputs`` as in the module doc; ``params`` the MTG parameters
    (default ``mtg_parameters(model.subject)``; unused at the torque level); ``passive`` adds Eq. 5's
    passive torques (active, activation and excitation levels); ``loads`` a
    :class:`PrescribedLoads` (or ExternalLoads XML path / ExternalForce list); ``locked`` names
    coordinates held fixed at their initial values; ``extra_torque(t, q, qd) -> (20,)`` adds
    generalized forces (N, N·m) on top of the level's (a servo, a controller).

    The state holds only the free coordinates: x = [q_F, qd_F (+ a (28))] with F =
    :attr:`free` (all 20 when nothing is locked)."""

    def __init__(self, model: Model, level: str, inputs: Any, params: MTGParameters | None = None, *,
                 passive: bool = True, loads: Any = None, locked: Sequence[str] = (),
                 extra_torque: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None,
                 kernel: str = "auto"):
        self.model = model
        self.level = _level(level)
        self.signal = _as_signal(self.level, inputs)
        self.passive = bool(passive) and self.level != "torque"
        self.loads = _as_loads(loads)
        self.extra_torque = extra_torque
        unknown = [name for name in locked if name not in BY_NAME]
        if unknown:
            raise LbmskError(f"cannot lock unknown coordinate(s) {', '.join(unknown)}")
        lock = {BY_NAME[name].index for name in locked}
        self.free = np.array([i for i in range(_NQ) if i not in lock], dtype=int)
        self.locked = tuple(COORDINATE_NAMES[i] for i in sorted(lock))
        if self.free.size == 0:
            raise LbmskError("every coordinate is locked: nothing to simulate")
        self.n_free = int(self.free.size)
        self.has_activation_state = self.level == "excitation"
        self.n_states = 2 * self.n_free + (N_MTG if self.has_activation_state else 0)
        self.evaluator = None
        if self.level != "torque":
            if params is None:
                params = mtg_parameters(model.subject)
            self.evaluator = _MTGEvaluator(params, kernel)
        self.params = params
        self.kernel = self.evaluator.kernel if self.evaluator is not None else "none"
        pm = model.pin_model
        self._pm, self._pd = pm, pm.createData()  # own Data: independent of model.pin_data users
        self._q = np.zeros(_NQ)  # full q and qd when coordinates are locked
        self._v = np.zeros(_NQ)
        self._tau = np.zeros(_NQ)
        self._tau_joints = self._tau[_JOINTS]  # a view: the MTG kernels write the joint torques in place
        self._joint_tau = np.zeros(N_JOINTS)
        self._zero = np.zeros(_NQ)
        self._all_free = self.n_free == _NQ
        self._fext = None
        if self.loads is not None:
            body_joint = model.body_joint
            unknown = [b for b in self.loads.bodies if b not in body_joint]
            if unknown:
                raise LbmskError(f"external loads on unknown bodies: {', '.join(unknown)} (model bodies: {', '.join(body_joint)})")
            self._fext = pin.StdVec_Force()
            for _ in range(pm.njoints):
                self._fext.append(pin.Force.Zero())
            self._load_joints = [(body_joint[b], self.loads.signals[b]) for b in self.loads.bodies]
        self._actuate = {"torque": self._actuate_torque, "active": self._actuate_active,
                         "activation": self._actuate_activation, "excitation": self._actuate_excitation}[self.level]
        self.nfev = 0
        fast = self._fast_rhs()
        if fast is not None:
            self.rhs_unchecked = fast  # shadows the generic method for this instance

    def _fast_rhs(self) -> Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None:
        """The common case -- nothing locked, no loads, compiled kernels -- as one closure: a kernel
        call and Pinocchio's ABA, with no attribute look-ups or slicing in Python (see benchmarks/)."""
        if not (self._all_free and self._fext is None):
            return None
        pm, pd, aba, signal, tau, extra = self._pm, self._pd, pin.aba, self.signal, self._tau, self.extra_torque
        n = _NQ
        compiled = numba_available() and self.kernel != "numpy"
        if compiled and signal.func is None:  # samples: interpolated inside the compiled kernels
            times, values, slopes = signal.time, signal.values, np.ascontiguousarray(signal._slope)
        else:
            times, values, slopes = np.empty(0), np.empty((0, 0)), np.empty((0, 0))
        if self.level == "torque":
            if times.size:
                lerp = _numba_kernels()[6]

                def rhs(t, x, out):
                    self.nfev += 1
                    q, v = x[:n], x[n: 2 * n]
                    lerp(times, values, slopes, t, tau)
                    if extra is not None:
                        np.add(tau, extra(t, q, v), out=tau)
                    out[n: 2 * n] = aba(pm, pd, q, v, tau)
                    out[:n] = v
                    return out
                return rhs

            def rhs(t, x, out):
                self.nfev += 1
                q, v = x[:n], x[n: 2 * n]
                tau[:] = signal(t, q, v)
                if extra is not None:
                    np.add(tau, extra(t, q, v), out=tau)
                out[n: 2 * n] = aba(pm, pd, q, v, tau)
                out[:n] = v
                return out
            return rhs
        if self.evaluator.kernel != "numba" or self.level == "active":
            return None
        terms = _numba_kernels()[5]
        ev = self.evaluator
        coef = np.concatenate([[ev.t_act, ev.t_deact, float(self.passive), float(self.level == "excitation")],
                               ev._cm.ravel(), ev._cj.ravel()])
        table = np.ascontiguousarray(np.hstack([values, np.vstack([slopes, np.zeros((1, values.shape[1]))])])) \
            if times.size else np.empty((0, 0))
        buffer = np.zeros(N_MTG)

        if times.size:
            def rhs(t, x, out):
                self.nfev += 1
                terms(x, t, times, table, buffer, coef, tau, out)
                if extra is not None:
                    np.add(tau, extra(t, x[:n], x[n: 2 * n]), out=tau)
                out[n: 2 * n] = aba(pm, pd, x[:n], x[n: 2 * n], tau)
                return out
            return rhs

        def rhs(t, x, out):
            self.nfev += 1
            q, v = x[:n], x[n: 2 * n]
            terms(x, t, times, table, signal(t, q, v), coef, tau, out)
            if extra is not None:
                np.add(tau, extra(t, q, v), out=tau)
            out[n: 2 * n] = aba(pm, pd, q, v, tau)
            return out

        return rhs

    # -- state packing --------------------------------------------------------------------

    def pack(self, q: np.ndarray, qd: np.ndarray, a: np.ndarray | None = None) -> np.ndarray:
        """State vector from full q (20,), qd (20,) and, at the excitation level, a (2, 14)."""
        parts = [np.asarray(q, float)[self.free], np.asarray(qd, float)[self.free]]
        if self.has_activation_state:
            parts.append(np.zeros(N_MTG) if a is None else np.asarray(a, float).reshape(N_MTG))
        return np.concatenate(parts)

    def unpack(self, x: np.ndarray, q_hold: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(q (20,), qd (20,), a (28,) or None) from a state; locked coordinates from ``q_hold``."""
        q = np.array(q_hold, dtype=float)
        qd = np.zeros(_NQ)
        q[self.free] = x[: self.n_free]
        qd[self.free] = x[self.n_free: 2 * self.n_free]
        a = x[2 * self.n_free:].copy() if self.has_activation_state else None
        return q, qd, a

    def hold(self, q0: np.ndarray) -> None:
        """Set the values at which locked coordinates are held (the initial q)."""
        self._q[:] = q0

    # -- the levels: generalized forces into self._tau (and da/dt into out) ------------------

    def _actuate_torque(self, t, q, v, x, out):
        self._tau[:] = self.signal(t, q, v)

    def _actuate_active(self, t, q, v, x, out):
        tau = self._tau
        tau[:] = self.signal(t, q, v)
        if self.passive:
            self.evaluator.torque(q[_JOINTS], v[_JOINTS], None, True, self._joint_tau)
            tau[_JOINTS] += self._joint_tau

    def _actuate_activation(self, t, q, v, x, out):
        self.evaluator.torque(q[_JOINTS], v[_JOINTS], self.signal(t, q, v), self.passive, self._tau_joints)

    def _actuate_excitation(self, t, q, v, x, out):
        a = x[2 * self.n_free:]
        self.evaluator.torque_and_rate(q[_JOINTS], v[_JOINTS], a, self.signal(t, q, v), self.passive,
                                       self._tau_joints, out[2 * self.n_free:])

    # -- evaluation -----------------------------------------------------------------------

    def _full_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nf = self.n_free
        if self._all_free:
            return x[:nf], x[nf: 2 * nf]
        self._q[self.free] = x[:nf]
        self._v[self.free] = x[nf: 2 * nf]
        return self._q, self._v

    def _external_forces(self, t: float, q: np.ndarray):
        pm, pd, fext = self._pm, self._pd, self._fext
        pin.forwardKinematics(pm, pd, q)
        for jid, signal in self._load_joints:
            w = signal(t)
            # The wrench about the ground origin, in ground, expressed in the joint's frame.
            fext[jid] = pd.oMi[jid].actInv(pin.Force(w[:3], w[3:]))
        return fext

    def rhs_into(self, t: float, x: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Writes x' (same layout as x) into ``out`` and returns it; a non-finite x' raises
        :class:`SimulationError`."""
        self.rhs_unchecked(t, x, out)
        if not math.isfinite(float(out.sum())):  # one reduction: NaN and +-inf all propagate into the sum
            self._non_finite(t, x, out)
        return out

    def rhs_unchecked(self, t: float, x: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`rhs_into` without the finiteness check (fixed-step RK4 checks the state once per step)."""
        self.nfev += 1
        q, v = self._full_state(x)
        self._actuate(t, q, v, x, out)
        tau = self._tau
        if self.extra_torque is not None:
            tau += self.extra_torque(t, q, v)
        nf = self.n_free
        fext = self._external_forces(t, q) if self._fext is not None else None
        if self._all_free:
            if fext is None:
                out[nf: 2 * nf] = pin.aba(self._pm, self._pd, q, v, tau)
            else:
                out[nf: 2 * nf] = pin.aba(self._pm, self._pd, q, v, tau, fext)
            out[:nf] = v
        else:
            out[nf: 2 * nf] = self._constrained_accelerations(q, v, tau, fext)
            out[:nf] = x[nf: 2 * nf]
        return out

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        """x' as a new array (for scipy's solve_ivp)."""
        return self.rhs_into(t, x, np.empty(self.n_states))

    def _constrained_accelerations(self, q, v, tau, fext) -> np.ndarray:
        # Locked coordinates are ideal holds: q̈_L = 0, so M_FF q̈_F = τ_F - h_F with h = RNEA(q, qd, 0).
        pm, pd = self._pm, self._pd
        h = pin.rnea(pm, pd, q, v, self._zero) if fext is None else pin.rnea(pm, pd, q, v, self._zero, fext)
        rhs = tau[self.free] - h[self.free]
        upper = pin.crba(pm, pd, q)
        if self.n_free == 1:
            i = self.free[0]
            return rhs / upper[i, i]
        mff = upper[np.ix_(self.free, self.free)]
        mff = np.triu(mff) + np.triu(mff, 1).T
        return np.linalg.solve(mff, rhs)

    def _non_finite(self, t: float, x: np.ndarray, out: np.ndarray):
        names = [COORDINATE_NAMES[i] for i in self.free]
        labels = names + [f"{n}_speed" for n in names] + (activation_columns() if self.has_activation_state else [])
        bad_x = np.flatnonzero(~np.isfinite(x))
        if bad_x.size:
            raise SimulationError(f"the state became non-finite at t = {t:.6g} s ({labels[bad_x[0]]} = {x[bad_x[0]]}): "
                                  "the simulation diverged (smaller step or tighter tolerances, or check the inputs)")
        bad = np.flatnonzero(~np.isfinite(out))[0]
        what = labels[bad] if bad >= self.n_free else names[bad]
        kind = "acceleration" if self.n_free <= bad < 2 * self.n_free else "derivative"
        raise SimulationError(f"non-finite {kind} of {what.removesuffix('_speed')} at t = {t:.6g} s "
                              f"(value {out[bad]}): the simulation diverged (check the inputs and the initial state)")

    def generalized_forces(self, t: float, x: np.ndarray) -> np.ndarray:
        """The actuators' generalized forces (20,) at (t, x): the level's joint torques (MTG and
        passive, or the input τ) plus ``extra_torque``; external loads not included."""
        scratch = np.empty(self.n_states)
        q, v = self._full_state(x)
        self._actuate(t, q, v, x, scratch)
        tau = self._tau.copy()
        if self.extra_torque is not None:
            tau += self.extra_torque(t, q, v)
        return tau


# --------------------------------------------------------------------------------------------
# Integrators
# --------------------------------------------------------------------------------------------


def _output_times(t0: float, t_end: float, dt: float) -> np.ndarray:
    n = int(math.floor((t_end - t0) / dt + 1e-9))
    times = t0 + dt * np.arange(n + 1)
    if t_end - times[-1] > 1e-9 * max(1.0, abs(t_end)):
        times = np.append(times, t_end)
    times[-1] = min(times[-1], t_end)
    return times


def integrate_rk4(system: ForwardDynamics, t0: float, t_end: float, x0: np.ndarray, dt: float,
                  every: int = 1, record: bool = False):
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
        axpy, update = _numba_kernels()[3:5]
    else:
        axpy = update = None
    tau = system._tau
    j = 0
    for i in range(n_steps):
        t = t0 + i * dt
        h = dt if i < n_steps - 1 else t_end - t
        f(t, x, k1)
        if i % every == 0:
            times[j], states[j] = t, x
            if record:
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
    times[j], states[j] = t_end, x
    if record:
        derivs[j] = system.rhs_into(t_end, x, k1)
        forces[j] = tau
        return times, states, derivs, forces
    return times, states


def integrate_solve_ivp(system: ForwardDynamics, t0: float, t_end: float, x0: np.ndarray,
                        integrator: Integrator) -> tuple[np.ndarray, np.ndarray, Any]:
    """scipy solve_ivp with the integrator's method and tolerances, sampled every sample_dt."""
    from scipy.integrate import solve_ivp

    t_eval = _output_times(t0, t_end, integrator.sample_dt)
    solution = solve_ivp(system.rhs, (t0, t_end), x0, method=integrator.method, t_eval=t_eval,
                         rtol=integrator.rtol, atol=integrator.atol, max_step=integrator.max_step)
    if not solution.success:
        reached = solution.t[-1] if solution.t.size else t0
        raise SimulationError(f"solve_ivp ({integrator.method}) stopped at t = {reached:.6g} s: {solution.message}")
    states = solution.y.T
    if not np.isfinite(states).all():
        system._non_finite(float(solution.t[np.argmin(np.isfinite(states).all(axis=1))]), states[-1], states[-1])
    return solution.t, states, solution


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass
class SimulationResult:
    """A forward simulation sampled at ``time`` (s, (n,)).

    ``q``, ``qd``, ``qdd`` (n, 20): m, m/s, m/s² for ``pelvis_t*`` and rad, rad/s, rad/s² otherwise;
    ``generalized_forces`` (n, 20): the actuators' forces (N) and torques (N·m) that acted (joint
    torques incl. passive, the input τ, plus any extra torque; external loads not included);
    ``a`` (2, n, 14): activations (the input at the activation level, the state at the excitation
    level; None below); ``u`` (2, n, 14): the excitations (excitation level only)."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    generalized_forces: np.ndarray
    a: np.ndarray | None
    u: np.ndarray | None
    level: str
    integrator: Integrator
    locked: tuple[str, ...] = ()
    passive: bool = True
    nfev: int = 0
    wall_time_s: float = 0.0
    kernel: str = "none"
    notes: list[str] = dataclasses.field(default_factory=list)
    coordinate_names: tuple[str, ...] = COORDINATE_NAMES

    @property
    def n_frames(self) -> int:
        return self.time.size

    @property
    def real_time_factor(self) -> float:
        """Simulated time over wall-clock time."""
        span = float(self.time[-1] - self.time[0])
        return span / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def column(self, name: str) -> np.ndarray:
        """q of a coordinate, its ``_speed``, or an activation ``<coordinate>_pos``/``_neg``."""
        if name in BY_NAME:
            return self.q[:, BY_NAME[name].index]
        if name.endswith("_speed") and name[:-6] in BY_NAME:
            return self.qd[:, BY_NAME[name[:-6]].index]
        for suffix, row in (("_pos", 0), ("_neg", 1)):
            if name.endswith(suffix) and name[:-4] in JOINT_NAMES and self.a is not None:
                return self.a[row, :, JOINT_NAMES.index(name[:-4])]
        raise KeyError(name)


def activation_columns() -> list[str]:
    """``<coordinate>_pos``, ``<coordinate>_neg`` per joint coordinate (static optimisation's order)."""
    return [f"{name}_{d}" for name in JOINT_NAMES for d in ("pos", "neg")]


def _interleave(per_mtg: np.ndarray) -> np.ndarray:
    """(2, n, 14) -> (n, 28) in :func:`activation_columns` order."""
    return np.stack([per_mtg[0], per_mtg[1]], axis=2).reshape(per_mtg.shape[1], -1)


def _deinterleave(table: np.ndarray) -> np.ndarray:
    """(n, 28) in activation_columns order -> (2, n, 14)."""
    return table.reshape(table.shape[0], N_JOINTS, 2).transpose(2, 0, 1).copy()


def simulation_columns(with_activations: bool) -> list[str]:
    """Output column labels: the 20 coordinates, ``<coordinate>_speed`` and, optionally, the 28 activations."""
    columns = list(COORDINATE_NAMES) + [f"{name}_speed" for name in COORDINATE_NAMES]
    return columns + (activation_columns() if with_activations else [])


def write_simulation(result: SimulationResult, path: str | Path, header: Mapping[str, str] | None = None,
                     in_degrees: bool = False) -> Path:
    """Write the motion (q, qd and a) atomically as Storage v1 (.sto/.mot) or CSV (.csv): columns
    of :func:`simulation_columns`; radians (``inDegrees=no``) unless ``in_degrees`` (rotations in
    deg and deg/s). The file reads back with ``lbmsk id`` as a motion (the extra columns are
    ignored and reported)."""
    from lbmsk._version import __version__
    from lbmsk.io.storage import write_storage

    scale = np.array([1.0 if c.translational or not in_degrees else 180.0 / math.pi for c in COORDINATES])
    blocks = [result.q * scale, result.qd * scale]
    if result.a is not None:
        blocks.append(_interleave(result.a))
    items = {"lbmsk_version": __version__, "level": result.level, "integrator": result.integrator.describe(),
             "passive_torques": "on" if result.passive and result.level != "torque" else "off",
             "contact_model": "none (external loads are prescribed inputs only)"}
    if result.locked:
        items["locked"] = " ".join(result.locked)
    items.update({str(k): str(v) for k, v in (header or {}).items()})
    unit = "deg and deg/s" if in_degrees else "rad and rad/s"
    items["units"] = f"time in s; pelvis_t* in m and m/s; rotations in {unit}; activations 0-1"
    for i, note in enumerate(result.notes, 1):
        items[f"note_{i}"] = note
    write_storage(path, result.time, simulation_columns(result.a is not None), np.hstack(blocks),
                  name="lbmsk forward simulation", in_degrees=in_degrees, header=items)
    return Path(path)


# --------------------------------------------------------------------------------------------
# simulate()
# --------------------------------------------------------------------------------------------


def simulate(model: Model, level: str, inputs: Any, t_end: float, *, params: MTGParameters | None = None,
             t0: float | None = None, q0: np.ndarray | None = None, qd0: np.ndarray | None = None,
             a0: np.ndarray | None = None, passive: bool = True, loads: Any = None, locked: Sequence[str] = (),
             extra_torque: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None,
             integrator: Integrator | None = None, kernel: str = "auto") -> SimulationResult:
    """Integrate one model level from ``t0`` (default: the inputs' first sample time, or 0 for a
    callable) to ``t_end`` (s).

    ``q0``, ``qd0`` (20,): initial coordinates and speeds (default 0: the neutral posture at rest,
    pelvis origin at the ground origin); ``a0`` (2, 14): initial activations at the excitation
    level (default 0, relaxed). Locked coordinates are held at ``q0`` (their ``qd0`` must be 0).
    Other arguments as :class:`ForwardDynamics` and :class:`Integrator`. Raises
    :class:`SimulationError` when the state diverges, :class:`LbmskError` for bad arguments."""
    integrator = integrator or Integrator()
    system = ForwardDynamics(model, level, inputs, params, passive=passive, loads=loads, locked=locked,
                             extra_torque=extra_torque, kernel=kernel)
    span = system.signal.span
    t0 = float(span[0] if (t0 is None and span is not None) else (0.0 if t0 is None else t0))
    t_end = float(t_end)
    if not (math.isfinite(t_end) and t_end > t0):
        raise LbmskError(f"t_end ({t_end:g} s) must be after the start time ({t0:g} s)")
    tol = 1e-9 * max(1.0, abs(t_end))
    for what, cover in (("inputs", span), ("external loads", system.loads.span if system.loads else None)):
        if cover is not None and (t0 < cover[0] - tol or t_end > cover[1] + tol):
            raise LbmskError(f"the {what} cover {cover[0]:g} to {cover[1]:g} s, the simulation {t0:g} to {t_end:g} s")
    q0 = np.zeros(_NQ) if q0 is None else np.asarray(q0, dtype=float)
    qd0 = np.zeros(_NQ) if qd0 is None else np.asarray(qd0, dtype=float)
    if q0.shape != (_NQ,) or qd0.shape != (_NQ,):
        raise LbmskError(f"q0 and qd0 must have shape ({_NQ},), got {q0.shape} and {qd0.shape}")
    if not (np.isfinite(q0).all() and np.isfinite(qd0).all()):
        raise LbmskError("the initial state must be finite")
    moving = [name for name in system.locked if qd0[BY_NAME[name].index] != 0.0]
    if moving:
        raise LbmskError(f"locked coordinate(s) {', '.join(moving)} must start at rest (qd0 = 0)")
    if a0 is not None:
        a0 = np.asarray(a0, dtype=float).reshape(2, N_JOINTS)
        if not np.isfinite(a0).all():
            raise LbmskError("the initial activations must be finite")
    _check_unit_interval(system)
    probe = system.signal(t0, q0, qd0)
    if probe.size != _input_width(system.level) or not np.isfinite(probe).all():
        raise LbmskError(f"{system.level} inputs at t = {t0:g} s: expected {_input_width(system.level)} finite values, got {probe.size}"
                         + ("" if probe.size != _input_width(system.level) else " with non-finite entries"))
    system.hold(q0)
    x0 = system.pack(q0, qd0, a0)

    start = _time.perf_counter()
    if integrator.method == "rk4":
        every = max(1, int(round(integrator.sample_dt / integrator.dt)))
        times, states, derivs, forces = integrate_rk4(system, t0, t_end, x0, integrator.dt, every, record=True)
    else:
        times, states, _ = integrate_solve_ivp(system, t0, t_end, x0, integrator)
        derivs = forces = None
    wall = _time.perf_counter() - start
    nfev = system.nfev
    return _record(system, times, states, q0, integrator, nfev, wall, derivs, forces)


def _check_unit_interval(system: ForwardDynamics) -> None:
    if system.level in ("activation", "excitation") and system.signal.values is not None:
        values = system.signal.values
        if values.min() < 0.0 or values.max() > 1.0:
            row, col = np.unravel_index(np.argmax(np.maximum(values - 1.0, -values)), values.shape)
            raise LbmskError(f"{system.level} {activation_columns()[_file_index(col)]} = {values[row, col]:g} at "
                             f"t = {system.signal.time[row]:g} s is outside [0, 1]")


def _file_index(col: int) -> int:
    """Index in activation_columns() of entry ``col`` of a (2, 14)-raveled activation vector."""
    row, joint = divmod(col, N_JOINTS)
    return 2 * joint + row


def _record(system: ForwardDynamics, times: np.ndarray, states: np.ndarray, q_hold: np.ndarray,
            integrator: Integrator, nfev: int, wall: float, derivs: np.ndarray | None = None,
            tau: np.ndarray | None = None) -> SimulationResult:
    """Full q, qd, qdd, the actuators' forces and a/u at every sample (one more evaluation each,
    unless the integrator recorded ``derivs`` and ``tau`` already)."""
    n = times.size
    nf = system.n_free
    free = system.free
    q = np.repeat(q_hold[None, :], n, axis=0)
    qd = np.zeros((n, _NQ))
    qdd = np.zeros((n, _NQ))
    q[:, free] = states[:, :nf]
    qd[:, free] = states[:, nf: 2 * nf]
    if derivs is None or tau is None:
        derivs = np.empty((n, system.n_states))
        tau = np.empty((n, _NQ))
        f = system.rhs_into
        for k, t in enumerate(times.tolist()):
            f(t, states[k], derivs[k])
            tau[k] = system._tau  # what that evaluation handed to ABA: the level's forces + extra_torque
    qdd[:, free] = derivs[:, nf: 2 * nf]
    a = u = None
    if system.level in ("activation", "excitation"):
        inputs = system.signal.sample(times, q, qd)
        a, u = (inputs, None) if system.level == "activation" else (states[:, 2 * nf:], inputs)
    per_mtg = (lambda arr: None if arr is None else arr.reshape(n, 2, N_JOINTS).transpose(1, 0, 2).copy())
    return SimulationResult(times.copy(), q, qd, qdd, tau, per_mtg(a), per_mtg(u), system.level, integrator,
                            locked=system.locked, passive=system.passive, nfev=nfev, wall_time_s=wall,
                            kernel=system.kernel)


# --------------------------------------------------------------------------------------------
# Energy
# --------------------------------------------------------------------------------------------


def passive_potential_energy(params: MTGParameters, theta: np.ndarray) -> np.ndarray:
    """J, the elastic energy of Eq. 5's passive elements summed over the 14 joints, θ (..., 14):
    V = (k1/k2) exp(-k2 (θ - θmax-)) + (k3/k4) exp(k4 (θ - θmax+)), so that τp + c ω = -dV/dθ."""
    theta = np.asarray(theta, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        low = np.where(params.k2 > 0, params.k1 / params.k2, 0.0) * np.exp(-params.k2 * (theta - params.theta_min))
        high = np.where(params.k4 > 0, params.k3 / params.k4, 0.0) * np.exp(params.k4 * (theta - params.theta_max))
    return (low + high).sum(axis=-1)


def energy(model: Model, q: np.ndarray, qd: np.ndarray, params: MTGParameters | None = None) -> dict[str, np.ndarray]:
    """Mechanical energy (J) per frame of q, qd (n, 20): ``kinetic`` 0.5 qd' M(q) qd, ``potential``
    -m g·com (gravity -Y, zero at the ground origin), ``elastic`` the passive elements' energy
    (when ``params`` is given, else 0) and their ``total``."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qd = np.atleast_2d(np.asarray(qd, dtype=float))
    pm = model.pin_model
    pd = pm.createData()
    gravity = pm.gravity.linear
    mass = model.total_mass
    kinetic = np.empty(q.shape[0])
    potential = np.empty(q.shape[0])
    for k in range(q.shape[0]):
        kinetic[k] = 0.5 * qd[k] @ model.mass_matrix(q[k]) @ qd[k]
        potential[k] = -mass * gravity @ pin.centerOfMass(pm, pd, q[k])
    elastic = passive_potential_energy(params, q[:, _JOINTS]) if params is not None else np.zeros(q.shape[0])
    return {"kinetic": kinetic, "potential": potential, "elastic": elastic, "total": kinetic + potential + elastic}


# --------------------------------------------------------------------------------------------
# Files: inputs and initial states
# --------------------------------------------------------------------------------------------


def input_columns(level: str) -> tuple[list[str], list[str]]:
    """(required, optional) input-file columns of a level.

    torque / active: ``<coordinate>_moment`` for the 14 joint coordinates (N·m; at the active level
    the active torques τa), optionally ``pelvis_t*_force`` (N) and ``pelvis_{tilt,list,rotation}_moment``
    (N·m), default 0 -- the columns ``lbmsk id`` writes. activation / excitation:
    ``<coordinate>_pos`` and ``<coordinate>_neg`` (0-1) -- the columns of ``lbmsk so``."""
    level = _level(level)
    if level in ("torque", "active"):
        labels = [f"{c.name}_force" if c.translational else f"{c.name}_moment" for c in COORDINATES]
        return labels[6:], labels[:6]
    return activation_columns(), []


def inputs_from_storage(storage: Any, level: str, clip: bool = False) -> tuple[Signal, list[str]]:
    """A level's input Signal from a :class:`lbmsk.io.storage.Storage` (columns of
    :func:`input_columns`; other columns are ignored). Activations/excitations outside [0, 1] are
    an error naming the column and time, or clipped with ``clip`` (reported). Returns
    (signal, notes)."""
    level = _level(level)
    required, optional = input_columns(level)
    columns = {name: i for i, name in enumerate(storage.column_names)}
    missing = [name for name in required if name not in columns]
    if missing:
        raise MotionFileError(storage.path, f"missing {level} input column(s) {', '.join(missing)}")
    notes = []
    ignored = [name for name in storage.column_names if name not in required and name not in optional]
    if ignored:
        notes.append(f"ignored input columns: {', '.join(ignored)}")
    n = storage.time.size
    if level in ("torque", "active"):
        values = np.zeros((n, _NQ))
        for i, name in enumerate(optional + required):
            if name in columns:
                values[:, i] = storage.data[:, columns[name]]
        return Signal(storage.time, values), notes
    table = storage.data[:, [columns[name] for name in required]]
    outside = (table < 0.0) | (table > 1.0)
    if outside.any():
        if not clip:
            row, col = (int(i) for i in np.argwhere(outside)[0])
            raise MotionFileError(storage.path, f"{level} {table[row, col]:g} at t = {storage.time[row]:g} s is outside "
                                  "[0, 1] (use --clip to clip)", column=required[col])
        notes.append(f"{int(outside.sum())} {level} value(s) outside [0, 1] clipped")
        table = np.clip(table, 0.0, 1.0)
    per_mtg = _deinterleave(table)  # (2, n, 14)
    return Signal(storage.time, per_mtg.transpose(1, 0, 2).reshape(n, N_MTG)), notes


def initial_state_from_storage(storage: Any, model: Model, time: float | None = None,
                               in_degrees: bool | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(q0 (20,), qd0 (20,), a0 (2, 14) or None) from a motion or simulation file, at ``time``
    (s; default the first row; linearly interpolated). Coordinates map as for inverse dynamics
    (degrees converted); ``<coordinate>_speed`` columns give qd0 (0 where absent; deg/s when the
    file is in degrees), ``<coordinate>_pos/_neg`` give a0 (None unless all 28 are present)."""
    from lbmsk.io.motion import motion_from_storage

    degrees = storage.in_degrees if in_degrees is None else in_degrees
    motion = motion_from_storage(storage, model, in_degrees=degrees)
    t = float(storage.time[0] if time is None else time)
    if t < storage.time[0] - 1e-9 or t > storage.time[-1] + 1e-9:
        raise MotionFileError(storage.path, f"initial time {t:g} s is outside the file ({storage.time[0]:g} to {storage.time[-1]:g} s)")

    def at(values: np.ndarray) -> float:
        return float(np.interp(t, storage.time, values))

    q0 = np.array([at(motion.q[:, i]) for i in range(_NQ)])
    columns = {name: i for i, name in enumerate(storage.column_names)}
    qd0 = np.zeros(_NQ)
    for c in COORDINATES:
        label = f"{c.name}_speed"
        if label in columns:
            scale = math.pi / 180.0 if degrees and not c.translational else 1.0
            qd0[c.index] = scale * at(storage.data[:, columns[label]])
    a0 = None
    if all(name in columns for name in activation_columns()):
        a0 = np.array([at(storage.data[:, columns[name]]) for name in activation_columns()]).reshape(N_JOINTS, 2).T.copy()
    return q0, qd0, a0


