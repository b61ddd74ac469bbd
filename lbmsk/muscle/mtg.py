"""Muscle torque generators (MTGs): per-subject parameters (Eqs. 5-9) and vectorised torques.

Each of the 14 joint coordinates (:data:`lbmsk.model.coordinates.JOINT_NAMES`) has two active MTGs,
"+" (Table 4's "+" row, positive torque) and "-" (the "-" row, negative torque), and one passive
element (decisions 8 and 10). With lbmsk's mirrored left axes (decision 4) the Table 4/5 rows
apply to both sides unchanged; left and right differ only through the side factor of Eq. 6.

Array-shape convention
----------------------
* Joint quantities -- θ (rad), ω (rad/s), activations, joint torques (N·m) -- have shape
  ``(..., 14)``: any leading frame axes, then the 14 joint coordinates in model order.
* Per-MTG quantities have shape ``(2, ..., 14)``: a leading direction axis, index 0 the "+" MTG
  and index 1 the "-" MTG (unpack as ``pos, neg = torque_angle(params, theta)``).
* Parameters: ``(2, 14)`` per MTG, ``(14,)`` per joint, Python floats for the scalars.

Sign convention (decision 8): activations, τθ and τω are >= 0; τ0 is signed (τ0+ > 0, τ0- < 0),
so the capacity at full activation C± = τω± τθ± τ0± has the sign of its direction.

Every torque function allocates its result or writes into ``out=``; :func:`mtg_terms` with an
:class:`MTGBuffers` evaluates everything for many frames without allocating (see benchmarks/).

The equations (the intended forms of the parameter reconstruction's equations.md)::

    Eq. 4/12  τ = a+ C+ + a- C- + τp,              C± = τω±(ω) τθ±(θ) τ0±
    Eq. 5     τp = k1 exp(-k2 (θ - θmax-)) - k3 exp(k4 (θ - θmax+)) - c ω
    Eq. 6     τ0 = (β1 + β2 s + β3 age + β4 h + β5 m)(1 - μ/2 + μ d)(1 + ς w) f_T(T)
              f_T = 1 without a skin temperature, else 1 + ρ (10 + (20/π) arctan((T - 30) π / 20))
              (f_T is 1.108 / 1.300 / 1.492 at 20 / 30 / 40 degC: with a temperature given the model
              predicts about 1.3 x Table 5 at a normal skin temperature -- decision 9, verbatim)
    Eq. 7     τθ = max(0, p1 + p2 θ + p3 θ²)
    Eq. 8     v = +ω ("+") or -ω ("-"), the MTG's own shortening velocity, |ωmax| of its row:
              τω = 0                                                   v >= |ωmax|
                 = (|ωmax| - v) / (|ωmax| + Γ v)                       0 <= v < |ωmax|
                 = ((1-R)|ωmax| + S v R (Γ+1)) / ((1-R)|ωmax| + S v (Γ+1))   v < 0
    Eq. 9     da/dt = (u - a) / (t_act (0.5 + 1.5 a))   if u >= a,  (u - a)(0.5 + 1.5 a) / t_deact  else

Overrides
---------
Any parameter can be replaced with a mapping (or a TOML file, :func:`load_overrides`)::

    {"tau0": {"knee_angle_r:+": 250.0},      # one MTG (magnitude, N·m; the "-" sign is applied)
     "omega_max": {"KFE:-": 15.0},            # a DoF code selects both sides
     "poly": {"hip_flexion_l:+": [1.0, 0.0, -0.15]},
     "gamma": 3.5,                            # a bare value sets every entry
     "k1": {"hip_flexion_r": 3.0},            # per-joint parameters take no direction
     "t_act": 0.05}                           # scalars take a bare value

Keys are the field names of :class:`MTGParameters` (aliases: ``c`` = damping, ``Gamma`` = gamma,
``S`` = slope_s, ``R`` = asymptote_r) plus ``p1``/``p2``/``p3`` for single polynomial coefficients.
Selectors are ``"*"``, a DoF code (``KFE``), ``KFE:+``, a coordinate (``knee_angle_r``) or
``knee_angle_r:+``; a more specific selector wins whatever the order. Derived values follow their
inputs: overriding ``tau0_regression`` or a factor changes τ0, overriding ``t_act`` changes the
default ``t_deact``; an explicit ``tau0`` or ``t_deact`` replaces the final value. Everything set or
derived from a user value has provenance "user"; otherwise "paper" (src V/VG/D/F) or "estimate"
(src E/L). Unknown keys, selectors or bad values raise a one-line :class:`DataFileError`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from lbmsk.model.coordinates import BY_NAME, JOINT_DOFS, JOINT_NAMES
from lbmsk.errors import DataFileError, SubjectRangeWarning
from lbmsk.resources import constants, parse_float, read_table, read_toml_table
from lbmsk.model.subject import Subject


DIRECTIONS = ("+", "-")
DOF_CODES: tuple[str, ...] = tuple(d[0] for d in JOINT_DOFS)  # HFE HAA HIER KFE ADPF AEI AAA
N_JOINTS = len(JOINT_NAMES)  # 14
_N_DOF = len(DOF_CODES)  # 7
_SIGN = np.array([1.0, -1.0])  # direction sign of τ0 and of the shortening velocity (decision 8)

# Eq. 6's temperature term: a smooth (T - 20) saturating at 0 and 20 degC (reference 30 degC).
_TEMP_OFFSET_C, _TEMP_SPAN_C, _TEMP_CENTRE_C = 10.0, 20.0, 30.0

_PAPER_CODES = frozenset({"V", "VG", "D", "F"})
_ESTIMATE_CODES = frozenset({"E", "L"})


# --------------------------------------------------------------------------------------------
# Packaged tables
# --------------------------------------------------------------------------------------------


def _provenance_of(codes: str) -> str:
    """'paper', 'estimate' or 'missing' for a src code, or several joined by '+'."""
    parts = {c.strip().rstrip("!") for c in codes.split("+") if c.strip()}
    if "M" in parts or not parts:
        return "missing"
    if parts & _ESTIMATE_CODES:
        return "estimate"
    if parts <= _PAPER_CODES:
        return "paper"
    return "estimate"


def _join_codes(*codes: str) -> str:
    seen: list[str] = []
    for code in codes:
        for part in code.split("+"):
            if part and part not in seen:
                seen.append(part)
    return "+".join(seen)


@functools.cache
def _rows(table: str) -> dict[tuple[str, str], dict[str, str]]:
    """The (dof, direction) rows of joints.csv or strength.csv for the 7 joint DoFs."""
    column = "direction_sign" if table == "joints.csv" else "direction"
    rows = {(r["dof"], r[column].strip()): r for r in read_table(table) if r["dof"] in DOF_CODES}
    missing = [f"{d}{s}" for d in DOF_CODES for s in DIRECTIONS if (d, s) not in rows]
    if missing:
        raise DataFileError(f"data/{table}: no row for {', '.join(missing)}")
    return rows


@functools.cache
def _constant_src() -> dict[str, str]:
    return {row["name"]: row["src"].strip() for row in read_table("constants.csv")}


def _table_2x7(table: str, column: str) -> np.ndarray:
    rows = _rows(table)
    return np.array([[parse_float(rows[(d, s)], column, table) for d in DOF_CODES] for s in DIRECTIONS])


def _src_2x7(table: str, column: str) -> list[list[str]]:
    rows = _rows(table)
    return [[rows[(d, s)][column].strip() for d in DOF_CODES] for s in DIRECTIONS]


_BETA_COLUMNS = ("beta1_Nm", "beta2_Nm", "beta3_mean_Nm_per_yr", "beta4_mean_N", "beta5_mean_Nm_per_kg")


@functools.cache
def regression_coefficients() -> np.ndarray:
    """β1..β5 of Eq. 6 (best estimates of strength.csv), shape (5, 2, 7): (β, direction, DoF).

    Units: N·m, N·m, N·m/yr, N (N·m per m of height), N·m/kg. Read-only."""
    beta = np.stack([_table_2x7("strength.csv", c) for c in _BETA_COLUMNS])
    beta.flags.writeable = False
    return beta


def peak_torque_regression(male: Any, age: Any, height: Any, mass: Any) -> np.ndarray:
    """The linear part of Eq. 6, |τ0| = β1 + β2 s + β3 age + β4 h + β5 m, in N·m.

    ``male`` is s (1 male, 0 female; a bool or "male"/"female" works too), age in yr, height in m,
    mass in kg. Each argument is a scalar or an array broadcastable against (2, 7) -- (direction,
    DoF in :data:`DOF_CODES` order) -- so a (2, 7) array evaluates each Table 5 row at its own
    reference subject, and (..., 1, 1) arrays evaluate a batch. No subject checks (Table 5 has
    subjects younger than :class:`Subject` accepts)."""
    if isinstance(male, str):
        male = {"male": 1.0, "m": 1.0, "female": 0.0, "f": 0.0}[male.strip().lower()]
    b1, b2, b3, b4, b5 = regression_coefficients()
    s = np.asarray(male, dtype=float)
    return b1 + b2 * s + b3 * np.asarray(age, float) + b4 * np.asarray(height, float) + b5 * np.asarray(mass, float)


def side_factor(d: Any) -> Any:
    """Eq. 6 side factor 1 - μ/2 + μ d (d = 1 dominant limb, 0 the other, 0.5 unknown)."""
    mu = constants()["side_strength_mu"]
    return 1.0 - mu / 2.0 + mu * np.asarray(d, dtype=float)


def activity_factor(workouts_per_week: Any) -> Any:
    """Eq. 6 activity factor 1 + ς w (w workout sessions per week)."""
    return 1.0 + constants()["workout_gain_varsigma"] * np.asarray(workouts_per_week, dtype=float)


def temperature_factor(skin_temperature: float | None) -> float:
    """Eq. 6 temperature factor: 1 without a temperature (decision 9), else verbatim
    1 + ρ (10 + (20/π) arctan((T - 30) π / 20)), T in degC (1.300 at 30 degC)."""
    if skin_temperature is None:
        return 1.0
    rho = constants()["temperature_rho"]
    g = _TEMP_OFFSET_C + (_TEMP_SPAN_C / math.pi) * math.atan((skin_temperature - _TEMP_CENTRE_C) * math.pi / _TEMP_SPAN_C)
    return 1.0 + rho * g


def dominance(subject: Subject) -> np.ndarray:
    """d of Eq. 6 per joint coordinate, shape (14,): 1 on the dominant limb, 0 on the other,
    constants.csv's unknown_dominance_d (0.5) for unknown dominance."""
    if subject.dominant == "unknown":
        return np.full(N_JOINTS, constants()["unknown_dominance_d"])
    dominant = subject.dominant[0]  # "r" or "l"
    return np.array([1.0 if BY_NAME[name].side == dominant else 0.0 for name in JOINT_NAMES])


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------

