"""The optional upper body: head, arms and trunk (HAT) lumped into one rigid body fixed to the pelvis.

The model of the paper has no trunk, arms or head (50.8 % / 54.8 % of body mass). With
``Subject(upper_body=True)`` the rest of the body is added as one rigid body fixed to the pelvis at the
lumbar joint centre (LJC, the pelvis origin), built from Dumas, Chèze & Verriest 2007's torso,
head-neck, arm, forearm and hand (``data/upper_body.csv``, provenance L): each segment is scaled with
Eqs. 1-3 (mass % of body mass, length = the mean subject's length x height / mean stature, COM and
radii of gyration in % of the length, signed r^2), placed in neutral standing (arms hanging at the
sides, every segment frame aligned with the pelvis frame, left limb mirrored), and the eleven are
combined with the parallel-axis theorem. The lumped mass is body mass minus the 7 segments of the
model, so the model's total is the subject's mass exactly; the Dumas masses sum to 49.4 % (male) /
45.1 % (female) of body mass instead of 49.2 % / 45.2 %, so every part's mass (and inertia) is scaled
by the same factor, which leaves the COM unchanged.

Positions in m in the pelvis frame (ISB: X anterior, Y superior, Z right); inertia in kg*m^2 about
the HAT COM, pelvis axes.

Landmarks on the upper body (:func:`upper_body_landmarks`, ``data/upper_body_landmarks.csv``): the
acromions ``r_AC``/``l_AC`` and the head vertex ``HV``, placed from the CJC with Dumas' parts (the SJC,
the head-neck length) and Rab et al. 2002's acromion-to-glenohumeral offset, for marker maps. They are
in the upper body's own frame (:data:`UPPER_BODY_LINK`), which is the pelvis frame when the lumbar
angles (:mod:`lbmsk.model.lumbar`) are zero.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

from lbmsk.errors import DataFileError
from lbmsk.model.coordinates import mirrored
from lbmsk.resources import parse_float, read_table

if TYPE_CHECKING:
    import numpy as np

Point = tuple[float, float, float]
TABLE = "upper_body.csv"
LANDMARK_TABLE = "upper_body_landmarks.csv"
# Torso and head-neck once; arm, forearm and hand per side, each chained to its parent.
PARTS = ("torso", "head_neck", "arm", "forearm", "hand")
LIMB_PARTS = ("arm", "forearm", "hand")
UPPER_BODY_LINK = "upper_body"  # fixed child link of the pelvis (URDF), its frame at the LJC
COM_LANDMARK = "HAT_COM"  # landmark frame on the pelvis at the lumped COM


@dataclasses.dataclass(frozen=True)
class Part:
    """One Dumas 2007 segment of the upper body, placed in neutral standing."""

    name: str  # "torso", "head_neck", "arm_r", "hand_l", ...
    mass: float  # kg, after the common scaling to the remaining body mass
    length: float  # m
    origin: np.ndarray  # m, the segment's origin (CJC, SJC, EJC, WJC) in the pelvis frame
    com: np.ndarray  # m, in the pelvis frame
    inertia: np.ndarray  # kg*m^2 about the part's COM, pelvis axes


@dataclasses.dataclass(frozen=True)
class UpperBody:
    """The lumped head, arms and trunk."""

    mass: float  # kg: body mass minus the model's 7 segments
    com: np.ndarray  # m, in the pelvis frame (origin LJC)
    inertia: np.ndarray  # kg*m^2 about ``com``, pelvis axes
    parts: tuple[Part, ...]
    mass_scale: float  # remaining mass / sum of the Dumas 2007 masses of the parts
    # Where the lumbar joint turns it, in the pelvis frame (m): the LJC (the origin) for the model's own;
    # another point only for a trunk taken from a source model (lbmsk.model.source_mapping.source_upper_body).
    joint_centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    origin: str = "Dumas 2007"  # where the inertial parameters come from, for headers


@dataclasses.dataclass(frozen=True)
class _Placed:
    """A part in neutral standing as pure Python floats, before the common mass scaling."""

    name: str  # "torso", "arm_r", ...
    kind: str  # its PARTS row
    side: str | None  # "r", "l", or None for torso and head-neck
    mass: float  # kg, Dumas 2007's % of body mass
    length: float  # m
    origin: Point  # m, pelvis frame
    com: Point  # m, pelvis frame


def _row(kind: str, sex: str) -> dict[str, str]:
    for row in read_table(TABLE):
        if row["segment"] == kind and row["sex"] == sex:
            return row
    raise DataFileError(f"data/{TABLE}: no row for segment '{kind}', sex '{sex}'")


def _vector(row: dict[str, str], columns: tuple[str, ...]) -> tuple[float, ...]:
    return tuple(parse_float(row, c, TABLE) for c in columns)


def _add(a: Sequence[float], b: Sequence[float]) -> Point:
    return tuple(x + y for x, y in zip(a, b))  # type: ignore[return-value]


def _factor_matrix(row: dict[str, str]) -> np.ndarray:
    """The signed r^2 matrix of Eq. 2 (an imaginary factor 'ki' is stored as -(k/100)^2)."""
    import numpy as np

    xx, yy, zz, xy, xz, yz = _vector(row, tuple(f"r2_{k}" for k in ("xx", "yy", "zz", "xy", "xz", "yz")))
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _dumas_part(kind: str, sex: str, height: float, body_mass: float) -> tuple[float, float, Point, Point]:
    """(mass kg, length m, origin in parent frame m, COM in own frame m) of a right-side part."""
    row = _row(kind, sex)
    length = parse_float(row, "length_mm", TABLE) / parse_float(row, "stature_mm", TABLE) * height
    mass = parse_float(row, "mass_pct_body_mass", TABLE) / 100.0 * body_mass
    stature = parse_float(row, "origin_stature_mm", TABLE)
    origin = tuple(v / stature * height for v in _vector(row, ("origin_X_mm", "origin_Y_mm", "origin_Z_mm")))
    com = tuple(v / 100.0 * length for v in _vector(row, ("com_X_pct", "com_Y_pct", "com_Z_pct")))
    return mass, length, origin, com  # type: ignore[return-value]


def _dumas_inertia(kind: str, sex: str, mass: float, length: float) -> np.ndarray:
    """kg*m^2 about the COM of a right-side part in its own axes (Eqs. 2-3)."""
    import numpy as np

    inertia = mass * length**2 * _factor_matrix(_row(kind, sex))
    if np.any(np.linalg.eigvalsh(inertia) <= 0.0):
        raise DataFileError(f"data/{TABLE}: {kind} ({sex}) inertia is not positive definite")
    return inertia


def point_mass_inertia(mass: float, offset: np.ndarray) -> np.ndarray:
    """kg*m^2: the parallel-axis term m (|d|^2 E - d d^T) of a mass at ``offset`` (m) from the reference point."""
    import numpy as np

    d = np.asarray(offset, dtype=float)
    return mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def mass_centre(masses: Sequence[float], coms: Sequence[Sequence[float]]) -> tuple[float, Point]:
    """(total mass kg, COM m) of bodies of mass ``masses`` (kg) at ``coms`` (m, one frame): sum m_i and
    sum m_i c_i / sum m_i, in pure Python floats."""
    total = float(sum(masses))
    com = tuple(sum(m * float(c[k]) for m, c in zip(masses, coms)) / total for k in range(3))
    return total, com  # type: ignore[return-value]


def combine(masses, coms, inertias) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, COM, inertia about the COM) of rigid bodies given by mass (kg), COM (m) and inertia about
    their own COM (kg*m^2), all in one frame (parallel-axis theorem)."""
    import numpy as np

    masses, coms = list(masses), list(coms)
    total, centre = mass_centre(masses, coms)
    com = np.array(centre)
    inertia = sum((np.asarray(i, dtype=float) + point_mass_inertia(m, np.asarray(c) - com)
                   for m, c, i in zip(masses, coms, inertias)), np.zeros((3, 3)))
    return total, com, inertia


