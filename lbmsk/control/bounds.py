"""Eq. 16's bounds: range of motion, velocity limits, 0 <= a <= 1 and Eq. 9's activation rates.

The paper states the constraints (θmin <= θ <= θmax, ωmin <= ω <= ωmax, 0 <= a <= 1,
ȧmin <= ȧ <= ȧmax) without numbers. lbmsk takes:

* θ of the 14 joints: Table 4's range of motion for the subject's sex, the MTG parameters'
  ``theta_min``/``theta_max`` (:class:`lbmsk.muscle.parameters.MTGParameters`, so ``--mtg-params``
  overrides apply here too);
* ω of the 14 joints: ±|ωmax| of Table 4 (the larger of the two directions,
  :attr:`lbmsk.model.skeleton.Joint.velocity`): beyond it Eq. 8 gives the MTG no torque anyway;
* the pelvis (no range in Table 4): the reference's own range widened by ``PELVIS_MARGIN_M`` /
  ``PELVIS_MARGIN_RAD``, and speeds up to ``PELVIS_SPEED_M_S`` / ``PELVIS_SPEED_RAD_S``;
* 0 <= a <= 1;
* ȧ: Eq. 9 is monotonic in the excitation, so u in [0, 1] is exactly
  f(0, a) <= ȧ <= f(1, a) -- the fastest fall and the fastest rise at the current activation
  (:func:`activation_rate_limits`, Eq. 9's two branches from :mod:`lbmsk.muscle.equations`, the
  same reading as :mod:`lbmsk.optimisation.dynamic`). As box bounds on ȧ alone that is
  -2/t_deact <= ȧ <= 2/t_act (the extremes at a = 1 and a = 0); the transcription imposes the
  exact, activation-dependent pair as path constraints as well.

Arrays: (20,) in :data:`lbmsk.model.coordinates.COORDINATE_NAMES` order (m, rad; m/s, rad/s);
activations (28,) as ``a.reshape(2, 14)`` ("+" MTGs first, as forward simulation orders them).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from lbmsk.model.coordinates import N_COORDINATES, N_JOINT_COORDINATES

PELVIS_MARGIN_M = 0.10  # pelvis translations may leave the reference's range by this much
PELVIS_MARGIN_RAD = math.radians(20.0)
PELVIS_SPEED_M_S = 5.0
PELVIS_SPEED_RAD_S = 10.0
N_MTG = 2 * N_JOINT_COORDINATES  # 28


@dataclasses.dataclass(frozen=True)
class Bounds:
    """Eq. 16 for one subject and reference: box bounds on q, q̇, a and ȧ (module doc), plus the
    time constants of Eq. 9 (s) for the activation-dependent rate limits."""

    q_lower: np.ndarray  # (20,) m, rad
    q_upper: np.ndarray
    qd_lower: np.ndarray  # (20,) m/s, rad/s
    qd_upper: np.ndarray
    rate_lower: float  # 1/s, -2 / t_deact
    rate_upper: float  # 1/s, 2 / t_act
    t_act: float
    t_deact: float

    def clip_q(self, q: np.ndarray) -> np.ndarray:
        return np.clip(q, self.q_lower, self.q_upper)

    def clip_qd(self, qd: np.ndarray) -> np.ndarray:
        return np.clip(qd, self.qd_lower, self.qd_upper)

    def outside_range(self, q: np.ndarray, names: tuple[str, ...]) -> dict[str, float]:
        """Coordinates whose values ``q`` (n, 20) leave [q_lower, q_upper], with the largest
        excursion (m or rad): what a tracking result cannot follow."""
        beyond = np.maximum(q - self.q_upper, self.q_lower - q).max(axis=0)
        return {names[i]: float(beyond[i]) for i in np.flatnonzero(beyond > 0.0)}


def bounds(model: Any, params: Any, reference_q: np.ndarray | None = None) -> Bounds:
    """Eq. 16's bounds for ``model`` (:class:`lbmsk.model.multibody.Model`) with MTG ``params``;
    ``reference_q`` (n, 20) sets the pelvis's range (without it the pelvis is bounded only by the
    skeleton's URDF limits)."""
    joints = model.skeleton.joints
    lower = np.array([j.lower for j in joints], dtype=float)
    upper = np.array([j.upper for j in joints], dtype=float)
    speed = np.array([j.velocity for j in joints], dtype=float)
    lower[6:], upper[6:] = np.asarray(params.theta_min, float), np.asarray(params.theta_max, float)
    speed[:3], speed[3:6] = PELVIS_SPEED_M_S, PELVIS_SPEED_RAD_S
    if reference_q is not None:
        ref = np.asarray(reference_q, dtype=float).reshape(-1, N_COORDINATES)
        margin = np.array([PELVIS_MARGIN_M] * 3 + [PELVIS_MARGIN_RAD] * 3)
        lower[:6] = ref[:, :6].min(axis=0) - margin
        upper[:6] = ref[:, :6].max(axis=0) + margin
    t_act, t_deact = float(params.t_act), float(params.t_deact)
    fall, _ = activation_rate_limits(1.0, t_act, t_deact)
    _, rise = activation_rate_limits(0.0, t_act, t_deact)
    return Bounds(lower, upper, -speed, speed, float(fall), float(rise), t_act, t_deact)


def activation_rate_limits(a: Any, t_act: float, t_deact: float) -> tuple[Any, Any]:
    """(f(0, a), f(1, a)) of Eq. 9 in 1/s: the fastest fall (excitation 0) and the fastest rise
    (excitation 1) at activation ``a`` (numbers, numpy arrays or CasADi symbols): u in [0, 1]
    if and only if f(0, a) <= ȧ <= f(1, a). Written once: :func:`lbmsk.muscle.equations.activation_rate_limits`."""
    # deferred for start-up: lbmsk.muscle.equations 4 ms
    from lbmsk.muscle import equations as E

    return E.activation_rate_limits(a, t_act, t_deact)
