"""The numba backend of :mod:`lbmsk.muscle.equations`: the same equations compiled, and the loops
over joints (one frame) and frames that call them.

numba is optional (``pip install 'lbmsk[fast]'``); nothing here imports it until a kernel is
asked for. :func:`equations` binds the equations to scalar primitives (a NaN passes through
``maximum`` as through ``np.maximum``) and compiles each rebound function with numba;
:func:`kernels` compiles the loops below, which call the compiled equations through this
module's globals (``_eq_*``, rebound before compiling). Calls through module globals keep the
kernels cacheable on disk (a kernel calling another through a closure variable is recompiled in
every process).

Every loop evaluates Eq. 12 by the one composition, :func:`lbmsk.muscle.equations.mtg_joint_torque`
(compiled; numba inlines it into the loops, so returning all its terms costs nothing).

The packed constants (:attr:`lbmsk.muscle.parameters.MTGParameters.coefficients`): ``cm``
(8, 2, m) per MTG -- τ0, p1, p2, p3, x_scale, Γ, z_scale, R -- and ``cj`` (5, m) per joint --
low_gain, low_offset, high_gain, high_offset, c, their rows named in
:mod:`lbmsk.muscle.equations` (``TAU0``, ``ANGLE_P1``, ...). Activations ``act`` (2 m,) = a.reshape(2 m).

Every function here is cached on disk by :mod:`lbmsk.muscle.kernel_cache`, keyed on the sources of
the equations and of the kernels and on the parameters' layout (numba's own cache is keyed on
each function's file only, so an edited equations.py ran its old kernels); without a writable
cache folder they are compiled in memory.
"""

from __future__ import annotations

import functools
import math
import types


@functools.cache
def numba_available() -> bool:
    """True when numba can be imported (the compiled kernels are then used by default)."""
    try:
        import numba  # noqa: F401  (importing, not finding: a numba built for another NumPy fails here)
    except ImportError:
        return False
    return True


# -- scalar primitives ------------------------------------------------------------------------


def _maximum(x, y):  # pragma: no cover - compiled
    return y if x < y else x  # as np.maximum(x, 0.0) for a NaN x: the NaN passes through


def _where(condition, x, y):  # pragma: no cover - compiled
    return x if condition else y


# The compiled equations, set by kernels() before the loops are compiled.
_eq_mtg_joint_torque = _eq_activation_rate = None


# -- loops ------------------------------------------------------------------------------------


def _k_mtg_torque(theta, omega, act, cm, cj, passive, out):  # pragma: no cover - compiled
    # Eq. 12 joint torques of one frame (θ, ω (m,)) into out (m,); τp (Eq. 5) when ``passive``.
    # C = (a τω) τθ τ0 (activation_first), as lbmsk 0.1's kernel rounded.
    m = theta.size
    for j in range(m):
        out[j] = _eq_mtg_joint_torque(theta[j], omega[j], act[j], act[m + j], cm, cj, j, passive, True)[3]


def _k_activation_rate(u, a, t_act, t_deact, out):  # pragma: no cover - compiled
    for i in range(a.size):  # Eq. 9
        out[i] = _eq_activation_rate(u[i], a[i], t_act, t_deact)


def _k_excitation_terms(theta, omega, a, u, cm, cj, t_act, t_deact, passive, tau, rate):  # pragma: no cover
    # One call per evaluation of the excitation level: joint torques and Eq. 9 rates.
    _k_mtg_torque(theta, omega, a, cm, cj, passive, tau)
    _k_activation_rate(u, a, t_act, t_deact, rate)


def _k_terms_frames(theta, omega, act, cm, cj, tau_theta, tau_omega, cap, mtg, passive, joint):  # pragma: no cover
    # mtg_terms over frames: θ, ω (n, m); act (2, n, m) or (0, 0, 0) for none; per-MTG outputs
    # (2, n, m), joint outputs (n, m). Eq. 12 as _k_mtg_torque evaluates it, all terms kept.
    n, m = theta.shape
    with_act = act.shape[0] == 2
    for k in range(n):
        for j in range(m):
            a_pos = act[0, k, j] if with_act else 0.0
            a_neg = act[1, k, j] if with_act else 0.0
            pos, neg, p, tau = _eq_mtg_joint_torque(theta[k, j], omega[k, j], a_pos, a_neg, cm, cj, j, True, False)
            tau_theta[0, k, j], tau_omega[0, k, j], cap[0, k, j] = pos[0], pos[1], pos[2]
            tau_theta[1, k, j], tau_omega[1, k, j], cap[1, k, j] = neg[0], neg[1], neg[2]
            passive[k, j] = p
            if with_act:
                mtg[0, k, j] = pos[3]
                mtg[1, k, j] = neg[3]
                joint[k, j] = tau


_KERNEL_NAMES = ("_k_mtg_torque", "_k_activation_rate", "_k_excitation_terms", "_k_terms_frames")


@functools.cache
def equations() -> types.SimpleNamespace:
    """:mod:`lbmsk.muscle.equations` compiled with numba (scalar arguments)."""
    # deferred for start-up: lbmsk.muscle.equations 88 ms, lbmsk.muscle.kernel_cache 1 ms
    from lbmsk.muscle import equations as E
    from lbmsk.muscle.kernel_cache import njit

    def jit(f):
        return njit(f, nogil=True, error_model="numpy")

    def wrap(f):
        # Eq. 12's composition takes the packed arrays: inlined (Numba IR) into each loop, so that no
        # call passes arrays (their reference counts) or returns its tuple of terms per joint.
        return njit(f, nogil=True, error_model="numpy", inline="always") if f.__name__ in _INLINED else jit(f)

    return E.bind({"maximum": jit(_maximum), "exp": math.exp, "where": jit(_where)}, wrap=wrap)


_INLINED = ("mtg_part", "mtg_joint_torque")


@functools.cache
def kernels() -> types.SimpleNamespace:
    """The loops of this module, compiled (or loaded from numba's on-disk cache)."""
    import numba

    # deferred for start-up: lbmsk.muscle.kernel_cache 1 ms
    from lbmsk.muscle.kernel_cache import njit

    eq = equations()
    module = globals()
    for name in ("mtg_joint_torque", "activation_rate"):
        module[f"_eq_{name}"] = getattr(eq, name)
    # Callees first, so that each caller finds the compiled version under its global name.
    for name in _KERNEL_NAMES:
        if not isinstance(module[name], numba.core.registry.CPUDispatcher):
            module[name] = njit(module[name], nogil=True, error_model="numpy")
    return types.SimpleNamespace(**{name.removeprefix("_k_"): module[name] for name in _KERNEL_NAMES})
