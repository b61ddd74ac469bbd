"""Human-readable tables of a model: segments (mass, length, COM) and coordinates (axis, range)."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from lbmsk.model.anthropometry import Anthropometry, anthropometry
from lbmsk.model.skeleton import Skeleton, build_skeleton
from lbmsk.model.subject import Subject

if TYPE_CHECKING:
    from lbmsk.model.multibody import Model


@dataclasses.dataclass(frozen=True)
class ModelSummary:
    """What :func:`model_info_text` reads of a model, built without Pinocchio (``lbmsk info``
    then starts in a fraction of the time)."""

    subject: Subject
    anthropometry: Anthropometry
    skeleton: Skeleton

    @property
    def total_mass(self) -> float:
        """kg: the masses of the links in joint order, summed as Model.total_mass sums Pinocchio's
        inertias (the same number)."""
        links = {link.name: link for link in self.skeleton.links}
        return float(sum([0.0] + [links[joint.child].mass for joint in self.skeleton.joints]))


def model_summary(subject: Subject) -> ModelSummary:
    anthro = anthropometry(subject)
    return ModelSummary(subject, anthro, build_skeleton(anthro))


def model_info_text(model: Model | ModelSummary) -> str:
    hat = model.anthropometry.upper_body
    content = "no trunk, arms or head" if hat is None else "with the upper body fixed to the pelvis"
    lines = [f"lbmsk model: {model.subject.describe()}",
             f"segments: {len(model.anthropometry.segments)}, total {model.total_mass:.3f} kg "
             f"({100 * model.total_mass / model.subject.mass:.1f} % of body mass; {content})", "",
             f"{'segment':<10}{'mass kg':>10}{'length m':>10}{'COM x m':>10}{'COM y m':>10}{'COM z m':>10}"]
    for seg in model.anthropometry.segments.values():
        x, y, z = seg.com
        lines.append(f"{seg.name:<10}{seg.mass:>10.3f}{seg.length:>10.4f}{x:>10.4f}{y:>10.4f}{z:>10.4f}")
    if hat is not None:
        x, y, z = hat.com
        lines.append(f"{'HAT':<10}{hat.mass:>10.3f}{'':>10}{x:>10.4f}{y:>10.4f}{z:>10.4f}")
    lines += ["", "COM in the segment frame (origin LJC / HJC / KJC / AJC; X anterior, Y superior, Z right)"
              + ("; HAT: head, arms and trunk, in the pelvis frame" if hat is not None else ""), "",
              f"{'#':>2} {'coordinate':<18}{'DoF':<6}{'axis':<16}{'unit':<6}{'range of motion':>24}"]
    for joint in model.skeleton.joints:
        c = joint.coordinate
        axis = "(" + ", ".join(f"{v:+.0f}" for v in c.axis) + ")"
        if c.joint == "pelvis":
            rom = "free"
        else:
            rom = f"{math.degrees(joint.lower):7.1f} .. {math.degrees(joint.upper):6.1f} deg"
        lines.append(f"{c.index:>2} {c.name:<18}{c.dof:<6}{axis:<16}{c.unit:<6}{rom:>24}")
    return "\n".join(lines) + "\n"
