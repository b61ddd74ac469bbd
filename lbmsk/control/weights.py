"""Eq. 15's weights: what the tracking cost charges for, per coordinate and per term.

The paper's cost (Eq. 15) is J = ∫ W1ᵀ(θ - θd)² + W2ᵀ(ω - ωd)² + W3ᵀ a² + W4ᵀ ȧ² dt and gives no
numbers. lbmsk writes each term over a scale, so that a weight of 1 means "this much error costs 1"
and the defaults read in units people think in::

    J = (1/T) ∫ Σ_i Wθ_i ((q_i - qd_i) / sθ_i)² + Σ_i Wω_i ((q̇_i - q̇d_i) / sω_i)²
              + Wa Σ_j a_j² + Wȧ Σ_j (ȧ_j sȧ)² + Wr Σ_p (r_p / sr_p)² [+ Wg Σ (Δf / sg)²] dt

* sθ = 1 degree (rotations) or 1 cm (pelvis translations); sω = 10 degree/s or 0.1 m/s;
* sȧ = 0.1 s (so that ȧ = 10 /s, the rise of a fully excited MTG from ~0.5 in ~50 ms, costs 1);
* sr = 1 % of body weight (N) for the three pelvis residual forces, 1 % of body weight times 1 m
  (N·m) for the three residual moments (the six pelvis residual actuators, not in the paper: its
  model has no contact, so measured ground reactions need them to close the pelvis's balance);
* with foot-floor contact and measured loads only: Δf the contact force minus the measured one
  per foot and component (N), sg = 2 % of body weight (``ground_reaction``, Wg; lbmsk.control.track);
* Wθ = 1, Wω = 0.01, Wa = 1 (the 28 activations summed), Wȧ = 0.01, Wr = 1, Wg = 1 by default: 1° of
  tracking error costs as much as a 1 % body-weight residual or a fully active MTG.

A TOML file (``lbmsk track --weights FILE.toml``) changes any of these::

    [weights]
    tracking = 1.0          # Wθ of every coordinate
    velocity = 0.01         # Wω of every coordinate
    activation = 1.0        # Wa
    activation_rate = 0.01  # Wȧ
    residual = 1.0          # Wr
    ground_reaction = 1.0   # Wg (with --contact and measured loads)
    [weights.coordinates]   # Wθ per coordinate (multiplies nothing: replaces the default)
    knee_angle_r = 2.0
    [weights.velocities]    # Wω per coordinate
    pelvis_tx = 0.0

Unknown fields and coordinates are a :class:`~lbmsk.errors.DataFileError` naming the file and the
field (exit 2).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk import _validate
from lbmsk.errors import DataFileError
from lbmsk.model.coordinates import COORDINATE_NAMES, COORDINATES, N_COORDINATES

ANGLE_SCALE_RAD = math.radians(1.0)  # sθ of a rotation
TRANSLATION_SCALE_M = 0.01  # sθ of a pelvis translation
ANGULAR_VELOCITY_SCALE = math.radians(10.0)  # sω, rad/s
LINEAR_VELOCITY_SCALE = 0.1  # sω, m/s
ACTIVATION_RATE_SCALE_S = 0.1  # sȧ
RESIDUAL_SCALE_BW = 0.01  # sr: this share of body weight (N, or N·m per m of lever)
GROUND_REACTION_SCALE_BW = 0.02  # sg: contact force minus measured, this share of body weight (N)

SCALAR_FIELDS = ("tracking", "velocity", "activation", "activation_rate", "residual", "ground_reaction")
TABLE_FIELDS = ("coordinates", "velocities")


def coordinate_scales() -> np.ndarray:
    """sθ (20,): rad for rotations, m for translations (the error that costs one unit)."""
    return np.array([TRANSLATION_SCALE_M if c.translational else ANGLE_SCALE_RAD for c in COORDINATES])


def velocity_scales() -> np.ndarray:
    """sω (20,): rad/s for rotations, m/s for translations."""
    return np.array([LINEAR_VELOCITY_SCALE if c.translational else ANGULAR_VELOCITY_SCALE for c in COORDINATES])


def residual_scales(body_weight_n: float) -> np.ndarray:
    """sr (6,): 1 % of body weight in N (pelvis forces) and N·m (moments, a 1 m lever)."""
    return np.full(6, RESIDUAL_SCALE_BW * float(body_weight_n))


@dataclasses.dataclass(frozen=True)
class TrackingWeights:
    """The weights of Eq. 15 (module doc for the scales): ``tracking`` Wθ and ``velocity`` Wω, each
    a number for every coordinate or a (20,) array in coordinate order; ``activation`` Wa,
    ``activation_rate`` Wȧ, ``residual`` Wr and ``ground_reaction`` Wg numbers. All must be finite and >= 0."""

    tracking: Any = 1.0
    velocity: Any = 0.01
    activation: float = 1.0
    activation_rate: float = 0.01
    residual: float = 1.0
    ground_reaction: float = 1.0

    def __post_init__(self) -> None:
        for name in ("tracking", "velocity"):
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (N_COORDINATES,)).copy()
            object.__setattr__(self, name, _validate.weights(value, f"weights.{name}", COORDINATE_NAMES))
        for name in ("activation", "activation_rate", "residual", "ground_reaction"):
            object.__setattr__(self, name, _validate.weight(getattr(self, name), f"weights.{name}"))

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], source: str = "weights") -> TrackingWeights:
        """From a ``[weights]`` table (module doc); errors name ``source`` and the field."""
        unknown = [key for key in table if key not in SCALAR_FIELDS + TABLE_FIELDS]
        if unknown:
            raise DataFileError(f"{source}: unknown field '{unknown[0]}' (fields: {', '.join(SCALAR_FIELDS + TABLE_FIELDS)})")
        values: dict[str, Any] = {}
        for key in SCALAR_FIELDS:
            if key in table:
                values[key] = _number(table[key], source, key)
        for key, field in (("coordinates", "tracking"), ("velocities", "velocity")):
            if key not in table:
                continue
            per = table[key]
            if not isinstance(per, Mapping):
                raise DataFileError(f"{source}: '{key}' must be a table of coordinate = weight")
            array = np.full(N_COORDINATES, float(values.get(field, getattr(cls, field))))
            for name, weight in per.items():
                if name not in COORDINATE_NAMES:
                    raise DataFileError(f"{source}: {key}: unknown coordinate '{name}' (coordinates: {', '.join(COORDINATE_NAMES)})")
                array[COORDINATE_NAMES.index(name)] = _number(weight, source, f"{key}.{name}")
            values[field] = array
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """The weights as written to summary.json (per-coordinate tables)."""
        return {"tracking": dict(zip(COORDINATE_NAMES, map(float, self.tracking))),
                "velocity": dict(zip(COORDINATE_NAMES, map(float, self.velocity))),
                "activation": self.activation, "activation_rate": self.activation_rate, "residual": self.residual,
                "ground_reaction": self.ground_reaction}


def _number(value: Any, source: str, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and 0.0 <= value <= _validate.MAX_WEIGHT):
        raise DataFileError(f"{source}: '{field}' must be a finite number from 0 to {_validate.MAX_WEIGHT:g}, got {value!r}")
    return float(value)


def weights_from_toml(path: str | Path) -> TrackingWeights:
    """The weights of a TOML file's ``[weights]`` table (or its top level); one-line
    :class:`~lbmsk.errors.DataFileError` naming the file and field for anything unusable."""
    # deferred for start-up: lbmsk.resources 8 ms
    from lbmsk.resources import read_toml_table

    table = read_toml_table(path, "weights file", "weights", DataFileError)
    if not table:  # an empty file or [weights] table: refused, not silently the defaults
        raise DataFileError(f"{path}: holds no weights (give a [weights] table with {', '.join(SCALAR_FIELDS + TABLE_FIELDS)}; "
                            "leave --weights out for the defaults)")
    return TrackingWeights.from_mapping(table, str(path))
