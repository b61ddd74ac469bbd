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


def held_excitations(activations: Any, dt: Any, t_act: Any, t_deact: Any) -> np.ndarray:
    """The excitations that, each held over the step before its row, carry ``activations``
    (2, n, m) from row to row under Eq. 9 with the implicit midpoint rule: u_k from Eq. 9's exact
    inverse at ā_k = (a_k + a_(k-1)) / 2 with ȧ_k = (a_k - a_(k-1)) / h_k, ``dt`` (n - 1,) the steps
    h_k in s; the first row takes the second's. The dynamic static optimisation's transcription, and
    the reading :data:`lbmsk.conventions.EXCITATION_ROWS_HELD` of the files written with them.
    Not clipped. (2, n, m) -> (2, n, m)."""
    a = np.asarray(activations, dtype=float)
    rate = np.diff(a, axis=1) / np.asarray(dt, dtype=float)[None, :, None]
    u = excitation_from_activation(0.5 * (a[:, 1:] + a[:, :-1]), rate, t_act, t_deact)
    return np.concatenate([u[:, :1], u], axis=1)


# -- the time constants as a choice (issue 25) -----------------------------------------------------

PAPER_TIME_CONSTANTS = "paper"  # the paper's Eq. 9 values: t_act = 40 + 0.25 age ms [86], t_deact = 4 t_act
# Values of the literature, (t_act, t_deact) in s, as OpenSim's source sets them (each verified there):
# Thelen2003Muscle's defaults (Thelen 2003, J Biomech Eng 125:70-77), and FirstOrderMuscleActivationDynamics'
# defaults, which are also the values of the 92 Thelen muscles of OpenSim's Gait2392/Gait2354 models.
LITERATURE_TIME_CONSTANTS_S = {"thelen2003": (0.015, 0.050), "opensim": (0.010, 0.040)}
_MAX_TIME_CONSTANT_MS = 1000.0  # above 1 s it is not a muscle's activation (or the number is not in ms)
# Below 1 ms it is not a muscle's either: the literature's shortest is 5 ms; "0.015,0.05" is seconds given for ms.
_MIN_TIME_CONSTANT_MS = 1.0


def time_constant_overrides(spec: str, where: str = "activation_time_constants") -> dict[str, float]:
    """The MTG overrides (:mod:`lbmsk.muscle.overrides` keys ``t_act``, ``t_deact``, s) of a choice of
    Eq. 9's time constants: ``"paper"`` (none: the paper's, t_act = 40 + 0.25 age ms, t_deact =
    4 t_act), a name of :data:`LITERATURE_TIME_CONSTANTS_S` (``"thelen2003"`` 15, 50 ms; ``"opensim"``
    10, 40 ms), or ``"T_ACT,T_DEACT"`` in ms (e.g. ``"15,50"``). Anything else raises an
    :class:`ArgumentError` naming ``where``."""
    text = str(spec).strip().lower()
    if text == PAPER_TIME_CONSTANTS:
        return {}
    if text in LITERATURE_TIME_CONSTANTS_S:
        t_act, t_deact = LITERATURE_TIME_CONSTANTS_S[text]
        return {"t_act": t_act, "t_deact": t_deact}
    parts = [p.strip() for p in text.split(",")]
    names = ", ".join([PAPER_TIME_CONSTANTS, *LITERATURE_TIME_CONSTANTS_S])
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 2:
        raise ArgumentError(where, f"'{spec}': expected T_ACT,T_DEACT in ms (e.g. 15,50) or one of {names}")
    for name, value in zip(("T_ACT", "T_DEACT"), values):
        if not (np.isfinite(value) and _MIN_TIME_CONSTANT_MS <= value <= _MAX_TIME_CONSTANT_MS):
            raise ArgumentError(where, f"'{spec}': {name} {value:g} ms must be from {_MIN_TIME_CONSTANT_MS:g} to "
                                f"{_MAX_TIME_CONSTANT_MS:g} ms (the values are in ms: 15,50, not 0.015,0.05)")
    if values[1] < values[0]:
        # every model cited (the paper's t_deact = 4 t_act, Thelen 2003, OpenSim) deactivates more slowly
        raise ArgumentError(where, f"'{spec}': T_DEACT {values[1]:g} ms is shorter than T_ACT {values[0]:g} ms: "
                            "swapped? (muscles deactivate more slowly than they activate: give T_ACT,T_DEACT)")
    return {"t_act": values[0] / 1e3, "t_deact": values[1] / 1e3}


def describe_time_constants(t_act: float, t_deact: float, source: str) -> str:
    """One line for output headers: ``t_act 15 ms, t_deact 50 ms (source)``."""
    return f"t_act {t_act * 1e3:.4g} ms, t_deact {t_deact * 1e3:.4g} ms ({source})"


def time_constants_note(params: Any, choice: str | None = None, mtg_params: Any = None) -> str:
    """Eq. 9's time constants of ``params`` (:class:`lbmsk.muscle.parameters.MTGParameters`) and
    where they came from, for output headers and summaries: the ``--activation-time-constants``
    ``choice``, the ``--mtg-params`` file ``mtg_params`` (when it set them), or the paper's."""
    if choice is not None and choice.strip().lower() != PAPER_TIME_CONSTANTS:
        source = f"--activation-time-constants {choice.strip()}"
    elif params.provenance.get("t_act") == "user" or params.provenance.get("t_deact") == "user":
        source = f"--mtg-params {mtg_params}"
    else:
        source = "the paper's Eq. 9, t_act 40 + 0.25 age ms and t_deact 4 t_act"
    return describe_time_constants(params.t_act, params.t_deact, source)
