"""The MTG equations -- Eqs. 5, 7, 8, 9, 12, the exact inverse of Eq. 9 and their derivatives --
written once, for every backend.

One source, three backends
--------------------------
Each equation is a plain function of its inputs (scalars, or arrays that broadcast) built from
arithmetic and three primitives looked up as module globals: ``maximum(x, y)``, ``exp(x)`` and
``where(condition, x, y)`` (both branches are evaluated; only the selected value is used). As they
stand here those are numpy's ufuncs, so the functions evaluate vectorised over frames. :func:`bind`
re-creates every equation with other primitives (``types.FunctionType(f.__code__, globals)``):

* :func:`casadi_primitives` -- ``casadi.fmax``, ``casadi.exp``, ``casadi.if_else``: the functions
  then build SX/MX expressions (:mod:`lbmsk.codegen.symbolic`, :mod:`lbmsk.codegen.export`);
* :mod:`lbmsk.muscle.compiled` binds scalar helpers and compiles the rebound functions with
  numba (the per-frame kernels of forward simulation and the vectorised torques when numba is
  installed).

An equation that calls another calls it through the same globals, so one :func:`bind` rebinds
the whole set. Keep to that vocabulary here: no ``np.`` inside an equation, no ``if`` on values
(write ``where``), no ``and``/``or`` on values (nest ``where``), Python floats for constants. A
conditional expression on a *static option* (a bool fixed by the caller, such as
``with_passive``) is allowed: it selects what is computed, not a branch of an equation.

Packed constants are read by the named rows of the layout below (:data:`TAU0`,
:data:`ANGLE_P1` ... :data:`PASSIVE_DAMPING`), never by bare indices; numba freezes these
module-level integers into the compiled kernels as constants.

The equations (the intended forms of the parameter reconstruction's equations.md)::

    Eq. 4/12  τ = a+ C+ + a- C- + τp,              C± = τω±(ω) τθ±(θ) τ0±   (mtg_joint_torque)
    Eq. 5     τp = k1 exp(-k2 (θ - θmax-)) - k3 exp(k4 (θ - θmax+)) - c ω
    Eq. 7     τθ = max(0, p1 + p2 θ + p3 θ²)
    Eq. 8     v = +ω ("+") or -ω ("-"), the MTG's own shortening velocity, |ωmax| of its row:
              τω = 0                                                   v >= |ωmax|
                 = (|ωmax| - v) / (|ωmax| + Γ v)                       0 <= v < |ωmax|
                 = ((1-R)|ωmax| + S v R (Γ+1)) / ((1-R)|ωmax| + S v (Γ+1))   v < 0
    Eq. 9     da/dt = (u - a) / (t_act (0.5 + 1.5 a))   if u >= a,  (u - a)(0.5 + 1.5 a) / t_deact  else
              (activation_rate; its bounds for u in [0, 1]: activation_rate_limits)

(Eq. 6, the peak torque τ0, is per subject, not per frame: :mod:`lbmsk.muscle.parameters`.)

Per-frame equations take the per-parameter-set constants of :func:`velocity_scales` and
:func:`passive_exponents` (computed once per parameter set in
:attr:`lbmsk.muscle.parameters.MTGParameters.coefficients`) rather than the raw parameters:

* Eq. 8 branch-free: with x = v/|ωmax| = x_scale ω, x+ = max(x, 0) and z = max(z_scale ω, 0),
  z_scale = sign S (Γ+1) / ((1-R) |ωmax|) (z > 0 only when eccentric, as R > 1):
  τω = max(0, (1 - x+)/(1 + Γ x+)) (1 + R z)/(1 + z). Each factor is 1 on the other branch; the
  second is the eccentric branch divided through by (1-R)|ωmax|.
* Eq. 5 as exp(gain θ + offset): k1 exp(-k2 (θ - θmax-)) = exp(-k2 θ + (k2 θmax- + ln k1)) (k = 0
  gives ln 0 = -inf, an exponential of 0).

Derivatives (written next to each equation; tested against CasADi's AD and finite differences)
are one-sided at the kinks (τθ's ramp, ω = 0 between the branches of Eq. 8, v = |ωmax|, u = a):
they return the branch selected by the same tests as the equation (x = 0 and z = 0 count as
"not on the branch", the ramp's 0 as "off").
"""

