"""Overrides of the MTG parameters: selectors, parsing and TOML files.

Any parameter can be replaced with a mapping (or a TOML file, :func:`load_overrides`)::

    {"tau0": {"knee_angle_r:+": 250.0},      # one MTG (magnitude, N·m; the "-" sign is applied)
     "omega_max": {"KFE:-": 15.0},            # a DoF code selects both sides
     "poly": {"hip_flexion_l:+": [1.0, 0.0, -0.15]},
     "gamma": 3.5,                            # a bare value sets every entry
     "k1": {"hip_flexion_r": 3.0},            # per-joint parameters take no direction
     "t_act": 0.05}                           # scalars take a bare value

Keys are the field names of :class:`lbmsk.muscle.parameters.MTGParameters` (aliases: ``c`` =
damping, ``Gamma`` = gamma, ``S`` = slope_s, ``R`` = asymptote_r) plus ``p1``/``p2``/``p3`` for
single polynomial coefficients. Selectors are ``"*"``, a DoF code (``KFE``), ``KFE:+``, a coordinate
(``knee_angle_r``) or ``knee_angle_r:+``; a more specific selector wins whatever the order. Derived
values follow their inputs: overriding ``tau0_regression`` or a factor changes τ0, overriding
``t_act`` changes the default ``t_deact``; an explicit ``tau0`` or ``t_deact`` replaces the final
value. Everything set or derived from a user value has provenance "user"; otherwise "paper" (src
V/VG/D/F) or "estimate" (src E/L). Unknown keys, selectors or bad values raise a one-line
:class:`DataFileError`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from lbmsk.conventions import DIRECTIONS
from lbmsk.errors import DataFileError
from lbmsk.model.coordinates import BY_NAME, JOINT_NAMES
from lbmsk.muscle.fields import (
    DOF_CODES,
    JOINT_FIELDS,
    MTG_FIELDS,
    N_JOINTS,
    SCALAR_FIELDS,
    SIGN,
    provenance_keys,
)
from lbmsk.resources import read_toml_table

_POLY_KEYS = {"p1": 0, "p2": 1, "p3": 2}
_KEY_ALIASES = {"c": "damping", "Gamma": "gamma", "S": "slope_s", "R": "asymptote_r"}
OVERRIDE_KEYS = MTG_FIELDS + ("poly", "p1", "p2", "p3") + JOINT_FIELDS + SCALAR_FIELDS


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


def parse_overrides(overrides: Mapping[str, Any] | None, source: str) -> list[_Override]:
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
    passed to :func:`lbmsk.muscle.parameters.mtg_parameters`."""
    table = read_toml_table(path, "MTG override file", "mtg", DataFileError)
    parse_overrides(table, str(path))  # fail early, naming the file
    return table



def apply_overrides(values: dict[str, Any], parsed: list[_Override], provenance: dict[str, str], source: dict[str, str],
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
            values["tau0"][item.mask] = np.broadcast_to(SIGN[:, None] * magnitude, (2, N_JOINTS))[item.mask]
        else:
            values[field][item.mask] = item.value
        for key in provenance_keys(field, item.mask):
            provenance[key] = "user"
            source[key] = "user"
            touched.add(key)
    return touched

