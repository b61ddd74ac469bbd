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

**Ground contact** (the paper has none): ``contact=`` a :class:`lbmsk.dynamics.foot_contact.ContactModel`
(:func:`lbmsk.dynamics.foot_contact.model_contact`) adds smooth sphere-floor forces on the feet
(floor y = 0 in ground), so that the model can stand or fall on the floor; the result then holds
the per-foot contact wrenches (:attr:`SimulationResult.contact_wrenches`). Without it and without
prescribed external loads the body is in free flight and falls under gravity. Prescribed loads
(``loads=``, as in inverse dynamics: force and moment about the ground origin, in ground) add to
contact; or the pelvis is held (``locked=PELVIS_NAMES``) for limb movements.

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

Modules
-------
Inputs over time: :mod:`lbmsk.dynamics.signals`; prescribed loads: :mod:`lbmsk.dynamics.prescribed_loads`;
integrators (:class:`~lbmsk.dynamics.integrators.Integrator`): :mod:`lbmsk.dynamics.integrators`;
inputs and initial states from Storage tables: :mod:`lbmsk.dynamics.simulation_inputs`; the result
(:class:`SimulationResult`) is written by :mod:`lbmsk.outputs.simulation`; energies: :mod:`lbmsk.dynamics.energy`.

Speed
-----
The MTG torques and activation rates are evaluated by the equations of :mod:`lbmsk.muscle.equations`
compiled by numba when numba is installed (``kernel="auto"``), otherwise by the same equations on
numpy arrays (:mod:`lbmsk.muscle.mtg_kernels`). See ``benchmarks/bench_simulation.py``.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from lbmsk.conventions import MTG_SUFFIXES, SPEED_SUFFIX
from lbmsk.dynamics.integrators import Integrator, integrate_rk4, integrate_solve_ivp
from lbmsk.dynamics.prescribed_loads import as_loads
from lbmsk.dynamics.signals import N_JOINTS, N_MTG, as_signal, check_level, input_width
from lbmsk.errors import InputError, ResourceLimitError, SimulationError
from lbmsk.model.coordinates import (
    BY_NAME,
    COORDINATE_NAMES,
    JOINT_NAMES,
    N_COORDINATES,
    PELVIS_NAMES,
)
from lbmsk.model.multibody import Model
from lbmsk.muscle.labels import mtg_columns
from lbmsk.muscle.mtg_kernels import MTGEvaluator, numba_available, simulation_kernels
from lbmsk.muscle.parameters import MTGParameters, mtg_parameters

_NQ = N_COORDINATES  # 20
_JOINTS = slice(6, _NQ)
PELVIS = PELVIS_NAMES  # ``locked=PELVIS`` holds the pelvis (limb movements without a contact model)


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
    # with contact: (n, bodies, 6) per foot the contact force (N) and moment about the ground origin
    # (N·m), in ground, on ``contact_bodies``
    contact_wrenches: np.ndarray | None = None
    contact_bodies: tuple[str, ...] = ()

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
        if name.endswith(SPEED_SUFFIX) and name.removesuffix(SPEED_SUFFIX) in BY_NAME:
            return self.qd[:, BY_NAME[name.removesuffix(SPEED_SUFFIX)].index]
        for row, suffix in enumerate(MTG_SUFFIXES):
            if name.endswith(suffix) and name.removesuffix(suffix) in JOINT_NAMES and self.a is not None:
                return self.a[row, :, JOINT_NAMES.index(name.removesuffix(suffix))]
        raise KeyError(name)