from __future__ import annotations

import types
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

# The primitives of the numpy backend (replaced by bind()).
maximum = np.maximum
exp = np.exp
where = np.where


# --------------------------------------------------------------------------------------------
# Layout of the packed constants (lbmsk.muscle.parameters.Coefficients), defined once
# --------------------------------------------------------------------------------------------

# Rows of ``per_mtg`` (8, 2, 14), indexed [row, direction, joint] (direction 0: the "+" MTG).
TAU0 = 0  # τ0 (N·m, signed), the peak torque of Eq. 6
ANGLE_P1, ANGLE_P2, ANGLE_P3 = 1, 2, 3  # p1, p2, p3 of Eq. 7 (θ in rad)
VELOCITY_X_SCALE, VELOCITY_GAMMA, VELOCITY_Z_SCALE, VELOCITY_R = 4, 5, 6, 7  # Eq. 8 (velocity_scales())
N_PER_MTG = 8
ANGLE = slice(ANGLE_P1, ANGLE_P3 + 1)  # the arguments of torque_angle() after θ
VELOCITY = slice(VELOCITY_X_SCALE, VELOCITY_R + 1)  # the arguments of torque_velocity() after ω
# Rows of ``per_joint`` (5, 14), indexed [row, joint]: Eq. 5 (passive_exponents()) and c.
PASSIVE_LOW_GAIN, PASSIVE_LOW_OFFSET, PASSIVE_HIGH_GAIN, PASSIVE_HIGH_OFFSET, PASSIVE_DAMPING = 0, 1, 2, 3, 4
N_PER_JOINT = 5
PASSIVE = slice(PASSIVE_LOW_GAIN, PASSIVE_DAMPING + 1)  # the arguments of passive_torque() after θ, ω


# --------------------------------------------------------------------------------------------
# Constants per parameter set (numpy: parameters are numbers, not symbols)
# --------------------------------------------------------------------------------------------


def velocity_scales(sign: Any, omega_max: Any, gamma: Any, slope_s: Any, r: Any) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 8's (x_scale, z_scale): ω -> x = v / |ωmax| and ω -> z = S (Γ+1) x / (1-R); sign +1 for
    a "+" MTG, -1 for a "-" MTG (v = sign ω); ωmax in rad/s, so both scales are in s/rad."""
    return sign / omega_max, sign * slope_s * (gamma + 1.0) / ((1.0 - r) * omega_max)


def passive_exponents(k1: Any, k2: Any, k3: Any, k4: Any, theta_min: Any, theta_max: Any) -> tuple[Any, Any, Any, Any]:
    """Eq. 5's exponentials as exp(gain θ + offset): (low_gain, low_offset, high_gain, high_offset)."""
    with np.errstate(divide="ignore"):  # k1 = 0 or k3 = 0 gives ln 0 = -inf, hence exp(...) = 0
        ln_k1, ln_k3 = np.log(k1), np.log(k3)
    return -k2, k2 * theta_min + ln_k1, np.array(k4, dtype=float, copy=True), -k4 * theta_max + ln_k3


# --------------------------------------------------------------------------------------------
# Eq. 7: torque-angle
# --------------------------------------------------------------------------------------------


def torque_angle(theta, p1, p2, p3):
    """τθ of Eq. 7, max(0, p1 + p2 θ + p3 θ²) (Horner), θ in rad; dimensionless."""
    return maximum((p3 * theta + p2) * theta + p1, 0.0)


def torque_angle_derivative(theta, p1, p2, p3):
    """∂τθ/∂θ (1/rad): p2 + 2 p3 θ where the polynomial is > 0, else 0."""
    return where((p3 * theta + p2) * theta + p1 > 0.0, p2 + 2.0 * p3 * theta, 0.0)


