"""The model's 20 generalized coordinates: names, order, joints, DoF codes and axes (decision 12).

The order is the Pinocchio q/v order and the column order of every output:
6 pelvis coordinates, then the right limb, then the left limb. All joints are 1-DoF, so q and v
indices coincide.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from lbmsk.errors import CoordinateMappingError

SIDES = ("r", "l")

# DoF code -> (coordinate stem, joint, rotation axis of the RIGHT limb in the parent's frame).
# Axis signs follow decision 4: each coordinate is positive in the anatomical direction of
# Table 4's "+" row (AEI turns about -X so that + is eversion on the right).
JOINT_DOFS: tuple[tuple[str, str, str, tuple[float, float, float]], ...] = (
    ("HFE", "hip_flexion", "hip", (0.0, 0.0, 1.0)),
    ("HAA", "hip_adduction", "hip", (1.0, 0.0, 0.0)),
    ("HIER", "hip_rotation", "hip", (0.0, 1.0, 0.0)),
    ("KFE", "knee_angle", "knee", (0.0, 0.0, 1.0)),
    ("ADPF", "ankle_angle", "ankle", (0.0, 0.0, 1.0)),
    ("AEI", "ankle_eversion", "ankle", (-1.0, 0.0, 0.0)),
    ("AAA", "ankle_adduction", "ankle", (0.0, 1.0, 0.0)),
)

# Pelvis: translations along ground X, Y, Z, then body-fixed rotations about Z, X, Y (decision 2).
PELVIS_DOFS: tuple[tuple[str, str, str, tuple[float, float, float]], ...] = (
    ("TX", "pelvis_tx", "translation", (1.0, 0.0, 0.0)),
    ("TY", "pelvis_ty", "translation", (0.0, 1.0, 0.0)),
    ("TZ", "pelvis_tz", "translation", (0.0, 0.0, 1.0)),
    ("RZ", "pelvis_tilt", "rotation", (0.0, 0.0, 1.0)),
    ("RX", "pelvis_list", "rotation", (1.0, 0.0, 0.0)),
    ("RY", "pelvis_rotation", "rotation", (0.0, 1.0, 0.0)),
)

# Mirror of the right limb (Eq. 1): positions p_L = R_R2L p_R, inertias I_L = R_R2L I_R R_R2L, with
# R_R2L = diag(R_R2L_DIAGONAL). The numpy matrix R_R2L is built on first use (module __getattr__), so
# that this module, and ``lbmsk info`` through it, loads without numpy.
R_R2L_DIAGONAL = (1.0, 1.0, -1.0)
_SIDE_DIAGONAL = {"r": (1.0, 1.0, 1.0), "l": R_R2L_DIAGONAL}


def mirrored(point: tuple[float, float, float] | Any, side: str) -> tuple[float, float, float]:
    """A right-limb point (m, 3 floats) on limb ``side`` (Eq. 1): R_R2L p for "l", p for "r", as pure
    Python floats. The leading 0.0 + makes each component bit-identical to the matrix product
    (``np.eye(3) @ p`` or ``R_R2L @ p``), which turns -0.0 into 0.0."""
    return tuple(0.0 + d * float(v) for d, v in zip(_SIDE_DIAGONAL[side], point))  # type: ignore[return-value]


def __getattr__(name: str) -> Any:
    if name == "R_R2L":
        import numpy as np

        matrix = np.diag(R_R2L_DIAGONAL)
        globals()["R_R2L"] = matrix  # built once
        return matrix
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclasses.dataclass(frozen=True)
class Coordinate:
    """One generalized coordinate of the model."""

    name: str  # e.g. "knee_angle_r"
    index: int  # index in q and v
    dof: str  # "TX".."RY" for the pelvis, "HFE".."AAA" for the joints
    joint: str  # "pelvis", "hip", "knee" or "ankle"
    side: str | None  # "r", "l", or None for the pelvis
    translational: bool  # True for pelvis_tx/ty/tz (m), False for rotations (rad)
    axis: tuple[float, float, float]  # unit axis in the parent frame (right-hand rule)

    @property
    def unit(self) -> str:
        return "m" if self.translational else "rad"

    @property
    def generalized_force_unit(self) -> str:
        return "N" if self.translational else "N*m"


def mirror_axis(axis_right: tuple[float, float, float]) -> tuple[float, float, float]:
    """Left-limb axis a_L = -R_R2L a_R (decision 4): X and Y flip, Z stays."""
    x, y, z = axis_right
    return (-x + 0.0, -y + 0.0, z)


def _build() -> tuple[Coordinate, ...]:
    coords: list[Coordinate] = []
    for dof, name, kind, axis in PELVIS_DOFS:
        coords.append(Coordinate(name, len(coords), dof, "pelvis", None, kind == "translation", axis))
    for side in SIDES:
        for dof, stem, joint, axis in JOINT_DOFS:
            side_axis = axis if side == "r" else mirror_axis(axis)
            coords.append(Coordinate(f"{stem}_{side}", len(coords), dof, joint, side, False, side_axis))
    return tuple(coords)


COORDINATES: tuple[Coordinate, ...] = _build()
COORDINATE_NAMES: tuple[str, ...] = tuple(c.name for c in COORDINATES)
N_COORDINATES = len(COORDINATES)  # 20
PELVIS_NAMES: tuple[str, ...] = COORDINATE_NAMES[:6]
JOINT_NAMES: tuple[str, ...] = COORDINATE_NAMES[6:]  # the 14 actuated joint coordinates
N_JOINT_COORDINATES = len(JOINT_NAMES)  # 14
JOINT_SLICE = slice(6, N_COORDINATES)  # q[..., JOINT_SLICE] are the 14 joint coordinates
BY_NAME: dict[str, Coordinate] = {c.name: c for c in COORDINATES}

LOCK_ALIASES: dict[str, tuple[str, ...]] = {"pelvis": PELVIS_NAMES}  # names that stand for several coordinates


def locked_coordinates(spec: str | None, argument: str = "locked") -> list[str]:
    """The coordinates a lock list names, in the given order without repeats: comma-separated
    coordinate names (or a sequence of them), ``pelvis`` standing for its six coordinates (the
    ``lbmsk simulate --lock`` syntax). Raises :class:`~lbmsk.errors.CoordinateMappingError` for an
    unknown name, naming ``argument``."""

    if not spec:
        return []
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    names: list[str] = []
    for item in (str(part).strip() for part in items):
        if not item:
            continue
        expanded = LOCK_ALIASES.get(item, (item,))
        for name in expanded:
            if name not in BY_NAME:
                raise CoordinateMappingError(f"{argument}: unknown coordinate '{item}'")
            if name not in names:
                names.append(name)
    return names