class ForwardDynamics:
    """One level's state equation x' = f(t, x) for a subject's model (the system object).

    ``level`` one of :data:`lbmsk.conventions.MODEL_LEVELS`; ``inputs`` as in the module doc; ``params`` the MTG parameters
    (default ``mtg_parameters(model.subject)``; unused at the torque level); ``passive`` adds Eq. 5's
    passive torques (active, activation and excitation levels); ``loads`` a
    :class:`PrescribedLoads` (or ExternalLoads XML path / ExternalForce list); ``locked`` names
    coordinates held fixed at their initial values; ``extra_torque(t, q, qd) -> (20,)`` adds
    generalized forces (N, N·m) on top of the level's (a servo, a controller); ``contact`` a
    :class:`lbmsk.dynamics.foot_contact.ContactModel` (feet on the floor y = 0).

    The state holds only the free coordinates: x = [q_F, qd_F (+ a (28))] with F =
    :attr:`free` (all 20 when nothing is locked)."""

    def __init__(self, model: Model, level: str, inputs: Any, params: MTGParameters | None = None, *,
                 passive: bool = True, loads: Any = None, locked: Sequence[str] = (),
                 extra_torque: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None,
                 kernel: str = "auto", contact: Any = None):
        self.model = model
        self.contact = contact
        self.level = check_level(level)
        self.signal = as_signal(self.level, inputs)
        self.passive = bool(passive) and self.level != "torque"
        self.loads = as_loads(loads)
        self.extra_torque = extra_torque
        unknown = [name for name in locked if name not in BY_NAME]
        if unknown:
            raise InputError(f"cannot lock unknown coordinate(s) {', '.join(unknown)}")
        lock = {BY_NAME[name].index for name in locked}
        self.free = np.array([i for i in range(_NQ) if i not in lock], dtype=int)
        self.locked = tuple(COORDINATE_NAMES[i] for i in sorted(lock))
        if self.free.size == 0:
            raise InputError("every coordinate is locked: nothing to simulate")
        self.n_free = int(self.free.size)
        self.has_activation_state = self.level == "excitation"
        self.n_states = 2 * self.n_free + (N_MTG if self.has_activation_state else 0)
        self.evaluator = None
        if self.level != "torque":
            if params is None:
                params = mtg_parameters(model.subject)
            self.evaluator = MTGEvaluator(params, kernel)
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
        self._fext: Any = None  # a pin.StdVec_Force with loads
        if self.loads is not None:
            body_joint = model.body_joint
            unknown = [b for b in self.loads.bodies if b not in body_joint]
            if unknown:
                raise InputError(f"external loads on unknown bodies: {', '.join(unknown)} (model bodies: {', '.join(body_joint)})")
            self._fext = pin.StdVec_Force()
            for _ in range(pm.njoints):
                self._fext.append(pin.Force.Zero())
            self._load_joints = [(body_joint[b], self.loads.signals[b]) for b in self.loads.bodies]
        self._contact_joints: list[int] = []
        if contact is not None:
            body_joint = model.body_joint
            unknown = [b for b in contact.bodies if b not in body_joint]
            if unknown:
                raise InputError(f"contact spheres on unknown bodies: {', '.join(unknown)}")
            if self._fext is None:
                self._fext = pin.StdVec_Force()
                for _ in range(pm.njoints):
                    self._fext.append(pin.Force.Zero())
                self._load_joints = []
            self._contact_joints = [body_joint[b] for b in contact.bodies]
            self._membership = contact.membership()
        self._actuate = {"torque": self._actuate_torque, "active": self._actuate_active,
                         "activation": self._actuate_activation, "excitation": self._actuate_excitation}[self.level]
        self.nfev = 0
        fast = self._fast_rhs()
        if fast is not None:
            # shadows the generic method for this instance (a valid Python pattern mypy does not model)
            self.rhs_unchecked = fast  # type: ignore[method-assign, assignment]

    def _fast_rhs(self) -> Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None:
        """The common case -- nothing locked, no loads, compiled kernels -- as one closure: a kernel
        call and Pinocchio's ABA, with no attribute look-ups or slicing in Python (see benchmarks/)."""
        if not (self._all_free and self._fext is None):
            return None
        pm, pd, aba, signal, tau, extra = self._pm, self._pd, pin.aba, self.signal, self._tau, self.extra_torque
        n = _NQ
        compiled = numba_available() and self.kernel != "numpy"
        if compiled and signal.func is None:  # samples: interpolated inside the compiled kernels
            assert signal.time is not None and signal.values is not None
            times, values, slopes = signal.time, signal.values, np.ascontiguousarray(signal._slope)
        else:
            times, values, slopes = np.empty(0), np.empty((0, 0)), np.empty((0, 0))
        if self.level == "torque":
            if times.size:
                lerp = simulation_kernels().lerp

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
        ev = self.evaluator
        assert ev is not None  # every level but torque has one
        if ev.kernel != "numba" or self.level == "active":
            return None
        terms = simulation_kernels().free_state_terms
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

        def rhs_signal(t, x, out):
            self.nfev += 1
            q, v = x[:n], x[n: 2 * n]
            terms(x, t, times, table, signal(t, q, v), coef, tau, out)
            if extra is not None:
                np.add(tau, extra(t, q, v), out=tau)
            out[n: 2 * n] = aba(pm, pd, q, v, tau)
            return out

        return rhs_signal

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

    def _external_forces(self, t: float, q: np.ndarray, v: np.ndarray):
        pm, pd, fext = self._pm, self._pd, self._fext
        if self.contact is None:
            pin.forwardKinematics(pm, pd, q)
        else:
            pin.forwardKinematics(pm, pd, q, v)
        for jid, signal in self._load_joints:
            w = signal(t)
            # The wrench about the ground origin, in ground, expressed in the joint's frame.
            fext[jid] = pd.oMi[jid].actInv(pin.Force(w[:3], w[3:]))
        if self.contact is not None:
            loaded = {jid for jid, _ in self._load_joints}
            for k, w in enumerate(self._contact_wrenches(pd).T):
                jid = self._contact_joints[k]
                force = pd.oMi[jid].actInv(pin.Force(w[:3], w[3:]))
                fext[jid] = fext[jid] + force if jid in loaded else force
        return fext

    def _contact_wrenches(self, pd) -> np.ndarray:
        """(6, bodies) contact wrenches from the kinematics already in ``pd`` (positions and velocities)."""
        b = len(self._contact_joints)
        rot, org, v0, om = np.empty((1, b, 3, 3)), np.empty((1, b, 3)), np.empty((1, b, 3)), np.empty((1, b, 3))
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for k, jid in enumerate(self._contact_joints):
            placement = pd.oMi[jid]
            rot[0, k], org[0, k] = placement.rotation, placement.translation
            velocity = pin.getVelocity(self._pm, pd, jid, world)
            om[0, k] = velocity.angular
            w, o = velocity.angular, placement.translation
            v0[0, k] = velocity.linear - (w[1] * o[2] - w[2] * o[1], w[2] * o[0] - w[0] * o[2], w[0] * o[1] - w[1] * o[0])
        return self.contact.sphere_wrenches_in_ground(rot, org, v0, om)[0] @ self._membership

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
        fext = self._external_forces(t, q, v) if self._fext is not None else None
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
        labels = names + [f"{n}_speed" for n in names] + (mtg_columns() if self.has_activation_state else [])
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