# --------------------------------------------------------------------------------------------
# Eq. 8: torque-velocity (branch-free, see the module doc)
# --------------------------------------------------------------------------------------------


def torque_velocity(omega, x_scale, gamma, z_scale, r, scale=1.0):
    """τω of Eq. 8 at ω (rad/s); dimensionless: 1 at ω = 0, 0 for v >= |ωmax|, -> R eccentric.

    ``scale`` multiplies first (scale g_c g_e, left to right): the compiled per-frame kernel passes
    the activation there, so that a C = (a τω) τθ τ0 rounds as lbmsk 0.1's kernel did; 1.0 changes
    no bit."""
    x = maximum(x_scale * omega, 0.0)
    concentric = maximum((1.0 - x) / (1.0 + gamma * x), 0.0)  # v >= |ωmax|: 1 - x <= 0 over a positive denominator
    z = maximum(z_scale * omega, 0.0)
    return scale * concentric * ((1.0 + r * z) / (1.0 + z))


def torque_velocity_derivative(omega, x_scale, gamma, z_scale, r):
    """∂τω/∂ω (s/rad) = g_e ∂g_c/∂ω + g_c ∂g_e/∂ω with g_c, g_e the two factors of τω:
    ∂g_c/∂x = -(1+Γ)/(1+Γx)² for 0 < x < 1, else 0; ∂g_e/∂z = (R-1)/(1+z)² for z > 0, else 0."""
    x_raw = x_scale * omega
    x = maximum(x_raw, 0.0)
    den_c = 1.0 + gamma * x
    g_c_raw = (1.0 - x) / den_c
    g_c = maximum(g_c_raw, 0.0)
    dg_c = where(x_raw > 0.0, where(g_c_raw > 0.0, -(1.0 + gamma) / den_c**2 * x_scale, 0.0), 0.0)
    z_raw = z_scale * omega
    z = maximum(z_raw, 0.0)
    g_e = (1.0 + r * z) / (1.0 + z)
    dg_e = where(z_raw > 0.0, (r - 1.0) / (1.0 + z) ** 2 * z_scale, 0.0)
    return dg_c * g_e + g_c * dg_e


# --------------------------------------------------------------------------------------------
# Eq. 5: passive torque
# --------------------------------------------------------------------------------------------


def passive_torque(theta, omega, low_gain, low_offset, high_gain, high_offset, damping):
    """τp of Eq. 5 in N·m, θ in rad, ω in rad/s, damping c in N·m·s/rad."""
    return exp(low_gain * theta + low_offset) - exp(high_gain * theta + high_offset) - damping * omega


def passive_torque_dtheta(theta, low_gain, low_offset, high_gain, high_offset):
    """∂τp/∂θ (N·m/rad) = -k1 k2 exp(-k2 (θ - θmax-)) - k3 k4 exp(k4 (θ - θmax+)); ∂τp/∂ω = -c."""
    return low_gain * exp(low_gain * theta + low_offset) - high_gain * exp(high_gain * theta + high_offset)


def passive_energy(theta, low_gain, low_offset, high_gain, high_offset):
    """The elastic energy (J) of Eq. 5's passive element, V = (k1/k2) exp(-k2 (θ - θmax-)) +
    (k3/k4) exp(k4 (θ - θmax+)), so that τp + c ω = -dV/dθ (a term with k2 = 0 or k4 = 0 counts 0)."""
    low = where(low_gain < 0.0, exp(low_gain * theta + low_offset) / where(low_gain < 0.0, -low_gain, 1.0), 0.0)
    high = where(high_gain > 0.0, exp(high_gain * theta + high_offset) / where(high_gain > 0.0, high_gain, 1.0), 0.0)
    return low + high


# --------------------------------------------------------------------------------------------
# Eq. 12: capacities and joint torque
# --------------------------------------------------------------------------------------------


def capacity(tau_theta, tau_omega, tau0):
    """C = τω τθ τ0 in N·m, the MTG torque at full activation (signed as τ0): a factor of Eq. 12."""
    return tau_omega * tau_theta * tau0


