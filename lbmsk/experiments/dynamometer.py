"""Virtual dynamometer (the paper's Section 7): isometric and isokinetic strength by forward simulation.

A trial is a forward simulation of the activation-driven model (:mod:`lbmsk.dynamics.forward`, level
"activation", passive torques on) in which

* every coordinate but the tested one is **held** (an ideal lock: the subject strapped to the
  seat, pelvis included) at the hold posture (default: neutral, all coordinates 0);
* the tested coordinate is driven by the dynamometer arm, a stiff PD **servo**
  τs = K (θref - θ) + D (ωref - ω) (N·m) -- at a constant angle (isometric) or a constant
  velocity (isokinetic);
* one MTG is fully activated (a = 1; the other 27 are relaxed).

The measured strength is the servo's reaction torque corrected for the limb's weight and speed
(as a dynamometer's gravity correction does): T = h(q, qd) - τs, h = RNEA(q, qd, 0) of the tested
coordinate. It is what the joint produces, a·C(θ, ω) + τp(θ, ω) (N·m, signed as the coordinate),
up to the limb's inertia times the arm's residual acceleration -- and it is compared with that
direct MTG evaluation (:func:`lbmsk.muscle.torques.capacities` + :func:`lbmsk.muscle.torques.passive_torque`, the
curves of ``lbmsk strength``) at the measured angle and velocity.

Protocols (:class:`Protocol`):

* **isometric**: the arm holds θref; the activation rises 0 -> 1 smoothly (``ramp_s``), is held
  (``hold_s``), and T is read at the end. Sweep: θref over the ROM [θmax-, θmax+] of the joint.
* **isokinetic**: the arm moves at ωref through the test angle θc (default the MTG's optimum
  angle, as ``lbmsk strength``), the MTG fully active throughout; the trial starts a lead time
  before θc (long enough for the servo's transient to die out) with the limb already moving at
  ωref, and T is read as the arm passes θc. Sweep: ωref from -|ωmax| to +|ωmax| of the MTG's row.

Errors (``error_pct``) are 100 (T - direct) / max |direct| over the sweep (the sweep's peak: a
pointwise relative error is meaningless where the curve crosses 0 near the ROM ends).

Files (:func:`lbmsk.outputs.dynamometer.write_dynamometer_report`): ``isometric.csv``, ``isokinetic.csv``
(long format, columns :data:`COLUMNS`), ``isometric.png`` / ``isokinetic.png`` (simulated points over
the direct curves, one panel per DoF tested, as the paper's Figs. 8-11: drawn by
:mod:`lbmsk.report.dynamometer_figure`) and ``summary.json`` (max error per sweep); a test that was
not run has no files.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from lbmsk import _validate
from lbmsk.dynamics.forward import simulate
from lbmsk.dynamics.integrators import Integrator
from lbmsk.errors import InputError
from lbmsk.model.coordinates import BY_NAME, COORDINATE_NAMES, JOINT_NAMES
from lbmsk.model.multibody import Model
from lbmsk.muscle.parameters import DIRECTIONS, DOF_CODES, MTGParameters, mtg_parameters
from lbmsk.muscle.torques import capacities, optimum_angle, passive_torque

TESTS = ("isometric", "isokinetic")
COLUMNS = ("coordinate", "dof", "side", "direction", "angle_ref_rad", "angle_rad", "angle_deg", "velocity_ref_rad_s",
           "velocity_rad_s", "velocity_deg_s", "measured_Nm", "direct_Nm", "direct_active_Nm", "passive_Nm", "error_pct")
FILES = ("isometric.csv", "isokinetic.csv", "isometric.png", "isokinetic.png", "summary.json")


# Beyond this the trial is too stiff for LSODA: the knee's sweep deviates from the direct MTG
# evaluation by 2e-6 % at 1e10 N*m/rad, 0.24 % at 1e12, and at 1e300 the integrator fails.
MAX_SERVO_STIFFNESS = 1e10


@dataclasses.dataclass(frozen=True)
class Servo:
    """The dynamometer arm's PD position servo on the tested coordinate.

    Stiffness K = max(``min_stiffness``, I (2π ``bandwidth_hz``)²) N·m/rad for the held limb's
    inertia I about the tested axis (kg·m²), damping D = 2 ``damping_ratio`` sqrt(K I) N·m·s/rad."""

    bandwidth_hz: float = 100.0
    min_stiffness: float = 5.0e4
    damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        _validate.positive(self.bandwidth_hz, "servo.bandwidth_hz", "Hz")
        _validate.positive(self.min_stiffness, "servo.min_stiffness", "N*m/rad", high=MAX_SERVO_STIFFNESS)
        _validate.positive(self.damping_ratio, "servo.damping_ratio")

    def gains(self, inertia: float) -> tuple[float, float]:
        stiffness = max(self.min_stiffness, inertia * (2.0 * math.pi * self.bandwidth_hz) ** 2)
        return stiffness, 2.0 * self.damping_ratio * math.sqrt(stiffness * inertia)


# Trials per sweep: each is a stiff simulation of ~0.1 s (a 1e6-angle sweep would run for days).
MAX_SWEEP_POINTS = 1000


@dataclasses.dataclass(frozen=True)
class Protocol:
    """Trial timing (s) and the integrator. Isometric: activation ramp ``ramp_s`` then ``hold_s``.
    Isokinetic: lead time ``settle_periods`` / ω_n of the servo, clipped to [``min_lead_s``,
    ``max_lead_s``] (the floor covers the slow pole that the MTG's force-velocity slope adds on
    light segments: the arm then settles as K / (D + dτ/dω), not at ω_n). The stiff servo and the MTGs' force-velocity slope on light segments make the
    trial stiff: LSODA (which switches to BDF where it is) is the default; its tolerances keep the
    reading within 1e-5 % of a 100x tighter run."""

    ramp_s: float = 0.1
    hold_s: float = 0.1
    settle_periods: float = 14.0
    min_lead_s: float = 0.02
    max_lead_s: float = 0.05
    integrator: Integrator = Integrator(method="LSODA", rtol=1e-6, atol=1e-8)

    def __post_init__(self) -> None:
        for name in ("ramp_s", "hold_s", "min_lead_s", "max_lead_s"):
            _validate.positive(getattr(self, name), f"protocol.{name}", "s")
        _validate.positive(self.settle_periods, "protocol.settle_periods")
        if self.max_lead_s < self.min_lead_s:
            raise InputError(f"protocol: max_lead_s {self.max_lead_s:g} s is below min_lead_s {self.min_lead_s:g} s")


@dataclasses.dataclass
class Sweep:
    """One MTG's sweep: arrays (n,) over the trials. Angles in rad, velocities in rad/s, torques
    in N·m (signed as the coordinate): ``measured`` the dynamometer's T, ``direct`` the MTG
    evaluation a·C + τp at the measured state, ``direct_active`` its a·C part, ``passive`` τp."""

    test: str
    coordinate: str
    direction: str
    angle_ref: np.ndarray
    angle: np.ndarray
    velocity_ref: np.ndarray
    velocity: np.ndarray
    measured: np.ndarray
    direct: np.ndarray
    direct_active: np.ndarray
    passive: np.ndarray

    @property
    def error_pct(self) -> np.ndarray:
        """100 (measured - direct) / max |direct| over the sweep."""
        peak = float(np.abs(self.direct).max())
        return 100.0 * (self.measured - self.direct) / (peak if peak > 0 else 1.0)

    @property
    def max_error_pct(self) -> float:
        return float(np.abs(self.error_pct).max())


@dataclasses.dataclass
class DynamometerReport:
    """The sweeps of one session, with the parameters and settings they used."""

    params: MTGParameters
    sweeps: list[Sweep]
    servo: Servo
    protocol: Protocol
    hold: np.ndarray

    def sweep(self, test: str, coordinate: str, direction: str) -> Sweep:
        for s in self.sweeps:
            if (s.test, s.coordinate, s.direction) == (test, coordinate, direction):
                return s
        raise KeyError((test, coordinate, direction))

    def summary(self) -> dict:
        return {
            "max_error_pct": {f"{s.test}:{s.coordinate}:{s.direction}": s.max_error_pct for s in self.sweeps},
            "worst_error_pct": max((s.max_error_pct for s in self.sweeps), default=0.0),
            "error_definition": "100 (measured - direct) / max |direct| over each sweep",
            "servo": dataclasses.asdict(self.servo),
            "protocol": {k: v for k, v in dataclasses.asdict(self.protocol).items() if k != "integrator"},
            "integrator": self.protocol.integrator.describe(),
            "hold_posture": {name: float(v) for name, v in zip(COORDINATE_NAMES, self.hold) if v != 0.0},
        }


# --------------------------------------------------------------------------------------------
# Trials
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Measurement:
    angle: float
    velocity: float
    torque: float


def _mtg_index(coordinate: str, direction: str) -> tuple[int, int, int]:
    if coordinate not in JOINT_NAMES:
        raise InputError(f"'{coordinate}' is not a joint coordinate (expected one of {', '.join(JOINT_NAMES)})")
    if direction not in DIRECTIONS:
        raise InputError(f"direction must be '+' or '-', got '{direction}'")
    return BY_NAME[coordinate].index, JOINT_NAMES.index(coordinate), DIRECTIONS.index(direction)


def _hold(hold: np.ndarray | Mapping[str, float] | None) -> np.ndarray:
    q = np.zeros(len(COORDINATE_NAMES))
    if hold is None:
        return q
    if isinstance(hold, Mapping):
        for name, value in hold.items():
            if name not in BY_NAME:
                raise InputError(f"hold posture: unknown coordinate '{name}'")
            q[BY_NAME[name].index] = float(value)
        return q
    q = np.asarray(hold, dtype=float)
    if q.shape != (len(COORDINATE_NAMES),):
        raise InputError(f"hold posture must have shape ({len(COORDINATE_NAMES)},), got {q.shape}")
    return q.copy()


def _run_trial(model: Model, params: MTGParameters, coordinate: str, direction: str, hold: np.ndarray,
               angle0: float, velocity: float, duration: float, activation, servo: Servo,
               integrator: Integrator) -> tuple[_Measurement, float]:
    """One forward simulation; returns the measurement at ``duration`` and the servo's ω_n (rad/s)."""
    j, k, d = _mtg_index(coordinate, direction)
    q0 = hold.copy()
    q0[j] = angle0
    qd0 = np.zeros_like(q0)
    qd0[j] = velocity
    inertia = float(model.mass_matrix(q0)[j, j])  # others held: the limb turns as one body about the axis
    stiffness, damping = servo.gains(inertia)
    torque = np.zeros_like(q0)

    def arm(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        torque[j] = stiffness * (angle0 + velocity * t - q[j]) + damping * (velocity - qd[j])
        return torque

    act = np.zeros((2, len(JOINT_NAMES)))

    def activations(t: float) -> np.ndarray:
        act[d, k] = activation(t)
        return act

    locked = [name for name in COORDINATE_NAMES if name != coordinate]
    # The trial's own output grid: the start and the reading at t = duration.
    grid = dataclasses.replace(integrator, output_dt=duration)
    result = simulate(model, "activation", activations, duration, params=params, t0=0.0, q0=q0, qd0=qd0,
                      locked=locked, extra_torque=arm, integrator=grid)
    q, qd = result.q[-1], result.qd[-1]
    servo_torque = arm(float(result.time[-1]), q, qd)[j]
    h = pin.rnea(model.pin_model, model.pin_model.createData(), q, qd, np.zeros_like(q))[j]  # limb weight (and speed)
    return _Measurement(float(q[j]), float(qd[j]), float(h - servo_torque)), math.sqrt(stiffness / inertia)


def _smoothstep(t: float, ramp: float) -> float:
    s = min(max(t / ramp, 0.0), 1.0) if ramp > 0 else 1.0
    return s * s * (3.0 - 2.0 * s)


def isometric_trial(model: Model, params: MTGParameters, coordinate: str, direction: str, angle: float, *,
                    hold=None, servo: Servo = Servo(), protocol: Protocol = Protocol()) -> _Measurement:
    """One isometric trial at ``angle`` (rad): measured (angle, velocity, torque) at the end."""
    ramp = protocol.ramp_s
    measurement, _ = _run_trial(model, params, coordinate, direction, _hold(hold), float(angle), 0.0,
                                ramp + protocol.hold_s, lambda t: _smoothstep(t, ramp), servo, protocol.integrator)
    return measurement


def _lead_time(model: Model, coordinate: str, hold: np.ndarray, servo: Servo, protocol: Protocol) -> float:
    j = BY_NAME[coordinate].index
    inertia = float(model.mass_matrix(hold)[j, j])
    stiffness, _ = servo.gains(inertia)
    omega_n = math.sqrt(stiffness / inertia)
    return min(max(protocol.settle_periods / omega_n, protocol.min_lead_s), protocol.max_lead_s)


def isokinetic_trial(model: Model, params: MTGParameters, coordinate: str, direction: str, velocity: float,
                     angle: float | None = None, *, hold=None, servo: Servo = Servo(),
                     protocol: Protocol = Protocol()) -> _Measurement:
    """One isokinetic trial at ``velocity`` (rad/s) through ``angle`` (rad; default the MTG's
    optimum angle): measured (angle, velocity, torque) as the arm passes ``angle``."""
    _, k, d = _mtg_index(coordinate, direction)
    if angle is None:
        angle = float(optimum_angle(params)[d, k])
    hold = _hold(hold)
    lead = _lead_time(model, coordinate, hold, servo, protocol)
    measurement, _ = _run_trial(model, params, coordinate, direction, hold, float(angle) - velocity * lead, float(velocity),
                                lead, lambda t: 1.0, servo, protocol.integrator)
    return measurement


def _direct(params: MTGParameters, hold: np.ndarray, coordinate: str, direction: str,
            angle: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a·C at full activation, τp) of the MTG at the given states, N·m, arrays (n,)."""
    _, k, d = _mtg_index(coordinate, direction)
    theta = np.repeat(hold[None, 6:], angle.size, axis=0)
    omega = np.zeros_like(theta)
    theta[:, k] = angle
    omega[:, k] = velocity
    return capacities(params, theta, omega)[d, :, k], passive_torque(params, theta, omega)[:, k]


def _sweep(test: str, model: Model, params: MTGParameters, coordinate: str, direction: str, references: np.ndarray,
           hold: np.ndarray, servo: Servo, protocol: Protocol, angle: float | None = None) -> Sweep:
    measurements = []
    for ref in references:
        if test == "isometric":
            measurements.append(isometric_trial(model, params, coordinate, direction, float(ref), hold=hold,
                                                servo=servo, protocol=protocol))
        else:
            measurements.append(isokinetic_trial(model, params, coordinate, direction, float(ref), angle, hold=hold,
                                                 servo=servo, protocol=protocol))
    measured_angle = np.array([m.angle for m in measurements])
    measured_velocity = np.array([m.velocity for m in measurements])
    torque = np.array([m.torque for m in measurements])
    active, passive = _direct(params, hold, coordinate, direction, measured_angle, measured_velocity)
    if test == "isometric":
        angle_ref, velocity_ref = np.asarray(references, float), np.zeros(len(references))
    else:
        _, k, d = _mtg_index(coordinate, direction)
        centre = float(optimum_angle(params)[d, k]) if angle is None else float(angle)
        angle_ref, velocity_ref = np.full(len(references), centre), np.asarray(references, float)
    return Sweep(test, coordinate, direction, angle_ref, measured_angle, velocity_ref, measured_velocity, torque,
                 active + passive, active, passive)


def isometric_sweep(model: Model, params: MTGParameters, coordinate: str, direction: str,
                    angles: Sequence[float] | int = 13, *, hold=None, servo: Servo = Servo(),
                    protocol: Protocol = Protocol()) -> Sweep:
    """Isometric trials at ``angles`` (rad), or that many angles evenly over the joint's ROM."""
    _, k, _ = _mtg_index(coordinate, direction)
    grid = np.linspace(params.theta_min[k], params.theta_max[k], int(angles)) if isinstance(angles, (int, np.integer)) else angles
    return _sweep("isometric", model, params, coordinate, direction, np.asarray(grid, float), _hold(hold), servo, protocol)


def isokinetic_sweep(model: Model, params: MTGParameters, coordinate: str, direction: str,
                     velocities: Sequence[float] | int = 11, angle: float | None = None, *, hold=None,
                     servo: Servo = Servo(), protocol: Protocol = Protocol()) -> Sweep:
    """Isokinetic trials at ``velocities`` (rad/s), or that many from -|ωmax| to +|ωmax| of the
    MTG's row, each read at ``angle`` (default the MTG's optimum angle)."""
    _, k, d = _mtg_index(coordinate, direction)
    if isinstance(velocities, (int, np.integer)):
        velocities = np.linspace(-1.0, 1.0, int(velocities)) * params.omega_max[d, k]
    return _sweep("isokinetic", model, params, coordinate, direction, np.asarray(velocities, float), _hold(hold),
                  servo, protocol, angle)


def resolve_coordinates(dofs: Sequence[str] | None, sides: Sequence[str] = ("r",)) -> list[str]:
    """Joint coordinates from DoF codes (``KFE``: one per side in ``sides``) or coordinate names
    (``knee_angle_l``); None means all 7 DoFs. Order: model order, no repeats."""
    wanted: set[str] = set()
    for item in dofs if dofs else DOF_CODES:
        item = item.strip()
        if item in JOINT_NAMES:
            wanted.add(item)
        elif item.upper() in DOF_CODES:
            wanted.update(name for name in JOINT_NAMES if BY_NAME[name].dof == item.upper() and BY_NAME[name].side in sides)
        else:
            raise InputError(f"unknown DoF '{item}' (expected a DoF code {', '.join(DOF_CODES)} or a joint coordinate)")
    return [name for name in JOINT_NAMES if name in wanted]


def run_dynamometer(model: Model, params: MTGParameters | None = None, coordinates: Sequence[str] | None = None, *,
                    directions: Sequence[str] = DIRECTIONS, tests: Sequence[str] = TESTS, n_angles: int = 13,
                    n_velocities: int = 11, hold=None, servo: Servo = Servo(), protocol: Protocol = Protocol(),
                    progress=None) -> DynamometerReport:
    """Isometric and isokinetic sweeps of every MTG of ``coordinates`` (default the right limb's
    7) in ``directions``. ``progress(done, total)`` is called after each sweep."""
    params = params if params is not None else mtg_parameters(model.subject)
    coordinates = list(coordinates) if coordinates else resolve_coordinates(None)
    for test in tests:
        if test not in TESTS:
            raise InputError(f"unknown dynamometer test '{test}' (expected isometric or isokinetic)")
    _validate.integer(n_angles, "n_angles", 1, MAX_SWEEP_POINTS)
    _validate.integer(n_velocities, "n_velocities", 1, MAX_SWEEP_POINTS)
    hold_q = _hold(hold)
    jobs = [(test, c, d) for test in tests for c in coordinates for d in directions]
    for _, c, d in jobs:
        _mtg_index(c, d)
    sweeps = []
    for i, (test, coordinate, direction) in enumerate(jobs):
        if test == "isometric":
            sweeps.append(isometric_sweep(model, params, coordinate, direction, n_angles, hold=hold_q, servo=servo,
                                          protocol=protocol))
        else:
            sweeps.append(isokinetic_sweep(model, params, coordinate, direction, n_velocities, hold=hold_q,
                                           servo=servo, protocol=protocol))
        if progress is not None:
            progress(i + 1, len(jobs))
    return DynamometerReport(params, sweeps, servo, protocol, hold_q)


def direct_curve(report: DynamometerReport, sweep: Sweep, n: int = 181) -> tuple[np.ndarray, np.ndarray]:
    """The direct MTG torque (active + passive, N·m) the sweep is compared with, on a fine grid:
    isometric over the ROM at ω = 0 (x in rad, the strength report's total_Nm), isokinetic over
    ±|ωmax| at the test angle (x in rad/s)."""
    p = report.params
    _, k, d = _mtg_index(sweep.coordinate, sweep.direction)
    if sweep.test == "isometric":
        x = np.linspace(p.theta_min[k], p.theta_max[k], n)
        active, passive = _direct(p, report.hold, sweep.coordinate, sweep.direction, x, np.zeros_like(x))
    else:
        x = np.linspace(-1.0, 1.0, n) * p.omega_max[d, k]
        active, passive = _direct(p, report.hold, sweep.coordinate, sweep.direction, np.full_like(x, sweep.angle_ref[0]), x)
    return x, active + passive


__all__ = ["COLUMNS", "FILES", "TESTS", "DynamometerReport", "Protocol", "Servo", "Sweep", "direct_curve", "isokinetic_sweep",
           "isokinetic_trial", "isometric_sweep", "isometric_trial", "resolve_coordinates", "run_dynamometer"]
