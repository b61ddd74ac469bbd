"""Activation dynamics (Eq. 9) and its exact inverse (decision 11) on numpy arrays.

The equations themselves are :func:`lbmsk.muscle.equations.activation_rate` and
:func:`lbmsk.muscle.equations.excitation_from_activation`; these wrappers take anything array-like
(activations and excitations in [0, 1], shapes broadcasting, t_act and t_deact in s).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lbmsk.errors import ArgumentError
from lbmsk.muscle import equations as E


def _time_constants(t_act: Any, t_deact: Any) -> tuple[np.ndarray, np.ndarray]:
    """t_act, t_deact (s) as arrays, each finite and > 0 (Eq. 9 divides by them)."""
    out = []
    for name, value in (("t_act", t_act), ("t_deact", t_deact)):
        array = np.asarray(value, dtype=float)
        if not np.all(array > 0.0) or not np.all(np.isfinite(array)):
            raise ArgumentError(name, f"must be a time constant in s, finite and > 0, got {value!r}")
        out.append(array)
    return out[0], out[1]


def activation_rate(u: Any, a: Any, t_act: Any, t_deact: Any) -> np.ndarray:
    """da/dt of Eq. 9 in 1/s: (u - a) / (t_act (0.5 + 1.5 a)) if u >= a, else
    (u - a)(0.5 + 1.5 a) / t_deact. Arrays broadcast; t_act, t_deact in s."""
    return E.activation_rate(np.asarray(u, dtype=float), np.asarray(a, dtype=float), *_time_constants(t_act, t_deact))


def excitation_from_activation(a: Any, a_dot: Any, t_act: Any, t_deact: Any) -> np.ndarray:
    """The excitation u that gives da/dt = ``a_dot`` at activation ``a`` under Eq. 9 (exact inverse,
    decision 11): u = a + ȧ t_act (0.5 + 1.5 a) where ȧ >= 0, else a + ȧ t_deact / (0.5 + 1.5 a).
    Not clipped: u outside [0, 1] means the activation history is infeasible, and is reported."""
    return E.excitation_from_activation(np.asarray(a, dtype=float), np.asarray(a_dot, dtype=float),
                                        *_time_constants(t_act, t_deact))
