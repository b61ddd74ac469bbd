"""Per-subject MTG parameters: the packaged tables, :class:`MTGParameters` and Eq. 6.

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

Eq. 6 (the peak torque, per subject)::

    τ0 = (β1 + β2 s + β3 age + β4 h + β5 m)(1 - μ/2 + μ d)(1 + ς w) f_T(T)
    f_T = 1 without a skin temperature, else 1 + ρ (10 + (20/π) arctan((T - 30) π / 20))
    (f_T is 1.108 / 1.300 / 1.492 at 20 / 30 / 40 degC: with a temperature given the model
    predicts about 1.3 x Table 5 at a normal skin temperature -- decision 9, verbatim)

The per-frame equations (Eqs. 5, 7-9, 12) are in :mod:`lbmsk.muscle.equations`, their vectorised
numpy API in :mod:`lbmsk.muscle.torques` and :mod:`lbmsk.muscle.activation`; overrides of any
parameter in :mod:`lbmsk.muscle.overrides`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from lbmsk.conventions import DIRECTIONS
from lbmsk.errors import DataFileError, SubjectRangeWarning
from lbmsk.model.coordinates import BY_NAME, JOINT_NAMES
from lbmsk.model.subject import Subject
from lbmsk.muscle import equations as E
from lbmsk.muscle.fields import (
    DOF_CODES,
    JOINT_FIELDS,
    MTG_FIELDS,
    N_DOF,
    N_JOINTS,
    SCALAR_FIELDS,
    SIGN,
    provenance_keys,
)
from lbmsk.resources import constants, parse_float, read_table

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


def peak_torque(regression: Any, side: Any, activity: Any, temperature: Any) -> np.ndarray:
    """Eq. 6's τ0 in N·m, signed per direction (decision 8), (2, 14): ± |τ0 regression| x side
    factor x activity factor x temperature factor, each broadcastable against (2, 14)."""
    return SIGN[:, None] * regression * side * activity * temperature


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



class Coefficients(NamedTuple):
    """Constants of the per-frame equations, computed once per parameter set (lbmsk.muscle.equations).

    ``per_mtg`` (8, 2, 14): τ0 (N·m), p1, p2, p3 (Eq. 7), x_scale, Γ, z_scale, R (Eq. 8, scales in
    s/rad); ``per_joint`` (5, 14): low_gain, low_offset, high_gain, high_offset (Eq. 5's
    exponents) and c (N·m·s/rad). The rows are named once, in :mod:`lbmsk.muscle.equations`
    (``E.TAU0``, ``E.ANGLE``, ``E.VELOCITY``, ``E.PASSIVE``, ...). Both C-contiguous and
    read-only (the compiled kernels take them as they are)."""

    per_mtg: np.ndarray
    per_joint: np.ndarray

    @property
    def tau0(self) -> np.ndarray:
        """τ0± (2, 14), N·m, signed: the peak torques."""
        return self.per_mtg[E.TAU0]

    @property
    def angle(self) -> tuple[np.ndarray, ...]:
        """(p1, p2, p3), the arguments of equations.torque_angle after θ."""
        return tuple(self.per_mtg[E.ANGLE])

    @property
    def velocity(self) -> tuple[np.ndarray, ...]:
        """(x_scale, Γ, z_scale, R), the arguments of equations.torque_velocity after ω."""
        return tuple(self.per_mtg[E.VELOCITY])

    @property
    def passive(self) -> tuple[np.ndarray, ...]:
        """(low_gain, low_offset, high_gain, high_offset, c), the arguments of equations.passive_torque after θ, ω."""
        return tuple(self.per_joint[E.PASSIVE])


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
    def coefficients(self) -> Coefficients:
        """The per-frame equations' constants (:class:`Coefficients`), computed once."""
        x_scale, z_scale = E.velocity_scales(SIGN[:, None], self.omega_max, self.gamma, self.slope_s, self.asymptote_r)
        per_mtg = np.empty((E.N_PER_MTG, 2, N_JOINTS))
        per_mtg[E.TAU0] = self.tau0
        per_mtg[E.ANGLE_P1], per_mtg[E.ANGLE_P2], per_mtg[E.ANGLE_P3] = np.moveaxis(self.poly, -1, 0)
        per_mtg[E.VELOCITY_X_SCALE], per_mtg[E.VELOCITY_GAMMA] = x_scale, self.gamma
        per_mtg[E.VELOCITY_Z_SCALE], per_mtg[E.VELOCITY_R] = z_scale, self.asymptote_r
        per_joint = np.empty((E.N_PER_JOINT, N_JOINTS))
        (per_joint[E.PASSIVE_LOW_GAIN], per_joint[E.PASSIVE_LOW_OFFSET], per_joint[E.PASSIVE_HIGH_GAIN],
         per_joint[E.PASSIVE_HIGH_OFFSET]) = E.passive_exponents(self.k1, self.k2, self.k3, self.k4, self.theta_min,
                                                                  self.theta_max)
        per_joint[E.PASSIVE_DAMPING] = self.damping
        for array in (per_mtg, per_joint):
            array.flags.writeable = False
        return Coefficients(per_mtg, per_joint)


    def provenance_of(self, param: str, coordinate: str | None = None, direction: str | None = None) -> str:
        """Provenance code of one entry, e.g. ``provenance_of("tau0", "knee_angle_r", "+")``."""
        return self.provenance[":".join(p for p in (param, coordinate, direction) if p)]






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
        ("tau0", values["tau0"] * SIGN[:, None] >= 0, "must be >= 0 for '+' and <= 0 for '-' MTGs"),
        ("k1", values["k1"] >= 0, "must be >= 0 N·m"),
        ("k2", values["k2"] >= 0, "must be >= 0 1/rad"),
        ("k3", values["k3"] >= 0, "must be >= 0 N·m"),
        ("k4", values["k4"] >= 0, "must be >= 0 1/rad"),
        ("damping", values["damping"] >= 0, "must be >= 0 N·m·s/rad"),
        ("theta_min", values["theta_min"] < values["theta_max"], "must be < theta_max"),
        # 1 ms - 1 s: outside it is not a muscle's activation (15 for 0.015 is ms given for s)
        ("t_act", np.array(1e-3 <= values["t_act"] <= 1.0), f"= {values['t_act']:g} s must be from 0.001 to 1 s"),
        ("t_deact", np.array(1e-3 <= values["t_deact"] <= 1.0), f"= {values['t_deact']:g} s must be from 0.001 to 1 s"),
        ("t_deact", np.array(values["t_deact"] >= values["t_act"]),
         f"= {values['t_deact']:g} s is shorter than t_act = {values['t_act']:g} s: swapped? (muscles deactivate more slowly)"),
    )
    for field, ok, message in checks:
        bad = ~np.asarray(ok)
        if bad.any():
            where = provenance_keys(field, bad)[0]
            raise DataFileError(f"MTG parameter {where} {message}")