MAX_RK4_STEPS = 50_000_000  # about 20 min of RK4 at 25 µs a step
MAX_OUTPUT_BYTES = 2e9  # the sampled states, derivatives and forces of the result


def check_budget(integrator: Integrator, t0: float, t_end: float, width: int) -> None:
    """ResourceLimitError for a run that would take more steps or memory than is reasonable, said
    before any work (lbmsk 0.1 tried to allocate 596 GiB for ``--dt 1e-9``)."""

    span = t_end - t0
    samples = span / integrator.sample_dt + 2
    need = samples * (2 * width + _NQ) * 8.0
    if need > MAX_OUTPUT_BYTES:
        raise ResourceLimitError(f"{samples:.3g} output samples over {span:g} s need about {need / 1e9:.3g} GB: "
                                 f"use a larger output interval (now {integrator.sample_dt:g} s) or a shorter span")
    if integrator.method == "rk4" and span / integrator.dt > MAX_RK4_STEPS:
        raise ResourceLimitError(f"rk4 with dt = {integrator.dt:g} s over {span:g} s takes {span / integrator.dt:.3g} steps "
                                 f"(at most {MAX_RK4_STEPS:.0e}): use a larger --dt (1e-3 s is usual) or an adaptive method")


def simulate(model: Model, level: str, inputs: Any, t_end: float, *, params: MTGParameters | None = None,
             t0: float | None = None, q0: np.ndarray | None = None, qd0: np.ndarray | None = None,
             a0: np.ndarray | None = None, passive: bool = True, loads: Any = None, locked: Sequence[str] = (),
             extra_torque: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None,
             integrator: Integrator | None = None, kernel: str = "auto", contact: Any = None) -> SimulationResult:
    """Integrate one model level from ``t0`` (default: the inputs' first sample time, or 0 for a
    callable) to ``t_end`` (s).

    ``q0``, ``qd0`` (20,): initial coordinates and speeds (default 0: the neutral posture at rest,
    pelvis origin at the ground origin); ``a0`` (2, 14): initial activations at the excitation
    level (default 0, relaxed). Locked coordinates are held at ``q0`` (their ``qd0`` must be 0).
    ``contact``: a :class:`lbmsk.dynamics.foot_contact.ContactModel` (feet on the floor y = 0; the
    result holds the contact wrenches). Other arguments as :class:`ForwardDynamics` and
    :class:`Integrator`. Raises
    :class:`SimulationError` when the state diverges, :class:`LbmskError` for bad arguments."""
    integrator = integrator or Integrator()
    system = ForwardDynamics(model, level, inputs, params, passive=passive, loads=loads, locked=locked,
                             extra_torque=extra_torque, kernel=kernel, contact=contact)
    span = system.signal.span
    t0 = float(span[0] if (t0 is None and span is not None) else (0.0 if t0 is None else t0))
    t_end = float(t_end)
    if not (math.isfinite(t_end) and t_end > t0):
        raise InputError(f"t_end ({t_end:g} s) must be after the start time ({t0:g} s)")
    tol = 1e-9 * max(1.0, abs(t_end))
    for what, cover in (("inputs", span), ("external loads", system.loads.span if system.loads else None)):
        if cover is not None and (t0 < cover[0] - tol or t_end > cover[1] + tol):
            raise InputError(f"the {what} cover {cover[0]:g} to {cover[1]:g} s, the simulation {t0:g} to {t_end:g} s")
    q0 = np.zeros(_NQ) if q0 is None else np.asarray(q0, dtype=float)
    qd0 = np.zeros(_NQ) if qd0 is None else np.asarray(qd0, dtype=float)
    if q0.shape != (_NQ,) or qd0.shape != (_NQ,):
        raise InputError(f"q0 and qd0 must have shape ({_NQ},), got {q0.shape} and {qd0.shape}")
    if not (np.isfinite(q0).all() and np.isfinite(qd0).all()):
        raise InputError("the initial state must be finite")
    moving = [name for name in system.locked if qd0[BY_NAME[name].index] != 0.0]
    if moving:
        raise InputError(f"locked coordinate(s) {', '.join(moving)} must start at rest (qd0 = 0)")
    if a0 is not None:
        a0 = np.asarray(a0, dtype=float).reshape(2, N_JOINTS)
        if not np.isfinite(a0).all():
            raise InputError("the initial activations must be finite")
    _check_unit_interval(system)
    probe = system.signal(t0, q0, qd0)
    if probe.size != input_width(system.level) or not np.isfinite(probe).all():
        raise InputError(f"{system.level} inputs at t = {t0:g} s: expected {input_width(system.level)} finite values, got {probe.size}"
                         + ("" if probe.size != input_width(system.level) else " with non-finite entries"))
    system.hold(q0)
    x0 = system.pack(q0, qd0, a0)
    check_budget(integrator, t0, t_end, x0.size)

    start = _time.perf_counter()
    if integrator.method == "rk4":
        every = max(1, int(round(integrator.sample_dt / integrator.dt)))
        times, states, derivs, forces = integrate_rk4(system, t0, t_end, x0, integrator.dt, every, record=True,
                                                       max_angle_rad=integrator.max_angle_rad)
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
            time = system.signal.time
            assert time is not None  # sampled, as its values are
            raise InputError(f"{system.level} {mtg_columns()[_file_index(int(col))]} = {values[row, col]:g} at "
                             f"t = {time[row]:g} s is outside [0, 1]")


def _file_index(col: int) -> int:
    """Index in mtg_columns() of entry ``col`` of a (2, 14)-raveled activation vector."""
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
    contact = system.contact
    wrenches = None if contact is None else contact.wrenches(system.model, q, qd)
    return SimulationResult(times.copy(), q, qd, qdd, tau, per_mtg(a), per_mtg(u), system.level, integrator,
                            locked=system.locked, passive=system.passive, nfev=nfev, wall_time_s=wall,
                            kernel=system.kernel, contact_wrenches=wrenches,
                            contact_bodies=() if contact is None else tuple(contact.bodies))