def mtg_torque(a, c):
    """a C in N·m, one MTG's torque at activation a (a term of Eq. 12)."""
    return a * c


def joint_torque(mtg_pos, mtg_neg, passive):
    """a+ C+ + a- C- + τp in N·m from the two MTG torques and τp: Eq. 12's sum (pass passive = 0.0
    for the active part alone). :func:`mtg_joint_torque` is Eq. 12 composed from θ, ω and a±."""
    return mtg_pos + mtg_neg + passive


def mtg_part(theta, omega, a, cm, d, j, activation_first=False):
    """One MTG's part of Eq. 12 -- (τθ, τω, C, a C) with C = τω(ω) τθ(θ) τ0 (Eqs. 7, 8) -- for MTG
    (d, j) of the packed ``cm`` (rows as :data:`TAU0` ... :data:`VELOCITY_R`, read as
    ``cm[row, d, j]``: numpy passes ``cm`` broadcast to the frames and j = Ellipsis).

    ``activation_first`` (a static option) multiplies a into τω first, C = (a τω) τθ τ0, as lbmsk
    0.1's per-frame kernel rounded (the τω and C returned then include a); otherwise a (τω τθ τ0)."""
    tau_theta = torque_angle(theta, cm[ANGLE_P1, d, j], cm[ANGLE_P2, d, j], cm[ANGLE_P3, d, j])
    tau_omega = torque_velocity(omega, cm[VELOCITY_X_SCALE, d, j], cm[VELOCITY_GAMMA, d, j], cm[VELOCITY_Z_SCALE, d, j],
                                cm[VELOCITY_R, d, j], a if activation_first else 1.0)
    c = capacity(tau_theta, tau_omega, cm[TAU0, d, j])
    return tau_theta, tau_omega, c, (c if activation_first else mtg_torque(a, c))


def mtg_joint_torque(theta, omega, a_pos, a_neg, cm, cj, j, with_passive=True, activation_first=False, stacked=None):
    """Eq. 12, the MTG joint torque, composed once for every backend:

        τ = a+ C+ + a- C- + τp,   C± = τω±(ω) τθ±(θ) τ0±   (Eqs. 7, 8; τp of Eq. 5)

    at joint(s) j: θ (rad), ω (rad/s), activations a± in [0, 1]; ``cm``/``cj`` the packed
    constants (:data:`TAU0` ..., :data:`PASSIVE_LOW_GAIN` ...) read as ``cm[row, d, j]`` and
    ``cj[row, j]``. Returns ``(pos, neg, passive, torque)``: ``pos``/``neg`` the (τθ, τω, C, a C) of
    :func:`mtg_part` for the "+" and "-" MTG, ``passive`` τp (0.0 when not ``with_passive``, a
    static option) and ``torque`` τ in N·m.

    ``stacked`` (numpy only): both MTGs' activations as one (2, ...) array, evaluated in one pass
    over the two directions (``a_pos``/``a_neg`` unused): the same operations per element, half the
    numpy calls, which is what one frame costs (forward simulation without numba). Left at None
    (numba, CasADi, frames), the two MTGs are evaluated one after the other."""
    if stacked is not None:
        both = mtg_part(theta, omega, stacked, cm, slice(None), j, activation_first)
        pos = (both[0][0], both[1][0], both[2][0], both[3][0])
        neg = (both[0][1], both[1][1], both[2][1], both[3][1])
    else:
        pos = mtg_part(theta, omega, a_pos, cm, 0, j, activation_first)
        neg = mtg_part(theta, omega, a_neg, cm, 1, j, activation_first)
    passive = passive_torque(theta, omega, cj[PASSIVE_LOW_GAIN, j], cj[PASSIVE_LOW_OFFSET, j], cj[PASSIVE_HIGH_GAIN, j],
                             cj[PASSIVE_HIGH_OFFSET, j], cj[PASSIVE_DAMPING, j]) if with_passive else 0.0
    return pos, neg, passive, joint_torque(pos[3], neg[3], passive)


# --------------------------------------------------------------------------------------------
# Eq. 9: activation dynamics, and its exact inverse (decision 11)
# --------------------------------------------------------------------------------------------


