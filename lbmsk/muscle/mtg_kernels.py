"""MTG torques and activation rates for one frame of forward simulation, compiled or numpy.

:class:`MTGEvaluator` evaluates Eq. 12 (with Eqs. 5, 7, 8) and Eq. 9 for the 14 joints of one
state, by the numba kernels of :mod:`lbmsk.muscle.compiled` (``kernel="numba"``, the default
``"auto"`` when numba is installed) or on numpy arrays (``"numpy"``, as
:func:`lbmsk.muscle.torques.mtg_terms` does). Both run the same equations (:mod:`lbmsk.muscle.equations`).

The compiled kernels of the simulation loop proper are here too: linear interpolation of sampled
inputs (:func:`_k_lerp`), everything of x' = f(t, x) but the accelerations in one call
(:func:`_k_free_state_terms`) and RK4's stage sums (:func:`_k_axpy`, :func:`_k_rk4_update`).
"""

from __future__ import annotations

import functools
import types

import numpy as np

from lbmsk.conventions import KERNELS
from lbmsk.errors import InputError
from lbmsk.muscle import equations as E
from lbmsk.muscle.activation import activation_rate
from lbmsk.muscle.compiled import kernels as mtg_kernels
from lbmsk.muscle.compiled import numba_available
from lbmsk.muscle.parameters import N_JOINTS, MTGParameters

N_MTG = 2 * N_JOINTS  # 28

__all__ = ["MTGEvaluator", "numba_available", "simulation_kernels"]

# The MTG kernels of lbmsk.muscle.compiled, set by simulation_kernels() before compiling.
_k_mtg_torque = _k_activation_rate = None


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
    # then the per-MTG (8, 2, 14) and per-joint (5, 14) coefficients raveled (rows named in equations.py).
    if times.size:
        _k_lerp_table(times, table, t, inputs)
    n = tau.size
    m = n - 6
    t_act, t_deact, passive, excitation = coef[0], coef[1], coef[2] != 0.0, coef[3] != 0.0
    n_cm = 2 * E.N_PER_MTG * m  # the layout of lbmsk.muscle.equations (TAU0, ..., PASSIVE_DAMPING)
    cm = coef[4: 4 + n_cm].reshape((E.N_PER_MTG, 2, m))
    cj = coef[4 + n_cm: 4 + n_cm + E.N_PER_JOINT * m].reshape((E.N_PER_JOINT, m))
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


@functools.cache
def simulation_kernels() -> types.SimpleNamespace:
    """The kernels of this module and :mod:`lbmsk.muscle.compiled`'s MTG kernels, compiled (or
    loaded from numba's on-disk cache): mtg_torque, activation_rate, excitation_terms, lerp,
    lerp_table, free_state_terms, axpy, rk4_update."""
    import numba

    # deferred for start-up: lbmsk.muscle.kernel_cache 1 ms
    from lbmsk.muscle.kernel_cache import njit

    mtg = mtg_kernels()
    module = globals()
    module["_k_mtg_torque"], module["_k_activation_rate"] = mtg.mtg_torque, mtg.activation_rate
    # Callees first, so that each caller finds the compiled version under its global name.
    for name in ("_k_lerp", "_k_lerp_table", "_k_axpy", "_k_rk4_update", "_k_free_state_terms"):
        if not isinstance(module[name], numba.core.registry.CPUDispatcher):
            module[name] = njit(module[name], nogil=True)
    return types.SimpleNamespace(
        mtg_torque=mtg.mtg_torque, activation_rate=mtg.activation_rate, excitation_terms=mtg.excitation_terms,
        **{name.removeprefix("_k_"): module[name]
           for name in ("_k_lerp", "_k_lerp_table", "_k_free_state_terms", "_k_axpy", "_k_rk4_update")})


class MTGEvaluator:
    """Joint torques a+ C+ + a- C- (+ τp) and Eq. 9 rates for one frame, by kernel or numpy."""

    def __init__(self, params: MTGParameters, kernel: str):
        if kernel not in KERNELS:
            raise InputError(f"unknown kernel '{kernel}' (expected one of {', '.join(KERNELS)})")
        if kernel == "numba" and not numba_available():
            raise InputError("kernel 'numba' asked for but numba is not installed (pip install numba)")
        self.params = params
        self.kernel = "numba" if kernel == "numba" or (kernel == "auto" and numba_available()) else "numpy"
        self.t_act, self.t_deact = float(params.t_act), float(params.t_deact)
        self._zero_act = np.zeros(N_MTG)
        self._cm, self._cj = params.coefficients
        if self.kernel == "numba":
            k = simulation_kernels()
            self._mtg, self._rate, self._fused = k.mtg_torque, k.activation_rate, k.excitation_terms

    def torque(self, theta: np.ndarray, omega: np.ndarray, act: np.ndarray | None, passive: bool, out: np.ndarray) -> None:
        """Writes the 14 joint torques (N·m) into ``out``; ``act`` (28,) or None for passive only."""
        act = self._zero_act if act is None else act
        if self.kernel == "numba":
            self._mtg(theta, omega, act, self._cm, self._cj, passive, out)
            return
        # Eq. 12 as lbmsk.muscle.torques.mtg_terms(kernel="numpy") for one frame, without its checks and buffers.
        out[:] = E.mtg_joint_torque(theta, omega, None, None, self._cm, self._cj, Ellipsis, passive,
                                    stacked=act.reshape(2, N_JOINTS))[3]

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