def _placed_parts(sex: str, height: float, body_mass: float, lower_body_mass: float) -> tuple[float, float, list[_Placed]]:
    """(remaining mass kg, mass scale, the eleven parts placed in neutral standing, unscaled)."""
    remaining = body_mass - lower_body_mass
    if remaining <= 0.0:
        raise DataFileError(f"data/{TABLE}: the model's segments already weigh {lower_body_mass:g} kg of {body_mass:g} kg")
    raw = {kind: _dumas_part(kind, sex, height, body_mass) for kind in PARTS}
    placed: list[_Placed] = []
    torso_mass, torso_length, torso_origin, torso_com = raw["torso"]
    placed.append(_Placed("torso", "torso", None, torso_mass, torso_length, torso_origin, _add(torso_origin, torso_com)))
    m, length, origin, com = raw["head_neck"]
    head_origin = _add(torso_origin, origin)
    placed.append(_Placed("head_neck", "head_neck", None, m, length, head_origin, _add(head_origin, com)))
    for side in ("r", "l"):
        parent_origin = torso_origin
        for kind in LIMB_PARTS:
            m, length, origin, com = raw[kind]
            own_origin = _add(parent_origin, mirrored(origin, side))
            placed.append(_Placed(f"{kind}_{side}", kind, side, m, length, own_origin,
                                  _add(own_origin, mirrored(com, side))))
            parent_origin = own_origin
    dumas_mass = sum(p.mass for p in placed)
    return remaining, remaining / dumas_mass, placed