def activation_factor(a):
    """0.5 + 1.5 a, Eq. 9's activation-dependent factor of the time constants."""
    return 0.5 + 1.5 * a


def activation_rise(d, f, t_act):
    """Eq. 9's rising branch d / (t_act f) (1/s for d = u - a >= 0, f the activation factor)."""
    return d / (t_act * f)


def activation_fall(d, f, t_deact):
    """Eq. 9's falling branch d f / t_deact (1/s for d = u - a < 0)."""
    return d * f / t_deact


def activation_rate(u, a, t_act, t_deact):
    """da/dt of Eq. 9 in 1/s: (u - a) / (t_act (0.5 + 1.5 a)) if u >= a, else
    (u - a)(0.5 + 1.5 a) / t_deact; t_act, t_deact in s."""
    f = activation_factor(a)
    d = u - a
    return where(d >= 0.0, activation_rise(d, f, t_act), activation_fall(d, f, t_deact))


def activation_rate_limits(a, t_act, t_deact):
    """Eq. 9's rate limits at activation a, (f(0, a), f(1, a)) in 1/s: the fastest fall
    (excitation 0, falling branch) and the fastest rise (excitation 1, rising branch), so that
    u in [0, 1] if and only if f(0, a) <= da/dt <= f(1, a) (a in [0, 1]; a may be real or complex
    numpy, or CasADi symbols): -(0.5 + 1.5 a) a / t_deact and (1 - a) / (t_act (0.5 + 1.5 a))."""
    f = activation_factor(a)
    return activation_fall(0.0 - a, f, t_deact), activation_rise(1.0 - a, f, t_act)


def excitation_from_activation(a, a_dot, t_act, t_deact):
    """The excitation u giving da/dt = a_dot at activation a under Eq. 9 (its exact inverse):
    u = a + ȧ t_act (0.5 + 1.5 a) where ȧ >= 0, else a + ȧ t_deact / (0.5 + 1.5 a)."""
    f = activation_factor(a)
    return a + where(a_dot >= 0.0, a_dot * t_act * f, a_dot * t_deact / f)


# --------------------------------------------------------------------------------------------
# Backends
# --------------------------------------------------------------------------------------------

EQUATIONS = ("torque_angle", "torque_angle_derivative", "torque_velocity", "torque_velocity_derivative",
             "passive_torque", "passive_torque_dtheta", "passive_energy", "capacity", "mtg_torque", "joint_torque",
             "mtg_part", "mtg_joint_torque", "activation_factor", "activation_rise", "activation_fall", "activation_rate",
             "activation_rate_limits", "excitation_from_activation")
PRIMITIVES = ("maximum", "exp", "where")


def bind(primitives: Mapping[str, Any], wrap: Callable[[Callable[..., Any]], Any] | None = None) -> types.SimpleNamespace:
    """Every equation of :data:`EQUATIONS` re-created over ``primitives`` (a mapping with
    ``maximum``, ``exp`` and ``where``), as attributes of the namespace returned. ``wrap`` (e.g.
    ``numba.njit``) is applied to each rebound function; calls between equations go to the wrapped
    versions (they share one globals dict)."""
    missing = [name for name in PRIMITIVES if name not in primitives]
    if missing:
        raise ValueError(f"bind(): primitives {', '.join(missing)} missing")
    namespace = {**globals(), **primitives}
    bound = {}
    for name in EQUATIONS:
        f = globals()[name]
        g = types.FunctionType(f.__code__, namespace, f.__name__, f.__defaults__, f.__closure__)
        g.__doc__, g.__qualname__, g.__module__ = f.__doc__, f.__qualname__, f.__module__
        bound[name] = g if wrap is None else wrap(g)
    namespace.update(bound)
    return types.SimpleNamespace(**bound)


def casadi_primitives() -> dict[str, Any]:
    """The CasADi backend's primitives (casadi imported here: an optional dependency)."""
    import casadi

    return {"maximum": casadi.fmax, "exp": casadi.exp, "where": casadi.if_else}
