"""The closed-loop plant of the paper's Fig. 7: lbmsk's forward simulation at the excitation level
(Eqs. 9-14, :class:`lbmsk.dynamics.forward.ForwardDynamics`), advanced one control period at a
time under excitations held constant over the period (a zero-order hold).

What makes the plant differ from the controller's internal model (options of :class:`Plant`):

* ``strength``: every MTG's peak torque τ0 (Eq. 6) times this factor (0.8: a subject 20 % weaker
  than the controller believes); the passive torques (Eq. 5) and activation dynamics are unchanged;
* ``push``: a :class:`Push`, a force (and moment) on one segment over a time interval, applied at
  the segment's centre of mass and following it (J(q)ᵀ f as generalized forces, so that it is
  right while the limb moves; a prescribed load about a fixed ground point would not be);
* ``noise``: the measured q and q̇ carry Gaussian noise (seeded, reproducible).

The pelvis is held (``locked=PELVIS``): there is no contact model, so a free pelvis would fall.
State and units as in :mod:`lbmsk.dynamics.forward`: q, qd (20,) m, rad, m/s, rad/s in
coordinate order; activations (2, 14), row 0 the "+" MTGs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from lbmsk.errors import ArgumentError, InputError
from lbmsk.model.coordinates import N_COORDINATES, PELVIS_NAMES
from lbmsk.model.multibody import Model
from lbmsk.muscle.parameters import MTGParameters

_NQ = N_COORDINATES


@dataclasses.dataclass(frozen=True)
class Push:
    """A wrench on ``body`` (a model link, e.g. ``"leg_r"``, the shank) from ``t_start`` to ``t_end`` (s):
    ``force`` (N) through the body's centre of mass and ``moment`` (N·m), both in ground axes."""

    body: str
    force: tuple[float, float, float]
    t_start: float
    t_end: float
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        values = [*self.force, *self.moment, self.t_start, self.t_end]
        if len(self.force) != 3 or len(self.moment) != 3 or not all(math.isfinite(float(v)) for v in values):
            raise ArgumentError("push", "force and moment need 3 finite values each, and finite times")
        if not self.t_end > self.t_start:
            raise ArgumentError("push", f"ends at {self.t_end:g} s, not after its start {self.t_start:g} s")


@dataclasses.dataclass(frozen=True)
class Measurement:
    """What the controller sees at ``time`` (s): q, qd (20,), with the sensor noise added."""

    time: float
    q: np.ndarray
    qd: np.ndarray


def scaled_strength(params: MTGParameters, factor: float) -> MTGParameters:
    """The MTG parameters with every τ0 (N·m, Eq. 6) times ``factor`` (> 0)."""
    if not (math.isfinite(factor) and factor > 0.0):
        raise ArgumentError("strength", f"must be a positive number, got {factor}")
    if factor == 1.0:
        return params
    return dataclasses.replace(params, tau0=np.asarray(params.tau0) * factor)


class _PushTorque:
    """``extra_torque(t, q, qd)`` of ForwardDynamics: J_com(q)ᵀ [f; m] while the push lasts."""

    def __init__(self, model: Model, push: Push):
        import pinocchio as pin

        if push.body not in model.body_joint:
            raise InputError(f"push on unknown body '{push.body}' (model bodies: {', '.join(model.body_joint)})")
        self._pin = pin
        self._pm = model.pin_model
        self._pd = self._pm.createData()
        self._joint = model.body_joint[push.body]
        self._com_local = np.array(self._pm.inertias[self._joint].lever)  # m, in the joint frame
        self.push = push
        self._force = np.asarray(push.force, float)
        self._moment = np.asarray(push.moment, float)
        self._zero = np.zeros(_NQ)

    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        if not (self.push.t_start <= t < self.push.t_end):
            return self._zero
        pin, pm, pd = self._pin, self._pm, self._pd
        pin.forwardKinematics(pm, pd, q)
        ground_T_joint = pd.oMi[self._joint]
        ground_R_joint = ground_T_joint.rotation
        # The wrench about the joint origin in the joint frame (a force at the centre of mass).
        f_local = ground_R_joint.T @ self._force
        n_local = np.cross(self._com_local, f_local) + ground_R_joint.T @ self._moment
        pin.computeJointJacobians(pm, pd, q)
        jacobian = pin.getJointJacobian(pm, pd, self._joint, pin.LOCAL)  # (6, 20): body twist (linear, angular)
        return jacobian.T @ np.concatenate([f_local, n_local])


