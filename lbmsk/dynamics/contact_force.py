"""The smooth sphere-floor contact force, written once for numpy and CasADi.

The force is OpenSim's ``SmoothSphereHalfSpaceForce`` (Simbody's ``SimTK::SmoothSphereHalfSpaceForce``,
opensim-core / simbody ``SmoothSphereHalfSpaceForce.cpp``; Serrancoli et al. 2019, IEEE TNSRE
27:1661, used for gait by Falisse et al. 2019, J R Soc Interface 16:20190402), here between a
sphere and the floor y = 0 of the ground frame (ISB: Y up, the floor's normal). With indentation
d = r - y_c (m; > 0 in contact), the contact point's velocity v (m/s, in ground) and its normal
part v_n = -v_y (> 0 when the sphere moves into the floor)::

    k    = E^(2/3) / 2
    f_H  = 4/3 k sqrt(r k) (d² + cf)^(3/4) (1/2 + 1/2 tanh(b_d d))            smooth Hertz
    f_n  = f_H (1 + 3/2 c v_n) (1/2 + 1/2 tanh(b_v (v_n + 2 / (3 c))))           smooth Hunt-Crossley
    v_s  = sqrt(v_x² + v_z² + cf),  v_r = v_s / v_t
    f_f  = f_n (min(v_r, 1) (μ_d + 2 (μ_s - μ_d) / (1 + v_r²)) + μ_v v_s)        smooth Coulomb + viscous

and the force on the sphere is (-f_f v_x / v_s, f_n, -f_f v_z / v_s), applied at the contact point:
the sphere's lowest point raised by d/2 (midway through the overlap, as Simbody assumes equal
stiffness). The velocity is that of the body point at the contact point (the sphere centre's
velocity plus ω × the lever). ``cf`` keeps the derivatives non-zero out of contact (1e-5 N), b_d
and b_v set the tanh transitions. OpenSim's names: stiffness E (N/m²), dissipation c (s/m),
static/dynamic/viscous friction μ_s, μ_d, μ_v, transition_velocity v_t (m/s), constant_contact_force
cf, hertz_smoothing b_d (1/m), hunt_crossley_smoothing b_v (s/m). This module follows OpenSim's
formulas; no code is taken from it (Apache-2.0).

The formula is written against :class:`ArrayOps` (elementwise tanh, sqrt, min and a row stack):
:data:`NUMPY_OPS` evaluates it vectorised over any number of spheres (columns), and
:meth:`ArrayOps.casadi` (given the casadi module, e.g. from :func:`lbmsk.codegen.symbolic.require_casadi`)
builds the same expression in SX, differentiable for the tracking NLP: there is no second copy.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from lbmsk.errors import InputError

PARAMETER_NAMES = ("stiffness", "dissipation", "static_friction", "dynamic_friction", "viscous_friction",
                   "transition_velocity", "constant_contact_force", "hertz_smoothing", "hunt_crossley_smoothing")


@dataclasses.dataclass(frozen=True)
class ArrayOps:
    """The few operations the force needs, for one array library: elementwise ``tanh``, ``sqrt`` and
    ``minimum``, ``stack`` (rows -> a (k, n) array) and ``const`` (a number or (n,) numpy array as
    a row of the library's type)."""

    tanh: Callable[[Any], Any]
    sqrt: Callable[[Any], Any]
    minimum: Callable[[Any, Any], Any]
    stack: Callable[[list[Any]], Any]
    const: Callable[[Any], Any]

    @classmethod
    def casadi(cls, cs: Any) -> ArrayOps:
        """The CasADi operations (``cs`` the casadi module): SX/MX/DM rows of shape (1, n)."""
        def const(x: Any) -> Any:
            x = np.asarray(x, dtype=float)
            return cs.DM(float(x)) if x.ndim == 0 else cs.DM(x.reshape(1, -1))
        return cls(cs.tanh, cs.sqrt, cs.fmin, lambda rows: cs.vertcat(*rows), const)


NUMPY_OPS = ArrayOps(np.tanh, np.sqrt, np.minimum, np.stack, np.asarray)


@dataclasses.dataclass(frozen=True)
class ContactParameters:
    """OpenSim's SmoothSphereHalfSpaceForce properties (module doc), each a number or an (n,) array
    (one per sphere): stiffness N/m², dissipation s/m, frictions (1, viscous s/m), transition
    velocity m/s, constant contact force N, smoothing 1/m and s/m."""

    stiffness: Any
    dissipation: Any
    static_friction: Any
    dynamic_friction: Any
    viscous_friction: Any
    transition_velocity: Any
    constant_contact_force: Any = 1e-5
    hertz_smoothing: Any = 300.0
    hunt_crossley_smoothing: Any = 50.0

    def __post_init__(self) -> None:
        for name in PARAMETER_NAMES:
            value = np.asarray(getattr(self, name), dtype=float)
            if not np.isfinite(value).all():
                raise InputError(f"contact parameter {name} must be finite, got {value}")
            positive = name in ("stiffness", "dissipation", "transition_velocity", "constant_contact_force",
                                "hertz_smoothing", "hunt_crossley_smoothing")
            if (value <= 0.0).any() if positive else (value < 0.0).any():
                raise InputError(f"contact parameter {name} must be {'> 0' if positive else '>= 0'}, got {value}")
            object.__setattr__(self, name, value)


def sphere_floor_forces(ops: ArrayOps, centre: Any, velocity: Any, omega: Any, radius: Any,
                        p: ContactParameters) -> tuple[Any, Any]:
    """(force (3, n) N on the spheres, contact point (3, n) m), both in ground, for n spheres with
    centres ``centre`` (3, n) m and centre velocities ``velocity`` (3, n) m/s, their bodies' angular
    velocities ``omega`` (3, n) rad/s (all in ground) and radii ``radius`` (n,) m (module doc)."""
    cx, cy, cz = centre[0, :], centre[1, :], centre[2, :]
    k = 0.5 * p.stiffness ** (2.0 / 3.0)
    # the constants, as rows of the array library (numpy (n,), CasADi DM (1, n))
    r, cf, c = ops.const(radius), ops.const(p.constant_contact_force), ops.const(p.dissipation)
    hertz_coef = ops.const((4.0 / 3.0) * k * np.sqrt(np.asarray(radius) * k))
    b_d, b_v, v_t = ops.const(p.hertz_smoothing), ops.const(p.hunt_crossley_smoothing), ops.const(p.transition_velocity)
    mu_d, mu_sd, mu_v = ops.const(p.dynamic_friction), ops.const(p.static_friction - p.dynamic_friction), ops.const(p.viscous_friction)
    depth = r - cy
    lever = r - 0.5 * depth  # the contact point lies this far below the centre
    # velocity of the body point at the contact point: v + ω × (0, -lever, 0)
    vx = velocity[0, :] + lever * omega[2, :]
    vz = velocity[2, :] - lever * omega[0, :]
    v_normal = -velocity[1, :]  # into the floor
    hertz = hertz_coef * (depth * depth + cf) ** 0.75 * (0.5 + 0.5 * ops.tanh(b_d * depth))
    normal = hertz * (1.0 + 1.5 * c * v_normal) * (0.5 + 0.5 * ops.tanh(b_v * (v_normal + 2.0 / (3.0 * c))))
    slip = ops.sqrt(vx * vx + vz * vz + cf)
    ratio = slip / v_t
    friction = normal * (ops.minimum(ratio, 1.0) * (mu_d + 2.0 * mu_sd / (1.0 + ratio * ratio)) + mu_v * slip)
    force = ops.stack([-friction * vx / slip, normal, -friction * vz / slip])
    point = ops.stack([cx, cy - lever, cz])
    return force, point


def wrenches_about_origin(ops: ArrayOps, force: Any, point: Any) -> Any:
    """(6, n): per sphere the force and its moment about the ground origin (point × force), the form
    of lbmsk's external wrenches (:class:`lbmsk.dynamics.inverse.ExternalWrench`)."""
    fx, fy, fz = force[0, :], force[1, :], force[2, :]
    px, py, pz = point[0, :], point[1, :], point[2, :]
    return ops.stack([fx, fy, fz, py * fz - pz * fy, pz * fx - px * fz, px * fy - py * fx])


def hertz_rest_depth(weight_n: float, radius: float, stiffness: float) -> float:
    """Indentation (m) at which one sphere at rest carries ``weight_n`` (N) by the plain Hertz law
    f = 4/3 k^(3/2) r^(1/2) d^(3/2) with k = E^(2/3)/2 (the smooth law without its transitions:
    within 0.3 % of it at 1 cm)."""
    k = 0.5 * stiffness ** (2.0 / 3.0)
    return float((weight_n / ((4.0 / 3.0) * k ** 1.5 * np.sqrt(radius))) ** (2.0 / 3.0))
