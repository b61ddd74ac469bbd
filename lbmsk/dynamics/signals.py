"""Inputs over time for forward simulation: :class:`Signal` (samples linearly interpolated, or a
callable ``f(t)`` / ``f(t, q, qd)``) and the per-level input layout.

Per level (:data:`lbmsk.conventions.MODEL_LEVELS`) the input is

* torque, active: values (n, 20) -- all generalized forces, N for ``pelvis_t*`` and N·m otherwise
  -- or (n, 14), the joint torques only; a callable returns (20,) or (14,);
* activation, excitation: values (2, n, 14) (the MTG layout: row 0 the "+" MTGs), in [0, 1],
  held as (n, 28) = a.reshape(28) per sample; a callable returns (2, 14).
"""

from __future__ import annotations

import bisect
import inspect
from collections.abc import Callable
from typing import Any

import numpy as np

from lbmsk.conventions import MODEL_LEVELS
from lbmsk.errors import InputError
from lbmsk.model.coordinates import JOINT_NAMES, N_COORDINATES

N_JOINTS = len(JOINT_NAMES)  # 14
N_MTG = 2 * N_JOINTS  # 28
_NQ = N_COORDINATES  # 20
_JOINTS = slice(6, _NQ)


def check_level(level: str) -> str:
    """``level`` if it is one of :data:`lbmsk.conventions.MODEL_LEVELS`, else an LbmskError."""
    if level not in MODEL_LEVELS:
        raise InputError(f"unknown model level '{level}' (expected one of {', '.join(MODEL_LEVELS)})")
    return level


def input_width(level: str) -> int:
    """Values per input sample: 20 generalized forces (torque, active) or 28 activations."""
    return _NQ if level in ("torque", "active") else N_MTG




class Signal:
    """A vector input u(t): samples linearly interpolated (held constant outside their span), or a
    callable ``f(t)`` / ``f(t, q, qd)``. ``width`` is the length of the returned vector.

    ``hold=True`` reads the samples as held over the step before each (sample k applies on
    (t_(k-1), t_k], the reading :data:`lbmsk.conventions.EXCITATION_ROWS_HELD`): what the dynamic
    static optimisation's excitations mean. The integrators then integrate each step between samples
    with its one value (:meth:`breakpoints`, :meth:`freeze`), so that a replay is exact to the
    integrator's tolerance rather than smeared across the jumps.

    Calling a Signal as ``signal(t, q, qd)`` returns a (width,) float array (a buffer reused by the
    next call for sampled signals: copy it to keep it)."""

    def __init__(self, time: np.ndarray | None = None, values: np.ndarray | None = None,
                 func: Callable[..., Any] | None = None, width: int | None = None, hold: bool = False):
        self.hold = bool(hold)
        self._frozen: np.ndarray | None = None
        if func is not None:
            if hold:
                raise ValueError("hold applies to samples, not to a callable")
            if time is not None or values is not None:
                raise ValueError("give either samples (time, values) or a callable, not both")
            self.func: Callable[..., Any] | None = func
            self.time = None
            self.values = None
            self.width = width
            self._stateful = _takes_state(func)
            return
        t = np.asarray(time, dtype=float)
        v = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise InputError(f"input time must be a non-empty 1-D array, got shape {t.shape}")
        if v.ndim != 2 or v.shape[0] != t.size:
            raise InputError(f"input values must have shape ({t.size}, k), got {v.shape}")
        if not (np.isfinite(t).all() and np.isfinite(v).all()):
            raise InputError("input samples must be finite")
        if t.size > 1 and np.any(np.diff(t) <= 0.0):
            raise InputError("input time must increase strictly")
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

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Sample times strictly inside (t0, t1) where a held signal jumps (none otherwise)."""
        if not self.hold or self.time is None:
            return np.zeros(0)
        return self.time[(self.time > t0) & (self.time < t1)]

    def freeze(self, t: float | None) -> None:
        """Return the value at ``t`` for every call until ``freeze(None)``: an integrator stepping
        inside one held step asks for it at the step's middle, so that an evaluation at either end
        cannot pick up the neighbouring step's value."""
        self._frozen = None if t is None else np.array(self._held(float(t)))

    def _held(self, t: float) -> np.ndarray:
        assert self.values is not None  # a sampled signal
        i = min(bisect.bisect_left(self._tlist, t), len(self._tlist) - 1)  # t_(i-1) < t <= t_i
        return self.values[i]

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
        assert self.time is not None and self.values is not None  # a sampled signal
        if self.time.size == 1:
            return np.repeat(self.values[:1], times.size, axis=0)
        if self.hold:  # sample k on (t_(k-1), t_k]: at its own time, a row reads back as written
            return self.values[np.minimum(np.searchsorted(self.time, times, side="left"), self.time.size - 1)]
        i = np.clip(np.searchsorted(self.time, times, side="right") - 1, 0, self.time.size - 2)
        out = self.values[i] + (times - self.time[i])[:, None] * self._slope[i]
        out[times <= self.time[0]] = self.values[0]
        out[times >= self.time[-1]] = self.values[-1]
        return out

    def __call__(self, t: float, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> np.ndarray:
        if self.func is not None:
            value = self.func(t, q, qd) if self._stateful else self.func(t)
            return np.asarray(value, dtype=float).reshape(-1)
        assert self.values is not None  # a sampled signal
        if self._frozen is not None:
            return self._frozen
        times = self._tlist
        n = len(times)
        if n == 1 or t <= times[0]:
            return self.values[0]
        if t >= times[-1]:
            return self.values[-1]
        if self.hold:
            return self._held(t)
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


def as_signal(level: str, inputs: Any) -> Signal:
    """The level's input as a Signal of width 20 (torque, active) or 28 (activations (2, 14) raveled)."""
    width = input_width(level)
    if isinstance(inputs, Signal):
        signal = inputs
    elif callable(inputs):
        signal = Signal(func=inputs, width=width)
    else:
        try:
            time, values = inputs
        except (TypeError, ValueError):
            raise InputError("inputs must be (time, values), a Signal or a callable") from None
        time = np.asarray(time, dtype=float)
        values = np.asarray(values, dtype=float)
        if level in ("activation", "excitation"):
            if values.shape != (2, time.size, N_JOINTS):
                raise InputError(f"{level} inputs must have shape (2, {time.size}, {N_JOINTS}) (the MTG layout), got {values.shape}")
            values = values.transpose(1, 0, 2).reshape(time.size, N_MTG)
        elif values.shape == (time.size, N_JOINTS):
            values = np.hstack([np.zeros((time.size, 6)), values])
        elif values.shape != (time.size, _NQ):
            raise InputError(f"{level} inputs must have shape ({time.size}, {_NQ}) or ({time.size}, {N_JOINTS}), got {values.shape}")
        signal = Signal(time, values)
    if signal.func is None:
        if signal.width != width:
            raise InputError(f"{level} inputs have {signal.width} columns, expected {width}")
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