class Plant:
    """The excitation-driven model, pelvis held, stepped with :meth:`step`.

    ``params`` the plant's own MTG parameters before ``strength`` scaling; ``dt`` the RK4 step (s)
    inside a period; ``noise_sd`` (rad, rad/s) the standard deviations of the measured joint
    angles and velocities; ``seed`` the noise generator's seed."""

    def __init__(self, model: Model, params: MTGParameters, q0: np.ndarray, qd0: np.ndarray | None = None,
                 a0: np.ndarray | None = None, *, t0: float = 0.0, strength: float = 1.0, push: Push | None = None,
                 noise_sd: tuple[float, float] = (0.0, 0.0), seed: int = 0, dt: float = 1e-3,
                 locked: Sequence[str] = PELVIS_NAMES):
        # deferred for start-up: lbmsk.dynamics.forward 33 ms
        from lbmsk.dynamics.forward import ForwardDynamics

        if not (dt > 0.0 and math.isfinite(dt)):
            raise ArgumentError("dt", f"must be a positive number of seconds, got {dt}")
        if len(noise_sd) != 2 or any(not (math.isfinite(s) and s >= 0.0) for s in noise_sd):
            raise ArgumentError("noise_sd", f"needs two standard deviations >= 0 (rad, rad/s), got {noise_sd}")
        self.model = model
        self.params = scaled_strength(params, float(strength))
        self.strength = float(strength)
        self.push = push
        self.dt = float(dt)
        self.noise_sd = (float(noise_sd[0]), float(noise_sd[1]))
        self._rng = np.random.default_rng(seed)
        self._u = np.zeros((2, 14))
        self._extra = _PushTorque(model, push) if push is not None else None
        self.system = ForwardDynamics(model, "excitation", lambda t: self._u, self.params, locked=locked,
                                      extra_torque=self._extra)
        q0 = np.asarray(q0, float)
        qd0 = np.zeros(_NQ) if qd0 is None else np.asarray(qd0, float)
        if q0.shape != (_NQ,) or qd0.shape != (_NQ,) or not (np.isfinite(q0).all() and np.isfinite(qd0).all()):
            raise ArgumentError("q0", f"q0 and qd0 must be finite ({_NQ},) arrays")
        qd0 = qd0.copy()
        qd0[[model.q_index[name] for name in self.system.locked]] = 0.0
        self._hold = q0.copy()
        self.system.hold(q0)
        self.time = float(t0)
        self.x = self.system.pack(q0, qd0, a0)

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The true (q (20,), qd (20,), a (2, 14)) now."""
        q, qd, a = self.system.unpack(self.x, self._hold)
        assert a is not None  # the plant runs at the excitation level: activations are states
        return q, qd, a.reshape(2, 14)

    def measure(self) -> Measurement:
        """The state as sensed: q and qd plus noise on the free joint coordinates."""
        q, qd, _ = self.state
        free = self.system.free
        sd_q, sd_v = self.noise_sd
        if sd_q > 0.0:
            q[free] += self._rng.normal(0.0, sd_q, free.size)
        if sd_v > 0.0:
            qd[free] += self._rng.normal(0.0, sd_v, free.size)
        return Measurement(self.time, q, qd)

    def step(self, excitation: np.ndarray, duration: float) -> None:
        """Advance by ``duration`` (s) under the excitations (2, 14) in [0, 1], held constant."""
        # deferred for start-up: lbmsk.dynamics.integrators 10 ms
        from lbmsk.dynamics.integrators import integrate_rk4

        u = np.asarray(excitation, float).reshape(2, 14)
        if not np.isfinite(u).all():
            raise ArgumentError("excitation", "must be finite")
        self._u[:] = np.clip(u, 0.0, 1.0)
        t_end = self.time + float(duration)
        _, states = integrate_rk4(self.system, self.time, t_end, self.x, min(self.dt, duration))
        self.x = states[-1].copy()
        self.time = t_end