def _tile(per_dof: np.ndarray, axis: int = -1) -> np.ndarray:
    """(…, 7) per DoF -> (…, 14) per coordinate: the same Table 4/5 rows on both sides (decision 4)."""
    return np.concatenate([per_dof, per_dof], axis=axis)


def mtg_parameters(subject: Subject, overrides: Mapping[str, Any] | None = None) -> MTGParameters:
    """The 28 active MTGs and 14 passive elements of ``subject`` (both sides), from the packaged
    tables (joints.csv, strength.csv, constants.csv, passive.csv), with ``overrides`` applied
    (see the module docstring for the format). Units: N·m, rad, rad/s, s. A subject outside the
    paper's reference subjects warns here (:meth:`Subject.reference_range_notes`, one
    :class:`~lbmsk.errors.SubjectRangeWarning` each): Eq. 6 extrapolates."""
    # deferred for start-up: lbmsk.muscle.overrides 2 ms
    from lbmsk.muscle.overrides import apply_overrides, parse_overrides

    parsed = parse_overrides(overrides, "overrides")
    for note in subject.reference_range_notes():  # here, where Eq. 6 is evaluated: not for every Subject made
        warnings.warn(note, SubjectRangeWarning, stacklevel=2)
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
        return [[code] * N_DOF for _ in DIRECTIONS]

    per_mtg_src: dict[str, list[list[str]]] = {
        "tau0_regression": [[_join_codes(*(b[i][k] for b in beta_src)) for k in range(N_DOF)] for i in range(2)],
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
        k = j % N_DOF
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
        bad = provenance_keys("tau0", regression < 0)
        warnings.warn(f"Eq. 6 gives a negative peak torque for {', '.join(k.split(':', 1)[1] for k in bad)} at this "
                      "subject (outside the regression's range): clipped to 0", SubjectRangeWarning, stacklevel=2)
        values["tau0_regression"] = np.maximum(regression, 0.0)
    touched = apply_overrides(values, parsed, provenance, source, fields=inputs)
    regression = values["tau0_regression"]
    values["tau0"] = peak_torque(regression, values["side_factor"], values["activity_factor"], values["temperature_factor"])
    for name in JOINT_NAMES:
        for direction in DIRECTIONS:
            parts = [f"{f}:{name}:{direction}" for f in ("tau0_regression", "side_factor", "activity_factor", "temperature_factor")]
            if touched.intersection(parts):
                provenance[f"tau0:{name}:{direction}"] = source[f"tau0:{name}:{direction}"] = "user"
    values["t_deact"] = const["t_deact_ratio"] * values["t_act"]
    if "t_act" in touched:
        provenance["t_deact"] = source["t_deact"] = "user"
    apply_overrides(values, parsed, provenance, source, fields=("tau0", "t_deact"))
    _validate(values)
    return MTGParameters(**values, provenance=provenance, source=source, subject=subject)

