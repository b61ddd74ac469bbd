"""The subject whose body the model is scaled to: sex, age, height, mass, side, activity, skin temperature,
whether the model carries the upper body, and (optionally) segment scale factors measured on a static trial.

Units: age in years, height in m, mass in kg, skin temperature in degC, workouts in sessions per week.
Segment scale factors are dimensionless: a segment's geometry relative to the one its height gives
(``lbmsk calibrate --scale-segments`` measures them; :mod:`lbmsk.model.anthropometry` applies them).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lbmsk._deprecation import warn_renamed
from lbmsk.errors import SubjectError
from lbmsk.resources import parse_float, read_table, read_toml_table

SEXES = ("male", "female")
DOMINANT_SIDES = ("right", "left", "unknown")

# Physically impossible beyond these (error); the regressions are for adults, hence age >= 18.
AGE_BOUNDS_YR = (18.0, 120.0)
HEIGHT_BOUNDS_M = (0.5, 2.5)
MASS_BOUNDS_KG = (20.0, 350.0)
WORKOUT_BOUNDS_PER_WEEK = (0.0, 50.0)
SKIN_TEMP_BOUNDS_C = (0.0, 50.0)
# Eq. 6's temperature term is defined for 20-40 degC (beyond it the factor saturates).
SKIN_TEMP_VALID_C = (20.0, 40.0)

_ALIASES = {"m": "male", "f": "female", "r": "right", "l": "left", "": "unknown", "none": "unknown"}
FIELDS = ("sex", "age", "height", "mass", "dominant", "workouts_per_week", "skin_temperature", "upper_body",
          "segment_scale")
# The segments a scale factor can be given for; a limb segment's kind ("thigh") names both sides.
SCALED_SEGMENTS = ("pelvis", "thigh_r", "leg_r", "foot_r", "thigh_l", "leg_l", "foot_l")
# A measured segment this far from its height-scaled size is a marker or map fault, not anatomy.
SEGMENT_SCALE_BOUNDS = (0.5, 2.0)
_TRUE, _FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")
_FIELD_ALIASES = {"workouts": "workouts_per_week", "skin_temp": "skin_temperature", "dominant_side": "dominant"}


def reference_ranges(sex: str) -> dict[str, tuple[float, float]]:
    """Range of age, height and mass over the paper's reference subjects (Table 5) of one sex."""
    prefix = "M" if sex == "male" else "F"
    rows = read_table("strength.csv")
    ranges = {}
    for field, column in (("age", "age_yr"), ("height", "height_m"), ("mass", "mass_kg")):
        values = [parse_float(row, f"{prefix}_{column}", "strength.csv") for row in rows]
        ranges[field] = (min(values), max(values))
    return ranges


