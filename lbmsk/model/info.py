"""Human-readable tables of a model: segments (mass, length, COM) and coordinates (axis, range)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from lbmsk.model.anthropometry import segment_points, segments_mass
from lbmsk.model.coordinates import COORDINATES, Coordinate
from lbmsk.model.skeleton import SEGMENT_CARRIERS, joint_range, joint_ranges
from lbmsk.model.subject import Subject
from lbmsk.model.upper_body import mass_centre, upper_body_centre

if TYPE_CHECKING:
    from lbmsk.model.multibody import Model


@dataclasses.dataclass(frozen=True)
class SegmentRow:
    name: str  # "pelvis", "thigh_r", ...
    mass: float  # kg
    length: float  # m
    com: Sequence[float]  # m, in the segment frame


@dataclasses.dataclass(frozen=True)
class CoordinateRow:
    coordinate: Coordinate
    lower: float  # rad (the pelvis rows print "free")
    upper: float


@dataclasses.dataclass(frozen=True)
class ModelSummary:
    """What :func:`model_info_text` prints of a model. :func:`model_summary` builds it from the tables in
    pure Python (no numpy, no Pinocchio: ``lbmsk info`` starts in a fraction of the time);
    :func:`summary_of_model` reads the same numbers off a built :class:`~lbmsk.model.multibody.Model`."""

    subject: Subject
    total_mass: float  # kg
    segments: tuple[SegmentRow, ...]
    upper_body: SegmentRow | None  # HAT: length unused, COM in the pelvis frame
    coordinates: tuple[CoordinateRow, ...]


def model_summary(subject: Subject) -> ModelSummary:
    """The summary from the tables (the functions the numpy model is built with, without numpy)."""
    points = segment_points(subject)
    hat = None
    link_mass = {name: p.mass for name, p in points.items()}
    if subject.upper_body:
        hat_mass, hat_com = upper_body_centre(subject.sex, subject.height, subject.mass, segments_mass(points.values()))
        hat = SegmentRow("HAT", hat_mass, math.nan, hat_com)
        # the upper body's mass is merged into the pelvis link (skeleton._weld_upper_body)
        link_mass["pelvis"] = mass_centre([link_mass["pelvis"], hat_mass], [points["pelvis"].com, hat_com])[0]
    ranges = joint_ranges(subject.sex)
    # Summed in joint order, as Model.total_mass sums Pinocchio's inertias (universe first): the same number.
    total = float(sum([0.0] + [link_mass.get(SEGMENT_CARRIERS.get(c.name, ""), 0.0) for c in COORDINATES]))
    rows = tuple(CoordinateRow(c, *joint_range(ranges, c)[:2]) for c in COORDINATES)
    return ModelSummary(subject, total, tuple(SegmentRow(p.name, p.mass, p.length, p.com) for p in points.values()),
                        hat, rows)


def summary_of_model(model: Model) -> ModelSummary:
    """The summary of a built (Pinocchio) model: its anthropometry, joints and total mass."""
    anthro, hat = model.anthropometry, model.anthropometry.upper_body
    return ModelSummary(
        model.subject, model.total_mass,
        tuple(SegmentRow(s.name, s.mass, s.length, tuple(s.com)) for s in anthro.segments.values()),
        None if hat is None else SegmentRow("HAT", hat.mass, math.nan, tuple(hat.com)),
        tuple(CoordinateRow(j.coordinate, j.lower, j.upper) for j in model.skeleton.joints))


def model_info_text(model: Model | ModelSummary) -> str:
    summary = model if isinstance(model, ModelSummary) else summary_of_model(model)
    hat = summary.upper_body
    content = "no trunk, arms or head" if hat is None else "with the upper body fixed to the pelvis"
    lines = [f"lbmsk model: {summary.subject.describe()}",
             f"segments: {len(summary.segments)}, total {summary.total_mass:.3f} kg "
             f"({100 * summary.total_mass / summary.subject.mass:.1f} % of body mass; {content})", "",
             f"{'segment':<10}{'mass kg':>10}{'length m':>10}{'COM x m':>10}{'COM y m':>10}{'COM z m':>10}"]
    for seg in summary.segments:
        x, y, z = seg.com
        lines.append(f"{seg.name:<10}{seg.mass:>10.3f}{seg.length:>10.4f}{x:>10.4f}{y:>10.4f}{z:>10.4f}")
    if hat is not None:
        x, y, z = hat.com
        lines.append(f"{'HAT':<10}{hat.mass:>10.3f}{'':>10}{x:>10.4f}{y:>10.4f}{z:>10.4f}")
    lines += ["", "COM in the segment frame (origin LJC / HJC / KJC / AJC; X anterior, Y superior, Z right)"
              + ("; HAT: head, arms and trunk, in the pelvis frame" if hat is not None else ""), "",
              f"{'#':>2} {'coordinate':<18}{'DoF':<6}{'axis':<16}{'unit':<6}{'range of motion':>24}"]
    for row in summary.coordinates:
        c = row.coordinate
        axis = "(" + ", ".join(f"{v:+.0f}" for v in c.axis) + ")"
        if c.joint == "pelvis":
            rom = "free"
        else:
            rom = f"{math.degrees(row.lower):7.1f} .. {math.degrees(row.upper):6.1f} deg"
        lines.append(f"{c.index:>2} {c.name:<18}{c.dof:<6}{axis:<16}{c.unit:<6}{rom:>24}")
    return "\n".join(lines) + "\n"
