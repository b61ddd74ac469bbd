"""Mechanical energy of a motion: rigid-body kinetic and gravitational energy (Pinocchio) and the
elastic energy of Eq. 5's passive elements -- to check simulations (conservation, dissipation)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from lbmsk.model.multibody import Model
from lbmsk.muscle import equations as E
from lbmsk.muscle.parameters import MTGParameters

_JOINTS = slice(6, 20)


def passive_potential_energy(params: MTGParameters, theta: np.ndarray) -> np.ndarray:
    """J, the elastic energy of Eq. 5's passive elements summed over the 14 joints, θ (..., 14) rad
    (:func:`lbmsk.muscle.equations.passive_energy`)."""
    low_gain, low_offset, high_gain, high_offset, _ = params.coefficients.passive
    return E.passive_energy(np.asarray(theta, dtype=float), low_gain, low_offset, high_gain, high_offset).sum(axis=-1)


def energy(model: Model, q: np.ndarray, qd: np.ndarray, params: MTGParameters | None = None) -> dict[str, np.ndarray]:
    """Mechanical energy (J) per frame of q, qd (n, 20): ``kinetic`` 0.5 qd' M(q) qd and ``potential``
    -m g·com (gravity -Y, zero at the ground origin), both by Pinocchio (computeKineticEnergy,
    computePotentialEnergy), ``elastic`` the passive elements' energy (when ``params`` is given,
    else 0) and their ``total``."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qd = np.atleast_2d(np.asarray(qd, dtype=float))
    pm = model.pin_model
    pd = pm.createData()
    kinetic = np.array([pin.computeKineticEnergy(pm, pd, q[k], qd[k]) for k in range(q.shape[0])])
    potential = np.array([pin.computePotentialEnergy(pm, pd, q[k]) for k in range(q.shape[0])])
    elastic = passive_potential_energy(params, q[:, _JOINTS]) if params is not None else np.zeros(q.shape[0])
    return {"kinetic": kinetic, "potential": potential, "elastic": elastic, "total": kinetic + potential + elastic}