MTG_FIELDS = ("tau0", "tau0_regression", "side_factor", "activity_factor", "temperature_factor",
              "omega_max", "gamma", "slope_s", "asymptote_r")
JOINT_FIELDS = ("k1", "k2", "k3", "k4", "damping", "theta_min", "theta_max")
SCALAR_FIELDS = ("t_act", "t_deact")
_POLY_KEYS = {"p1": 0, "p2": 1, "p3": 2}
_KEY_ALIASES = {"c": "damping", "Gamma": "gamma", "S": "slope_s", "R": "asymptote_r"}
OVERRIDE_KEYS = MTG_FIELDS + ("poly", "p1", "p2", "p3") + JOINT_FIELDS + SCALAR_FIELDS


class _Coefficients(NamedTuple):
    """Constants precomputed once per parameter set: per MTG (2, 14), per joint (14,)."""

    x_scale: np.ndarray  # sign / |ωmax|: ω -> normalised shortening velocity x = v / |ωmax|
    z_scale: np.ndarray  # sign S (Γ+1) / ((1-R) |ωmax|): ω -> z = S (Γ+1) x / (1-R), > 0 when eccentric
    gamma: np.ndarray
    r: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    p3: np.ndarray
    low_gain: np.ndarray  # -k2
    low_offset: np.ndarray  # k2 θmax- + ln k1: k1 exp(-k2 (θ - θmax-)) = exp(-k2 θ + low_offset)
    high_gain: np.ndarray  # k4
    high_offset: np.ndarray  # -k4 θmax+ + ln k3