def _number(field: str, value: Any) -> float:
    if isinstance(value, bool):
        raise SubjectError(f"subject field '{field}' must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise SubjectError(f"subject field '{field}' must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise SubjectError(f"subject field '{field}' must be finite, got {value!r}")
    return number


def _check_bounds(field: str, value: float, bounds: tuple[float, float], unit: str) -> None:
    low, high = bounds
    if not low <= value <= high:
        raise SubjectError(f"subject field '{field}' = {value:g} {unit} is outside the possible range [{low:g}, {high:g}] {unit}")


def _segment_scale(value: Any) -> tuple[tuple[str, float], ...]:
    """The ``segment_scale`` field as sorted (segment, factor) pairs (hashable: the model cache keys on
    the subject), from a mapping or pairs; a kind ("thigh") sets both sides, a sided name wins over it."""
    if value is None:
        return ()
    if isinstance(value, Mapping):
        items = list(value.items())
    else:
        try:
            items = [tuple(pair) for pair in value]
        except TypeError:
            raise SubjectError(f"subject field 'segment_scale' must be a table of segment = factor, got {value!r}") from None
    out: dict[str, float] = {}
    sided: set[str] = set()
    for item in items:
        if len(item) != 2:
            raise SubjectError(f"subject field 'segment_scale' must be a table of segment = factor, got {item!r}")
        name, factor = str(item[0]).strip(), _number(f"segment_scale.{item[0]}", item[1])
        names = [name] if name in SCALED_SEGMENTS else [f"{name}_{s}" for s in ("r", "l")]
        if not set(names) <= set(SCALED_SEGMENTS):
            raise SubjectError(f"subject field 'segment_scale' has unknown segment '{name}' "
                               f"(expected one of {', '.join(SCALED_SEGMENTS)}, or thigh/leg/foot for both sides)")
        _check_bounds(f"segment_scale.{name}", factor, SEGMENT_SCALE_BOUNDS, "(ratio)")
        for segment in names:
            if segment in sided and len(names) == 2:
                continue  # the sided entry wins over the kind
            out[segment] = factor
        if len(names) == 1:
            sided.add(name)
    return tuple((k, out[k]) for k in SCALED_SEGMENTS if k in out and out[k] != 1.0)


def _flag(field: str, value: Any) -> bool:
    """A boolean field: a bool, or the words true/false, yes/no, on/off, 1/0 (for text sources)."""
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip().lower() in _TRUE + _FALSE:
        return value.strip().lower() in _TRUE
    raise SubjectError(f"subject field '{field}' must be true or false, got {value!r}")


@dataclasses.dataclass(frozen=True)
class Subject:
    """A subject. Impossible values raise :class:`SubjectError` naming the field; values outside
    the paper's reference subjects are listed by :meth:`reference_range_notes` and warned about
    (:class:`~lbmsk.errors.SubjectRangeWarning`) where the strength regression is evaluated, not here.

    ``upper_body``: False (default) gives the paper's model, 7 segments weighing 50.8 % (male) /
    54.8 % (female) of ``mass``; True adds the head, arms and trunk as one rigid body fixed to the
    pelvis (:mod:`lbmsk.model.upper_body`), so that the model weighs ``mass`` and measured ground
    reactions balance it. Subject file key: ``upper_body = true``. It changes the dynamics only, not
    the MTG strengths (Eq. 6 uses sex, age, height, mass, activity and temperature).
    """

    sex: str
    age: float  # years
    height: float  # m
    mass: float  # kg
    dominant: str = "unknown"  # "right", "left" or "unknown"
    workouts_per_week: float = 0.0  # sessions per week
    skin_temperature: float | None = None  # degC; None: no temperature factor (decision 9)
    upper_body: bool = False  # add the lumped head, arms and trunk to the pelvis
    # (segment, factor) pairs, e.g. (("thigh_r", 1.04),): geometry relative to the height-scaled segment
    segment_scale: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        sex = _ALIASES.get(str(self.sex).strip().lower(), str(self.sex).strip().lower())
        if sex not in SEXES:
            raise SubjectError(f"subject field 'sex' must be 'male' or 'female', got {self.sex!r}")
        dominant = str(self.dominant if self.dominant is not None else "unknown").strip().lower()
        dominant = _ALIASES.get(dominant, dominant)
        if dominant not in DOMINANT_SIDES:
            raise SubjectError(f"subject field 'dominant' must be 'right', 'left' or 'unknown', got {self.dominant!r}")
        age = _number("age", self.age)
        height = _number("height", self.height)
        mass = _number("mass", self.mass)
        workouts = _number("workouts_per_week", self.workouts_per_week)
        if height > 3.0 * HEIGHT_BOUNDS_M[1]:
            raise SubjectError(f"subject field 'height' = {height:g} looks like centimetres; give it in metres")
        _check_bounds("age", age, AGE_BOUNDS_YR, "yr")
        _check_bounds("height", height, HEIGHT_BOUNDS_M, "m")
        _check_bounds("mass", mass, MASS_BOUNDS_KG, "kg")
        _check_bounds("workouts_per_week", workouts, WORKOUT_BOUNDS_PER_WEEK, "sessions/week")
        skin = None
        if self.skin_temperature is not None:
            skin = _number("skin_temperature", self.skin_temperature)
            _check_bounds("skin_temperature", skin, SKIN_TEMP_BOUNDS_C, "degC")
        upper = _flag("upper_body", self.upper_body)
        scales = _segment_scale(self.segment_scale)
        for name, value in (("sex", sex), ("dominant", dominant), ("age", age), ("height", height),
                            ("mass", mass), ("workouts_per_week", workouts), ("skin_temperature", skin),
                            ("upper_body", upper), ("segment_scale", scales)):
            object.__setattr__(self, name, value)

    def reference_range_notes(self) -> tuple[str, ...]:
        """What of this subject lies outside the paper's reference subjects (Table 5's age, height
        and mass of its sex; Eq. 6's 20-40 degC skin temperature): one message each. Eq. 6's
        strength regression extrapolates there; :func:`lbmsk.muscle.parameters.mtg_parameters`, where
        the regression is evaluated, warns with them (:class:`~lbmsk.errors.SubjectRangeWarning`), a Subject alone does not."""
        notes = []
        for field, (low, high) in reference_ranges(self.sex).items():
            value = getattr(self, field)
            if not low <= value <= high:
                notes.append(f"subject field '{field}' = {value:g} is outside the paper's {self.sex} reference subjects "
                             f"[{low:g}, {high:g}]: the strength regression extrapolates")
        if self.skin_temperature is not None and not SKIN_TEMP_VALID_C[0] <= self.skin_temperature <= SKIN_TEMP_VALID_C[1]:
            notes.append(f"subject field 'skin_temperature' = {self.skin_temperature:g} degC is outside Eq. 6's 20-40 degC: "
                         "the temperature factor saturates")
        return tuple(notes)

    @property
    def is_male(self) -> bool:
        return self.sex == "male"

    def segment_factor(self, segment: str) -> float:
        """The scale factor of a segment ("pelvis", "thigh_r", ...): 1 unless ``segment_scale`` sets it."""
        return dict(self.segment_scale).get(segment, 1.0)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], source: str = "subject") -> Subject:
        """A subject from a mapping of field names (as in :data:`FIELDS`, or the CLI's short aliases)."""
        fields: dict[str, Any] = {}
        for key, value in values.items():
            name = _FIELD_ALIASES.get(key, key)
            if name != key:

                warn_renamed(key, name, source)
            if name not in FIELDS:
                raise SubjectError(f"{source}: unknown subject field '{key}' (expected one of {', '.join(FIELDS)})")
            fields[name] = value
        missing = [name for name in ("sex", "age", "height", "mass") if fields.get(name) is None]
        if missing:
            raise SubjectError(f"{source}: missing subject field '{missing[0]}'")
        try:
            return cls(**fields)
        except SubjectError as exc:
            raise SubjectError(f"{source}: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> Subject:
        """A subject from a TOML file: the fields at top level or in a ``[subject]`` table."""
        table = read_toml_table(path, "subject file", "subject", SubjectError)
        return cls.from_mapping(table, source=str(path))

    def to_dict(self) -> dict[str, Any]:
        """The fields by name; ``segment_scale`` as a {segment: factor} dict (JSON and TOML write it so)."""
        out = dataclasses.asdict(self)
        out["segment_scale"] = dict(self.segment_scale)
        return out

    def describe(self) -> str:
        """One line, for file headers and plot titles."""
        text = f"{self.sex}, {self.age:g} yr, {self.height:g} m, {self.mass:g} kg, dominant {self.dominant}, {self.workouts_per_week:g} workouts/week"
        if self.skin_temperature is not None:
            text += f", skin {self.skin_temperature:g} degC"
        if self.upper_body:
            text += ", with upper body"
        if self.segment_scale:
            text += ", segments scaled " + " ".join(f"{name} {factor:.4f}" for name, factor in self.segment_scale)
        return text

    def to_toml(self) -> str:
        lines = ["[subject]"]
        for key, value in self.to_dict().items():
            # upper_body = false is the default: omitted, so files of the paper's model stay as they were
            if value is None or (key == "upper_body" and not value) or key == "segment_scale":
                continue
            if isinstance(value, bool):
                lines.append(f"{key} = {'true' if value else 'false'}")
            elif isinstance(value, str):
                lines.append(f'{key} = "{value}"')
            else:
                lines.append(f"{key} = {value!r}")
        if self.segment_scale:
            lines += ["", "[subject.segment_scale]  # geometry relative to the height-scaled segment"]
            lines += [f"{name} = {factor!r}" for name, factor in self.segment_scale]
        return "\n".join(lines) + "\n"