def upper_body_centre(sex: str, height: float, body_mass: float, lower_body_mass: float) -> tuple[float, Point]:
    """(mass kg, COM m in the pelvis frame) of the lumped HAT, as :func:`upper_body` computes them, in pure
    Python floats (``lbmsk info`` prints these without loading numpy)."""
    remaining, scale, placed = _placed_parts(sex, height, body_mass, lower_body_mass)
    return remaining, mass_centre([scale * p.mass for p in placed], [p.com for p in placed])[1]


def upper_body(sex: str, height: float, body_mass: float, lower_body_mass: float) -> UpperBody:
    """The lumped HAT of a subject (sex 'male'/'female', height m, body mass kg) whose model segments
    weigh ``lower_body_mass`` kg."""
    import numpy as np

    # deferred for start-up: lbmsk.model.coordinates' R_R2L is a numpy array (numpy 95 ms; `lbmsk info` needs none)
    from lbmsk.model.coordinates import R_R2L

    remaining, scale, placed = _placed_parts(sex, height, body_mass, lower_body_mass)
    parts = []
    for p in placed:
        inertia = _dumas_inertia(p.kind, sex, p.mass, p.length)
        if p.side is not None:
            mirror = R_R2L if p.side == "l" else np.eye(3)
            inertia = mirror @ inertia @ mirror
        parts.append(Part(p.name, scale * p.mass, p.length, np.array(p.origin), np.array(p.com), scale * inertia))
    _, com, inertia = combine([p.mass for p in parts], [p.com for p in parts], [p.inertia for p in parts])
    return UpperBody(remaining, com, inertia, tuple(parts), scale)


def upper_body_landmark_names(sex: str) -> tuple[str, ...]:
    """The landmarks of ``data/upper_body_landmarks.csv`` for a sex ('male'/'female')."""
    return tuple(row["landmark"] for row in read_table(LANDMARK_TABLE) if row["sex"] == sex)


def upper_body_landmarks(sex: str, height: float) -> dict[str, Point]:
    """{landmark: position (m) in the upper body's frame (origin LJC, pelvis axes at zero lumbar angles)}
    for a subject of ``sex`` and ``height`` (m): the CJC (torso length above the LJC, as
    :func:`upper_body` builds the torso) plus the table's offset scaled by height / its stature."""
    torso = _row("torso", sex)
    cjc_y = parse_float(torso, "length_mm", TABLE) / parse_float(torso, "stature_mm", TABLE) * height
    out: dict[str, Point] = {}
    for row in read_table(LANDMARK_TABLE):
        if row["sex"] != sex:
            continue
        scale = height / parse_float(row, "stature_mm", LANDMARK_TABLE)  # mm / mm * m
        x, y, z = (parse_float(row, f"{axis}_mm", LANDMARK_TABLE) * scale for axis in "XYZ")
        out[row["landmark"]] = (x, cjc_y + y, z)
    if not out:
        raise DataFileError(f"data/{LANDMARK_TABLE}: no row for sex '{sex}'")
    return out