@dataclasses.dataclass(frozen=True, eq=False)
class MTGParameters:
    """The MTG and passive parameters of one subject, both sides. Arrays are read-only.

    Per-MTG arrays are (2, 14): direction ("+", "-") x :data:`JOINT_NAMES`; per-joint arrays (14,).
    ``provenance`` maps ``"<param>:<coordinate>:<+|->"`` (per MTG), ``"<param>:<coordinate>"``
    (per joint) or ``"<param>"`` (scalars) to "paper", "estimate" or "user"; ``source`` maps the
    same keys to the raw src codes of the data files (joined by "+", "user" when overridden)."""

    tau0: np.ndarray  # N·m, signed: row 0 >= 0, row 1 <= 0 (decision 8)
    tau0_regression: np.ndarray  # N·m, |τ0| from the linear part of Eq. 6
    side_factor: np.ndarray  # 1 - μ/2 + μ d
    activity_factor: np.ndarray  # 1 + ς w
    temperature_factor: np.ndarray  # 1, or Eq. 6's skin-temperature factor
    omega_max: np.ndarray  # rad/s, |ωmax| of the row
    poly: np.ndarray  # (2, 14, 3): p1, p2, p3 of Eq. 7, θ in rad
    gamma: np.ndarray  # Γ of Eq. 8
    slope_s: np.ndarray  # S of Eq. 8
    asymptote_r: np.ndarray  # R of Eq. 8
    k1: np.ndarray  # N·m
    k2: np.ndarray  # 1/rad
    k3: np.ndarray  # N·m
    k4: np.ndarray  # 1/rad
    damping: np.ndarray  # N·m·s/rad (c of Eq. 5)
    theta_min: np.ndarray  # rad, θmax- (the "-" row of Table 4, subject's sex)
    theta_max: np.ndarray  # rad, θmax+ (the "+" row)
    t_act: float  # s
    t_deact: float  # s
    provenance: Mapping[str, str] = dataclasses.field(default_factory=dict)
    source: Mapping[str, str] = dataclasses.field(default_factory=dict)
    subject: Subject | None = None

    def __post_init__(self) -> None:
        shapes = {**{f: (2, N_JOINTS) for f in MTG_FIELDS}, "poly": (2, N_JOINTS, 3), **{f: (N_JOINTS,) for f in JOINT_FIELDS}}
        for field, shape in shapes.items():
            array = np.array(getattr(self, field), dtype=float)  # a private copy
            if array.shape != shape:
                raise ValueError(f"MTGParameters.{field} must have shape {shape}, got {array.shape}")
            array.flags.writeable = False  # the cached coefficients depend on it
            object.__setattr__(self, field, array)
        object.__setattr__(self, "provenance", dict(self.provenance))
        object.__setattr__(self, "source", dict(self.source))

    @functools.cached_property
    def _coef(self) -> _Coefficients:
        gamma, r = self.gamma, self.asymptote_r
        with np.errstate(divide="ignore"):  # k1 = 0 or k3 = 0 gives ln 0 = -inf, hence exp(...) = 0
            ln_k1, ln_k3 = np.log(self.k1), np.log(self.k3)
        return _Coefficients(
            x_scale=_SIGN[:, None] / self.omega_max,
            z_scale=_SIGN[:, None] * self.slope_s * (gamma + 1.0) / ((1.0 - r) * self.omega_max),
            gamma=gamma.copy(),
            r=r.copy(),
            p1=self.poly[..., 0].copy(),
            p2=self.poly[..., 1].copy(),
            p3=self.poly[..., 2].copy(),
            low_gain=-self.k2,
            low_offset=self.k2 * self.theta_min + ln_k1,
            high_gain=self.k4.copy(),
            high_offset=-self.k4 * self.theta_max + ln_k3,
        )

    def provenance_of(self, param: str, coordinate: str | None = None, direction: str | None = None) -> str:
        """Provenance code of one entry, e.g. ``provenance_of("tau0", "knee_angle_r", "+")``."""
        return self.provenance[":".join(p for p in (param, coordinate, direction) if p)]


# -- override parsing -------------------------------------------------------------------------


class _Override(NamedTuple):
    field: str  # a field of MTGParameters ("poly" for p1/p2/p3)
    rank: int  # selector specificity ("*" 0, DoF 2, coordinate 4, +1 with a direction): applied in this order
    mask: np.ndarray  # bool (2, 14) for per-MTG fields, (14,) per joint, () for scalars
    value: Any  # float, or a (3,) array for "poly", or (index, float) for p1/p2/p3
    label: str


_DOF_OF = {name: BY_NAME[name].dof for name in JOINT_NAMES}


