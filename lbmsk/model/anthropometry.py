"""Segment masses, lengths, centres of mass, inertia tensors and landmarks (Tables 2-3, Eqs. 1-3).

Every position is in metres in the frame of the segment it belongs to (ISB axes: X anterior,
Y superior, Z right; origins: pelvis at LJC, thigh at HJC, leg at KJC, foot at AJC). Inertia
tensors are in kg*m^2 about the segment COM, in the segment axes (Dumas' convention, decision 5).
The left limb is the mirror of the right one: p_L = R_R2L p_R, I_L = R_R2L I_R R_R2L (Eqs. 1, 3).
With ``subject.upper_body`` the lumped head, arms and trunk (:mod:`lbmsk.model.upper_body`) come too.

Segment scale factors (``subject.segment_scale``, measured by ``lbmsk calibrate --scale-segments``):
a segment with factor s has every length of it multiplied by s (its Table 3 length, its Table 2
landmarks and COM, so the joint centres it carries), keeps the paper's mass (Table 3's % of body
mass: the mass distribution is the paper's), and gets the inertia of Eq. 2 with the new length,
I = M (s L)^2 [r^2], i.e. s^2 times the height-scaled tensor (the radii of gyration stay Table 3's
fractions of the segment length). The upper body stays height-scaled.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterable
from typing import TYPE_CHECKING

from lbmsk.errors import DataFileError
from lbmsk.model.coordinates import SIDES, mirrored
from lbmsk.model.subject import Subject
from lbmsk.model.upper_body import UpperBody, upper_body
from lbmsk.resources import parse_float, read_table

if TYPE_CHECKING:
    import numpy as np

Point = tuple[float, float, float]

SEGMENTS = ("pelvis", "thigh", "leg", "foot")
LIMB_SEGMENTS = ("thigh", "leg", "foot")
# The landmark that is the distal joint centre of each limb segment (decision 3).
DISTAL_JOINT_CENTRE = {"thigh": "KJC", "leg": "AJC"}
# Table 2 rows whose paper cells are missing (no value proposed): not emitted as frames.
_INCOMPLETE_LANDMARKS = {("leg", "FH")}


@dataclasses.dataclass(frozen=True)
class Segment:
    """One rigid body of the scaled model."""

    name: str  # "pelvis", "thigh_r", "leg_l", ...
    kind: str  # "pelvis", "thigh", "leg" or "foot"
    side: str | None  # "r", "l" or None for the pelvis
    mass: float  # kg
    length: float  # m (Table 3 length definition)
    com: np.ndarray  # m, in the segment frame
    inertia: np.ndarray  # kg*m^2, 3x3, about the COM in the segment axes
    landmarks: dict[str, np.ndarray]  # m, in the segment frame, keyed by Table 2 name ("LFE", ...)
    provenance: dict[str, str]  # "mass", "length", "inertia", "com", "landmark:<name>" -> src codes


@dataclasses.dataclass(frozen=True)
class SegmentPoints:
    """A segment's mass, length, COM and landmarks as pure Python floats, without inertia: what
    ``lbmsk info`` prints (without loading numpy) and what :func:`anthropometry` makes arrays of."""

    name: str
    kind: str
    side: str | None
    mass: float  # kg
    length: float  # m (Table 3 length definition)
    com: Point  # m, in the segment frame
    landmarks: dict[str, Point]  # m, in the segment frame, keyed by Table 2 name
    provenance: dict[str, str]


def segments_mass(segments: Iterable[Segment | SegmentPoints]) -> float:
    """kg: the masses of ``segments`` summed in their order."""
    return float(sum(s.mass for s in segments))


@dataclasses.dataclass(frozen=True)
class Anthropometry:
    """All segments of a subject, right and mirrored left limb; the upper body when the subject asks for it."""

    subject: Subject
    segments: dict[str, Segment]
    upper_body: UpperBody | None = None  # lumped head, arms and trunk, fixed to the pelvis

    @property
    def segments_mass(self) -> float:
        """kg, the 7 segments: 50.8 % (male) or 54.8 % (female) of body mass."""
        return segments_mass(self.segments.values())

    @property
    def total_mass(self) -> float:
        """kg: the 7 segments (the paper's model has no trunk, arms or head), plus the upper body if any
        (then the subject's mass)."""
        if self.upper_body is None:
            return self.segments_mass
        return self.segments_mass + self.upper_body.mass

    def hip_joint_centre(self, side: str) -> np.ndarray:
        """m, in the pelvis frame."""
        return self.segments["pelvis"].landmarks[f"{side}_HJC"]

    def distal_joint_centre(self, segment_name: str) -> np.ndarray:
        """m, in the segment frame: KJC of a thigh, AJC of a leg."""
        segment = self.segments[segment_name]
        return segment.landmarks[DISTAL_JOINT_CENTRE[segment.kind]]


def _sex_key(subject: Subject) -> str:
    return "male" if subject.is_male else "female"


def _anthropometry_row(kind: str, sex: str) -> dict[str, str]:
    for row in read_table("anthropometry.csv"):
        if row["segment"] == kind and row["sex"] == sex:
            return row
    raise DataFileError(f"data/anthropometry.csv: no row for segment '{kind}', sex '{sex}'")


def _landmark_rows(kind: str) -> list[dict[str, str]]:
    return [row for row in read_table("landmarks.csv") if row["segment"] == kind]


def inertia_factor_matrix(row: dict[str, str]) -> np.ndarray:
    """The signed r^2 matrix of Eq. 2 (an imaginary factor 'ki' is -(k/100)^2)."""
    import numpy as np

    r2 = {key: parse_float(row, f"r2_{key}", "anthropometry.csv") for key in ("xx", "yy", "zz", "xy", "xz", "yz")}
    return np.array(
        [[r2["xx"], r2["xy"], r2["xz"]], [r2["xy"], r2["yy"], r2["yz"]], [r2["xz"], r2["yz"], r2["zz"]]]
    )


def _right_points(kind: str, subject: Subject) -> SegmentPoints:
    """Eqs. 1, 3 for the right segment (the pelvis as Table 2 gives it): mass, length, COM, landmarks."""
    sex = _sex_key(subject)
    row = _anthropometry_row(kind, sex)
    mass = parse_float(row, "mass_pct_body_mass", "anthropometry.csv") / 100.0 * subject.mass
    length = parse_float(row, "length_pct_height", "anthropometry.csv") / 100.0 * subject.height
    columns = ("M_X", "M_Y", "M_Z") if subject.is_male else ("F_X", "F_Y", "F_Z")
    # Decision 6: the printed male foot COM repeats the female one; use Dumas 2007's.
    com_name = "COM_Dumas2007_recommended" if (kind == "foot" and subject.is_male) else "COM"
    com: Point | None = None
    landmarks: dict[str, Point] = {}
    provenance = {"mass": row["src_mass"], "length": row["src_length"], "inertia": row["src_r"]}
    for lm in _landmark_rows(kind):
        name = lm["landmark"]
        if (kind, name) in _INCOMPLETE_LANDMARKS or name.startswith("COM") and name != com_name:
            continue
        x, y, z = (parse_float(lm, c, "landmarks.csv") / 100.0 * subject.height for c in columns)
        position = (x, y, z)
        src = "/".join(lm[f"src_{c}"] for c in columns)
        if name == com_name:
            com, provenance["com"] = position, src
        else:
            landmarks[name] = position
            provenance[f"landmark:{name}"] = src
    if com is None:
        raise DataFileError(f"data/landmarks.csv: no {com_name} row for segment '{kind}'")
    # Decision 3: the distal joint centre lies on the segment's Y axis at its Table 3 length.
    if kind in DISTAL_JOINT_CENTRE:
        landmarks[DISTAL_JOINT_CENTRE[kind]] = (0.0, -length, 0.0)
        provenance[f"landmark:{DISTAL_JOINT_CENTRE[kind]}"] = "D"
    return SegmentPoints(kind, kind, None, mass, length, com, landmarks, provenance)


def _sided(segment: SegmentPoints, side: str) -> SegmentPoints:
    return dataclasses.replace(
        segment,
        name=f"{segment.kind}_{side}",
        side=side,
        com=mirrored(segment.com, side),
        landmarks={name: mirrored(p, side) for name, p in segment.landmarks.items()},
    )


def _pelvis(subject: Subject) -> SegmentPoints:
    right = _right_points("pelvis", subject)
    hjc_right = right.landmarks.pop("HJC")
    src = right.provenance.pop("landmark:HJC")
    # The pelvis carries both hip joint centres; Table 2 gives the right one (Z > 0).
    for side in SIDES:
        right.landmarks[f"{side}_HJC"] = mirrored(hjc_right, side) if side == "l" else hjc_right
        right.provenance[f"landmark:{side}_HJC"] = src
    return right


def _scaled(segment: SegmentPoints, factor: float) -> SegmentPoints:
    """The segment with its geometry times ``factor`` and its mass kept (the module doc's rule)."""
    if factor == 1.0:
        return segment
    provenance = {**segment.provenance, "scale": f"static trial x{factor:.4f}"}
    return dataclasses.replace(
        segment, length=segment.length * factor, com=_times(segment.com, factor),
        landmarks={name: _times(p, factor) for name, p in segment.landmarks.items()}, provenance=provenance)


def _times(p: Point, factor: float) -> Point:
    return (p[0] * factor, p[1] * factor, p[2] * factor)


def segment_points(subject: Subject) -> dict[str, SegmentPoints]:
    """The 7 segments of a subject (pelvis, then the right and the mirrored left limb) as pure Python
    floats: masses, lengths, COMs and landmarks, without inertia and without numpy; each scaled by
    the subject's segment scale factor, if any."""
    segments = {"pelvis": _scaled(_pelvis(subject), subject.segment_factor("pelvis"))}
    for side in SIDES:
        for kind in LIMB_SEGMENTS:
            segment = _sided(_right_points(kind, subject), side)
            segments[segment.name] = _scaled(segment, subject.segment_factor(segment.name))
    return segments


def _inertia(points: SegmentPoints, subject: Subject) -> np.ndarray:
    """kg*m^2 about the COM in the segment axes (Eq. 2 scaled as Eq. 3; the left limb mirrored), with
    the segment's length (times its scale factor, if any: the module doc's rule)."""
    import numpy as np

    # deferred for start-up: lbmsk.model.coordinates' R_R2L is a numpy array (numpy 95 ms; `lbmsk info` needs none)
    from lbmsk.model.coordinates import R_R2L

    sex = _sex_key(subject)
    inertia = points.mass * points.length**2 * inertia_factor_matrix(_anthropometry_row(points.kind, sex))
    if np.any(np.linalg.eigvalsh(inertia) <= 0.0):
        raise DataFileError(f"data/anthropometry.csv: {points.kind} ({sex}) inertia is not positive definite")
    if points.side is None:
        return inertia
    mirror = R_R2L if points.side == "l" else np.eye(3)
    return mirror @ inertia @ mirror


@functools.lru_cache(maxsize=64)
def anthropometry(subject: Subject) -> Anthropometry:
    """The scaled segments of a subject (cached per subject: the tables are read once)."""
    import numpy as np

    segments = {name: Segment(p.name, p.kind, p.side, p.mass, p.length, np.array(p.com), _inertia(p, subject),
                              {label: np.array(x) for label, x in p.landmarks.items()}, p.provenance)
                for name, p in segment_points(subject).items()}
    anthro = Anthropometry(subject, segments)
    if not subject.upper_body:
        return anthro
    hat = upper_body(_sex_key(subject), subject.height, subject.mass, anthro.segments_mass)
    return dataclasses.replace(anthro, upper_body=hat)
