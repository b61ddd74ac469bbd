"""Activation dynamics (Eq. 9) and its exact inverse (decision 11) on numpy arrays.

The equations themselves are :func:`lbmsk.muscle.equations.activation_rate` and
:func:`lbmsk.muscle.equations.excitation_from_activation`; these wrappers take anything array-like
(activations and excitations in [0, 1], shapes broadcasting, t_act and t_deact in s).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lbmsk.muscle import equations as E


def activation_rate(u: Any, a: Any, t_act: Any, t_deact: Any) -> np.ndarray:
    """da/dt of Eq. 9 in 1/s: (u - a) / (t_act (0.5 + 1.5 a)) if u >= a, else
    (u - a)(0.5 + 1.5 a) / t_deact. Arrays broadcast; t_act, t_deact in s."""
    return E.activation_rate(np.asarray(u, dtype=float), np.asarray(a, dtype=float), np.asarray(t_act), np.asarray(t_deact))


def excitation_from_activation(a: Any, a_dot: Any, t_act: Any, t_deact: Any) -> np.ndarray:
    """The excitation u that gives da/dt = ``a_dot`` at activation ``a`` under Eq. 9 (exact inverse,
    decision 11): u = a + ȧ t_act (0.5 + 1.5 a) where ȧ >= 0, else a + ȧ t_deact / (0.5 + 1.5 a).
    Not clipped: u outside [0, 1] means the activation history is infeasible, and is reported."""
    return E.excitation_from_activation(np.asarray(a, dtype=float), np.asarray(a_dot, dtype=float), np.asarray(t_act),
                                        np.asarray(t_deact))