def _selector_mask(selector: str, per_mtg: bool, where: str) -> tuple[int, np.ndarray]:
    text = str(selector).strip()
    target, _, direction = text.partition(":")
    target, direction = target.strip(), direction.strip()
    if direction and direction not in DIRECTIONS:
        raise DataFileError(f"{where}: bad direction in selector '{selector}' (expected ':+' or ':-')")
    if direction and not per_mtg:
        raise DataFileError(f"{where}: selector '{selector}' names a direction but this parameter is per joint")
    if target == "*":
        joints, rank = np.ones(N_JOINTS, bool), 0
    elif target in DOF_CODES:
        joints, rank = np.array([_DOF_OF[n] == target for n in JOINT_NAMES]), 2
    elif target in JOINT_NAMES:
        joints, rank = np.array([n == target for n in JOINT_NAMES]), 4
    else:
        raise DataFileError(
            f"{where}: unknown coordinate or DoF '{target}' (expected '*', a DoF code {'/'.join(DOF_CODES)} "
            "or a joint coordinate such as knee_angle_r)"
        )
    if not per_mtg:
        return rank, joints
    rows = np.array([direction in ("", s) for s in DIRECTIONS])
    return rank + (1 if direction else 0), rows[:, None] & joints[None, :]


def per_mtg_array(spec: Mapping[str, Any] | float, default: float, where: str) -> np.ndarray:
    """A (2, 14) array from a number or a mapping of selectors ("*", a DoF code, a coordinate,
    each optionally with ":+" or ":-", as in the overrides) to numbers; more specific wins."""
    values = np.full((2, N_JOINTS), float(default))
    items = spec.items() if isinstance(spec, Mapping) else [("*", spec)]
    ranked = []
    for selector, raw in items:
        rank, mask = _selector_mask(selector, True, f"{where}[{selector}]")
        ranked.append((rank, mask, _number(raw, f"{where}[{selector}]")))
    for _, mask, value in sorted(ranked, key=lambda item: item[0]):
        values[mask] = value
    return values


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise DataFileError(f"{where}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise DataFileError(f"{where}: expected a finite number, got {value!r}")
    return number


def _parse_overrides(overrides: Mapping[str, Any] | None, source: str) -> list[_Override]:
    if overrides is None:
        return []
    if not isinstance(overrides, Mapping):
        raise DataFileError(f"{source}: MTG overrides must be a mapping of parameter names, got {type(overrides).__name__}")
    unknown = [str(k) for k in overrides if _KEY_ALIASES.get(k, k) not in OVERRIDE_KEYS]
    if unknown:
        raise DataFileError(f"{source}: unknown MTG parameter(s) {', '.join(unknown)} (expected one of {', '.join(OVERRIDE_KEYS)})")
    parsed: list[_Override] = []
    for key, spec in overrides.items():
        name = _KEY_ALIASES.get(key, key)
        where = f"{source}: '{key}'"
        if name in SCALAR_FIELDS:
            parsed.append(_Override(name, 0, np.array(True), _number(spec, where), key))
            continue
        per_mtg = name not in JOINT_FIELDS
        items = spec.items() if isinstance(spec, Mapping) else [("*", spec)]
        for selector, raw in items:
            where_item = f"{where}[{selector}]"
            rank, mask = _selector_mask(selector, per_mtg, where_item)
            if name == "poly":
                if isinstance(raw, (str, bytes)) or not hasattr(raw, "__len__") or len(raw) != 3:
                    raise DataFileError(f"{where_item}: expected 3 coefficients [p1, p2, p3], got {raw!r}")
                value: Any = np.array([_number(v, where_item) for v in raw])
            elif name in _POLY_KEYS:
                value = (_POLY_KEYS[name], _number(raw, where_item))
            else:
                value = _number(raw, where_item)
            parsed.append(_Override("poly" if name in _POLY_KEYS else name, rank, mask, value, f"{key}[{selector}]"))
    return parsed


def load_overrides(path: str | Path) -> dict[str, Any]:
    """MTG overrides from a TOML file: the keys at top level or in an ``[mtg]`` table, e.g.::

        [mtg]
        gamma = 3.5
        t_act = 0.05
        [mtg.tau0]
        "knee_angle_r:+" = 250.0
        [mtg.k1]
        HFE = 3.0

    The result is checked (unknown keys or selectors raise :class:`DataFileError`) and can be
    passed to :func:`mtg_parameters`."""
    table = read_toml_table(path, "MTG override file", "mtg", DataFileError)
    _parse_overrides(table, str(path))  # fail early, naming the file
    return table


def _prov_keys(field: str, mask: np.ndarray) -> list[str]:
    if mask.ndim == 0:
        return [field]
    if mask.ndim == 1:
        return [f"{field}:{JOINT_NAMES[j]}" for j in np.flatnonzero(mask)]
    return [f"{field}:{JOINT_NAMES[j]}:{DIRECTIONS[i]}" for i, j in zip(*np.nonzero(mask))]


def _apply(values: dict[str, Any], parsed: list[_Override], provenance: dict[str, str], source: dict[str, str],
           fields: tuple[str, ...] | None) -> set[str]:
    """Apply the overrides of ``fields`` (all when None) in order of specificity; returns the
    provenance keys set by the user."""
    touched: set[str] = set()
    for item in sorted((o for o in parsed if fields is None or o.field in fields), key=lambda o: o.rank):
        field = item.field
        if field in SCALAR_FIELDS:
            values[field] = item.value
        elif field == "poly":
            if isinstance(item.value, tuple):
                index, number = item.value
                values["poly"][item.mask, index] = number
            else:
                values["poly"][item.mask] = item.value
        elif field == "tau0":
            # magnitudes as in Table 5; a "-" MTG may also be given already signed (decision 8)
            if np.any(item.mask[0]) and item.value < 0:
                raise DataFileError(f"overrides: '{item.label}': τ0 of a '+' MTG must be >= 0, got {item.value:g}")
            magnitude = abs(item.value)
            values["tau0"][item.mask] = np.broadcast_to(_SIGN[:, None] * magnitude, (2, N_JOINTS))[item.mask]
        else:
            values[field][item.mask] = item.value
        for key in _prov_keys(field, item.mask):
            provenance[key] = "user"
            source[key] = "user"
            touched.add(key)
    return touched


def _validate(values: Mapping[str, Any]) -> None:
    """Reject parameter values that make Eqs. 5-9 meaningless or singular."""
    checks = (
        ("omega_max", values["omega_max"] > 0, "must be > 0 rad/s"),
        ("gamma", values["gamma"] > 0, "must be > 0"),
        ("slope_s", values["slope_s"] > 0, "must be > 0"),
        ("asymptote_r", values["asymptote_r"] > 1, "must be > 1 (R <= 1 makes Eq. 8's eccentric branch singular or flat)"),
        ("side_factor", values["side_factor"] > 0, "must be > 0"),
        ("activity_factor", values["activity_factor"] > 0, "must be > 0"),
        ("temperature_factor", values["temperature_factor"] > 0, "must be > 0"),
        ("tau0_regression", values["tau0_regression"] >= 0, "must be >= 0 N·m"),
        ("tau0", values["tau0"] * _SIGN[:, None] >= 0, "must be >= 0 for '+' and <= 0 for '-' MTGs"),
        ("k1", values["k1"] >= 0, "must be >= 0 N·m"),
        ("k2", values["k2"] >= 0, "must be >= 0 1/rad"),
        ("k3", values["k3"] >= 0, "must be >= 0 N·m"),
        ("k4", values["k4"] >= 0, "must be >= 0 1/rad"),
        ("damping", values["damping"] >= 0, "must be >= 0 N·m·s/rad"),
        ("theta_min", values["theta_min"] < values["theta_max"], "must be < theta_max"),
        ("t_act", np.array(values["t_act"] > 0), "must be > 0 s"),
        ("t_deact", np.array(values["t_deact"] > 0), "must be > 0 s"),
    )
    for field, ok, message in checks:
        bad = ~np.asarray(ok)
        if bad.any():
            where = _prov_keys(field, bad)[0]
            raise DataFileError(f"MTG parameter {where} {message}")


def _tile(per_dof: np.ndarray, axis: int = -1) -> np.ndarray:
    """(…, 7) per DoF -> (…, 14) per coordinate: the same Table 4/5 rows on both sides (decision 4)."""
    return np.concatenate([per_dof, per_dof], axis=axis)


def mtg_parameters(subject: Subject, overrides: Mapping[str, Any] | None = None) -> MTGParameters:
    """The 28 active MTGs and 14 passive elements of ``subject`` (both sides), from the packaged
    tables (joints.csv, strength.csv, constants.csv, passive.csv), with ``overrides`` applied
    (see the module docstring for the format). Units: N·m, rad, rad/s, s."""
    parsed = _parse_overrides(overrides, "overrides")
    const, csrc = constants(), _constant_src()
    sex_col = "M" if subject.is_male else "F"
    ones = np.ones((2, N_JOINTS))
    age = subject.age
    values: dict[str, Any] = {
        "tau0_regression": _tile(peak_torque_regression(1.0 if subject.is_male else 0.0, age, subject.height, subject.mass)),
        "side_factor": ones * side_factor(dominance(subject))[None, :],
        "activity_factor": ones * activity_factor(subject.workouts_per_week),
        "temperature_factor": ones * temperature_factor(subject.skin_temperature),
        "omega_max": _tile(_table_2x7("joints.csv", "omega_max_abs_rad_s")),
        "poly": _tile(np.stack([_table_2x7("joints.csv", c) for c in ("p1", "p2", "p3")], axis=-1), axis=1),
        "gamma": ones * const["tv_shape_Gamma"],
        "slope_s": ones * const["tv_eccentric_slope_S"],
        "asymptote_r": ones * const["tv_eccentric_asymptote_R"],
    }
    theta = _table_2x7("joints.csv", f"theta_max_{sex_col}_rad")
    values["theta_max"], values["theta_min"] = _tile(theta[0]), _tile(theta[1])
    passive = {r["dof"]: r for r in read_table("passive.csv")}
    missing = [d for d in DOF_CODES if d not in passive]
    if missing:
        raise DataFileError(f"data/passive.csv: no row for {', '.join(missing)}")
    for field, column in (("k1", "k1_Nm"), ("k2", "k2_per_rad"), ("k3", "k3_Nm"), ("k4", "k4_per_rad"), ("damping", "c_Nms_per_rad")):
        values[field] = _tile(np.array([parse_float(passive[d], column, "passive.csv") for d in DOF_CODES]))
    values["t_act"] = const["t_act_base"] + const["t_act_per_year"] * age

    # Raw src codes, per entry.
    source: dict[str, str] = {}
    beta_src = [_src_2x7("strength.csv", f"src_beta{i}") for i in range(1, 6)]
    d_code = csrc["unknown_dominance_d"] if subject.dominant == "unknown" else "D"

    def every(code: str) -> list[list[str]]:  # one code for every (direction, DoF)
        return [[code] * _N_DOF for _ in DIRECTIONS]

    per_mtg_src: dict[str, list[list[str]]] = {
        "tau0_regression": [[_join_codes(*(b[i][k] for b in beta_src)) for k in range(_N_DOF)] for i in range(2)],
        "side_factor": every(_join_codes(csrc["side_strength_mu"], d_code)),
        "activity_factor": every(csrc["workout_gain_varsigma"]),
        "temperature_factor": every(csrc["temperature_rho"] if subject.skin_temperature is not None else "D"),
        "omega_max": _src_2x7("joints.csv", "src_omega"),
        "poly": _src_2x7("joints.csv", "src_poly"),
        "gamma": every(csrc["tv_shape_Gamma"]),
        "slope_s": every(csrc["tv_eccentric_slope_S"]),
        "asymptote_r": every(csrc["tv_eccentric_asymptote_R"]),
    }
    theta_src = _src_2x7("joints.csv", f"src_theta_{sex_col}")
    for j, name in enumerate(JOINT_NAMES):
        k = j % _N_DOF
        for i, direction in enumerate(DIRECTIONS):
            for field, codes in per_mtg_src.items():
                source[f"{field}:{name}:{direction}"] = codes[i][k]
            source[f"tau0:{name}:{direction}"] = _join_codes(*(source[f"{f}:{name}:{direction}"] for f in
                                                                ("tau0_regression", "side_factor", "activity_factor", "temperature_factor")))
        source[f"theta_max:{name}"] = theta_src[0][k]
        source[f"theta_min:{name}"] = theta_src[1][k]
        for field in ("k1", "k2", "k3", "k4", "damping"):
            source[f"{field}:{name}"] = passive[DOF_CODES[k]]["src"].strip()
    source["t_act"] = _join_codes(csrc["t_act_base"], csrc["t_act_per_year"])
    source["t_deact"] = _join_codes(source["t_act"], csrc["t_deact_ratio"])
    provenance = {key: _provenance_of(code) for key, code in source.items()}

    # Inputs first, then the derived τ0 and t_deact, then explicit overrides of those.
    inputs = tuple(f for f in MTG_FIELDS + ("poly",) + JOINT_FIELDS + SCALAR_FIELDS if f not in ("tau0", "t_deact"))
    regression = values["tau0_regression"]
    if np.any(regression < 0):  # a subject far outside Table 5's; a user value < 0 is an error instead
        bad = _prov_keys("tau0", regression < 0)
        warnings.warn(f"Eq. 6 gives a negative peak torque for {', '.join(k.split(':', 1)[1] for k in bad)} at this "
                      "subject (outside the regression's range): clipped to 0", SubjectRangeWarning, stacklevel=2)
        values["tau0_regression"] = np.maximum(regression, 0.0)
    touched = _apply(values, parsed, provenance, source, fields=inputs)
    regression = values["tau0_regression"]
    values["tau0"] = _SIGN[:, None] * regression * values["side_factor"] * values["activity_factor"] * values["temperature_factor"]
    for j, name in enumerate(JOINT_NAMES):
        for direction in DIRECTIONS:
            parts = [f"{f}:{name}:{direction}" for f in ("tau0_regression", "side_factor", "activity_factor", "temperature_factor")]
            if touched.intersection(parts):
                provenance[f"tau0:{name}:{direction}"] = source[f"tau0:{name}:{direction}"] = "user"
    values["t_deact"] = const["t_deact_ratio"] * values["t_act"]
    if "t_act" in touched:
        provenance["t_deact"] = source["t_deact"] = "user"
    _apply(values, parsed, provenance, source, fields=("tau0", "t_deact"))
    _validate(values)
    return MTGParameters(**values, provenance=provenance, source=source, subject=subject)


# --------------------------------------------------------------------------------------------
# Vectorised torque functions (no Python loop over frames)
# --------------------------------------------------------------------------------------------
# Each public function allocates its outputs, or writes into ``out`` when given. The kernels write
# in place: at 10^4 frames a fresh (2, N, 14) temporary costs more (page faults) than the arithmetic.


def _joint_array(x: Any, name: str) -> np.ndarray:
    array = np.asarray(x, dtype=float)
    if array.ndim == 0 or array.shape[-1] != N_JOINTS:
        raise ValueError(f"{name} must have shape (..., {N_JOINTS}), got {array.shape}")
    return array


def _per_mtg(p: np.ndarray, ndim: int) -> np.ndarray:
    """A (2, 14) parameter reshaped to (2, 1, ..., 1, 14) to broadcast against (..., 14) inputs."""
    return p.reshape((2,) + (1,) * (ndim - 1) + (N_JOINTS,))


def _out(out: np.ndarray | None, shape: tuple[int, ...], name: str) -> np.ndarray:
    if out is None:
        return np.empty(shape)
    if out.shape != shape or out.dtype != np.float64:
        raise ValueError(f"{name} must be a float64 array of shape {shape}, got {out.dtype} {out.shape}")
    return out


def _tau_theta_into(c: _Coefficients, theta: np.ndarray, out: np.ndarray) -> np.ndarray:
    n = out.ndim - 1
    np.multiply(_per_mtg(c.p3, n), theta, out=out)  # Horner: ((p3 θ + p2) θ + p1)
    out += _per_mtg(c.p2, n)
    out *= theta
    out += _per_mtg(c.p1, n)
    return np.maximum(out, 0.0, out=out)


def _tau_omega_into(c: _Coefficients, omega: np.ndarray, out: np.ndarray, s1: np.ndarray, s2: np.ndarray) -> np.ndarray:
    # Branch-free form: with x = v/|ωmax|, x+ = max(x, 0) and z = max(S (Γ+1) x / (1-R), 0) (> 0 only
    # when eccentric, as R > 1): τω = max(0, (1 - x+)/(1 + Γ x+)) * (1 + R z)/(1 + z). Each factor is 1
    # on the other branch; the second is Eq. 8's eccentric branch divided through by (1-R)|ωmax|.
    n = out.ndim - 1
    np.multiply(_per_mtg(c.x_scale, n), omega, out=out)
    np.maximum(out, 0.0, out=out)
    np.multiply(_per_mtg(c.gamma, n), out, out=s1)
    s1 += 1.0
    np.subtract(1.0, out, out=out)
    np.divide(out, s1, out=out)
    np.maximum(out, 0.0, out=out)  # v >= |ωmax|: 1 - x+ <= 0 over a positive denominator
    np.multiply(_per_mtg(c.z_scale, n), omega, out=s1)
    np.maximum(s1, 0.0, out=s1)
    np.multiply(_per_mtg(c.r, n), s1, out=s2)
    s2 += 1.0
    s1 += 1.0
    np.divide(s2, s1, out=s2)
    out *= s2
    return out


def _passive_into(params: MTGParameters, theta: np.ndarray, omega: np.ndarray, out: np.ndarray,
                  s1: np.ndarray) -> np.ndarray:
    c = params._coef
    np.multiply(theta, c.low_gain, out=out)  # k1 exp(-k2 (θ - θmax-)) as one exp(-k2 θ + offset)
    out += c.low_offset
    np.exp(out, out=out)
    np.multiply(theta, c.high_gain, out=s1)
    s1 += c.high_offset
    np.exp(s1, out=s1)
    out -= s1
    np.multiply(params.damping, omega, out=s1)
    out -= s1
    return out


def torque_angle(params: MTGParameters, theta: Any, out: np.ndarray | None = None) -> np.ndarray:
    """τθ± of Eq. 7, max(0, p1 + p2 θ + p3 θ²), dimensionless; θ (..., 14) rad -> (2, ..., 14)."""
    theta = _joint_array(theta, "theta")
    return _tau_theta_into(params._coef, theta, _out(out, (2,) + theta.shape, "out"))


def torque_velocity(params: MTGParameters, omega: Any, out: np.ndarray | None = None) -> np.ndarray:
    """τω± of Eq. 8 (intended form) in each MTG's shortening velocity v = ±ω, dimensionless;
    ω (..., 14) rad/s -> (2, ..., 14). 1 at ω = 0, 0 for v >= |ωmax|, -> R for fast eccentric v."""
    omega = _joint_array(omega, "omega")
    shape = (2,) + omega.shape
    return _tau_omega_into(params._coef, omega, _out(out, shape, "out"), np.empty(shape), np.empty(shape))


def passive_torque(params: MTGParameters, theta: Any, omega: Any, out: np.ndarray | None = None) -> np.ndarray:
    """τp of Eq. 5 in N·m: k1 exp(-k2 (θ - θmax-)) - k3 exp(k4 (θ - θmax+)) - c ω; (..., 14) -> (..., 14)."""
    theta = _joint_array(theta, "theta")
    omega = _joint_array(omega, "omega")
    shape = np.broadcast_shapes(theta.shape, omega.shape)
    return _passive_into(params, theta, omega, _out(out, shape, "out"), np.empty(shape))


def capacities(params: MTGParameters, theta: Any, omega: Any, out: np.ndarray | None = None) -> np.ndarray:
    """C± = τω±(ω) τθ±(θ) τ0± in N·m at full activation, (2, ..., 14): C+ >= 0, C- <= 0.
    The joint torque for activations a± in [0, 1] is a+ C+ + a- C- + τp (static optimisation)."""
    theta = _joint_array(theta, "theta")
    omega = _joint_array(omega, "omega")
    shape = (2,) + np.broadcast_shapes(theta.shape, omega.shape)
    cap = _out(out, shape, "out")
    s1, s2 = np.empty(shape), np.empty(shape)
    _tau_omega_into(params._coef, omega, cap, s1, s2)
    cap *= _tau_theta_into(params._coef, theta, s1)
    cap *= _per_mtg(params.tau0, len(shape) - 1)
    return cap


def joint_torque(params: MTGParameters, a_pos: Any, a_neg: Any, theta: Any, omega: Any) -> np.ndarray:
    """Eq. 4/12 joint torque a+ C+ + a- C- + τp in N·m, all arrays (..., 14) (activations in [0, 1])."""
    cap = capacities(params, theta, omega)
    cap[0] *= a_pos
    cap[1] *= a_neg
    out = passive_torque(params, theta, omega)
    out += cap[0]
    out += cap[1]
    return out


class MTGTerms(NamedTuple):
    """One evaluation over frames (...): per-MTG arrays (2, ..., 14), joint arrays (..., 14)."""

    tau_theta: np.ndarray  # τθ±, 1
    tau_omega: np.ndarray  # τω±, 1
    capacity: np.ndarray  # C± = τω± τθ± τ0±, N·m (signed)
    passive: np.ndarray  # τp, N·m
    mtg_torque: np.ndarray | None  # a± C±, N·m (when activations are given)
    joint_torque: np.ndarray | None  # a+ C+ + a- C- + τp, N·m (when activations are given)


class MTGBuffers:
    """Preallocated arrays for :func:`mtg_terms` over frames of shape ``frame_shape`` (θ and ω of
    shape frame_shape + (14,)). A call with ``out=buffers`` writes its results into these arrays and
    returns views of them, overwritten by the next such call: no allocation per call."""

    def __init__(self, frame_shape: tuple[int, ...]):
        self.frame_shape = tuple(frame_shape)
        mtg, joint = (2,) + self.frame_shape + (N_JOINTS,), self.frame_shape + (N_JOINTS,)
        self.tau_theta, self.tau_omega, self.capacity, self.mtg_torque = (np.empty(mtg) for _ in range(4))
        self.passive, self.joint_torque = np.empty(joint), np.empty(joint)
        self._scratch = (np.empty(mtg), np.empty(joint))


def mtg_terms(params: MTGParameters, theta: Any, omega: Any, activations: Any = None,
              out: MTGBuffers | None = None) -> MTGTerms:
    """τθ, τω, capacities C±, passive torques and -- given activations (2, ..., 14) -- the 28 MTG
    torques a± C± and the joint torques, in one vectorised pass. θ (rad) and ω (rad/s) have the
    same shape (..., 14). With ``out`` (an :class:`MTGBuffers` of that frame shape) nothing is
    allocated and the results are views of the buffers."""
    theta = _joint_array(theta, "theta")
    omega = _joint_array(omega, "omega")
    if theta.shape != omega.shape:
        raise ValueError(f"theta and omega must have the same shape, got {theta.shape} and {omega.shape}")
    frames = theta.shape[:-1]
    if out is None:
        out = MTGBuffers(frames)
    elif out.frame_shape != frames:
        raise ValueError(f"MTGBuffers for frames {out.frame_shape} cannot hold frames {frames}")
    c = params._coef
    scratch, scratch_joint = out._scratch
    _tau_theta_into(c, theta, out.tau_theta)
    _tau_omega_into(c, omega, out.tau_omega, out.capacity, scratch)  # capacity serves as scratch first
    np.multiply(out.tau_omega, out.tau_theta, out=out.capacity)
    out.capacity *= _per_mtg(params.tau0, theta.ndim)
    _passive_into(params, theta, omega, out.passive, scratch_joint)
    if activations is None:
        return MTGTerms(out.tau_theta, out.tau_omega, out.capacity, out.passive, None, None)
    np.multiply(activations, out.capacity, out=out.mtg_torque)
    np.add(out.mtg_torque[0], out.mtg_torque[1], out=out.joint_torque)
    out.joint_torque += out.passive
    return MTGTerms(out.tau_theta, out.tau_omega, out.capacity, out.passive, out.mtg_torque, out.joint_torque)


def optimum_angle(params: MTGParameters) -> np.ndarray:
    """The angle (rad) of maximum τθ within each joint's ROM [θmax-, θmax+], shape (2, 14)."""
    p1, p2, p3 = params.poly[..., 0], params.poly[..., 1], params.poly[..., 2]
    lo = np.broadcast_to(params.theta_min, p1.shape)
    hi = np.broadcast_to(params.theta_max, p1.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(p3 < 0, -p2 / (2.0 * np.where(p3 < 0, p3, -1.0)), lo)
    candidates = np.stack([lo, np.clip(vertex, lo, hi), hi])  # (3, 2, 14)
    value = p1 + p2 * candidates + p3 * candidates**2
    return np.take_along_axis(candidates, np.argmax(value, axis=0)[None], axis=0)[0]


# --------------------------------------------------------------------------------------------
# Activation dynamics (Eq. 9) and its inverse (decision 11)
# --------------------------------------------------------------------------------------------


def activation_rate(u: Any, a: Any, t_act: Any, t_deact: Any) -> np.ndarray:
    """da/dt of Eq. 9 in 1/s: (u - a) / (t_act (0.5 + 1.5 a)) if u >= a, else
    (u - a)(0.5 + 1.5 a) / t_deact. Arrays broadcast; t_act, t_deact in s."""
    u = np.asarray(u, dtype=float)
    a = np.asarray(a, dtype=float)
    f = 0.5 + 1.5 * a
    d = u - a
    return np.where(d >= 0.0, d / (np.asarray(t_act) * f), d * f / np.asarray(t_deact))


def excitation_from_activation(a: Any, a_dot: Any, t_act: Any, t_deact: Any) -> np.ndarray:
    """The excitation u that gives da/dt = ``a_dot`` at activation ``a`` under Eq. 9 (exact inverse,
    decision 11): u = a + ȧ t_act (0.5 + 1.5 a) where ȧ >= 0, else a + ȧ t_deact / (0.5 + 1.5 a).
    Not clipped: u outside [0, 1] means the activation history is infeasible, and is reported."""
    a = np.asarray(a, dtype=float)
    a_dot = np.asarray(a_dot, dtype=float)
    f = 0.5 + 1.5 * a
    return a + np.where(a_dot >= 0.0, a_dot * np.asarray(t_act) * f, a_dot * np.asarray(t_deact) / f)


# --------------------------------------------------------------------------------------------
# Thin convenience wrapper
# --------------------------------------------------------------------------------------------


class MTGModel:
    """The functions of this module bound to one :class:`MTGParameters` (same shapes and units)."""

    def __init__(self, params: MTGParameters):
        self.params = params
        self._buffers: MTGBuffers | None = None

    @classmethod
    def from_subject(cls, subject: Subject, overrides: Mapping[str, Any] | None = None) -> MTGModel:
        return cls(mtg_parameters(subject, overrides))

    def torque_angle(self, theta: Any) -> np.ndarray:
        return torque_angle(self.params, theta)

    def torque_velocity(self, omega: Any) -> np.ndarray:
        return torque_velocity(self.params, omega)

    def passive_torque(self, theta: Any, omega: Any) -> np.ndarray:
        return passive_torque(self.params, theta, omega)

    def capacities(self, theta: Any, omega: Any) -> np.ndarray:
        return capacities(self.params, theta, omega)

    def joint_torque(self, a_pos: Any, a_neg: Any, theta: Any, omega: Any) -> np.ndarray:
        return joint_torque(self.params, a_pos, a_neg, theta, omega)

    def terms(self, theta: Any, omega: Any, activations: Any = None, reuse: bool = False) -> MTGTerms:
        """:func:`mtg_terms`; with ``reuse`` the model's own buffers are used (no allocation, and the
        arrays returned are overwritten by the next ``reuse`` call)."""
        if not reuse:
            return mtg_terms(self.params, theta, omega, activations)
        frames = np.shape(theta)[:-1]
        if self._buffers is None or self._buffers.frame_shape != frames:
            self._buffers = MTGBuffers(frames)
        return mtg_terms(self.params, theta, omega, activations, out=self._buffers)

    def activation_rate(self, u: Any, a: Any) -> np.ndarray:
        return activation_rate(u, a, self.params.t_act, self.params.t_deact)

    def excitation_from_activation(self, a: Any, a_dot: Any) -> np.ndarray:
        return excitation_from_activation(a, a_dot, self.params.t_act, self.params.t_deact)
