"""URDF emitter: writes the scaled skeleton from the Jinja2 template in ``urdf_templates/``.

The URDF is a description for other tools (viewers, planners); lbmsk itself builds its Pinocchio
model in memory from the same :class:`lbmsk.model.skeleton.Skeleton`, so both agree by construction
(checked in the tests). Numbers are written with 17 significant digits so they round-trip exactly.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jinja2
import numpy as np

from lbmsk._version import __version__
from lbmsk.model.multibody import Model
from lbmsk.resources import templates_dir

TEMPLATE = "lbmsk.urdf.j2"


def _num(value: float) -> str:
    return repr(float(value)) if value != 0 else "0"


def _vec(values) -> str:
    return " ".join(_num(v) for v in np.asarray(values, dtype=float).ravel())


@functools.lru_cache(maxsize=1)
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates_dir())),
        undefined=jinja2.StrictUndefined,
        autoescape=jinja2.select_autoescape(["xml", "j2"]),
        keep_trailing_newline=True,
    )
    env.filters["num"] = _num
    env.filters["vec"] = _vec
    return env


def joint_efforts(model: Model) -> dict[str, float]:
    """URDF effort limits (N*m): the larger peak isometric MTG torque |tau0| of each joint
    coordinate; 0 for the unactuated pelvis."""
    from lbmsk.model.coordinates import JOINT_NAMES
    from lbmsk.muscle.parameters import mtg_parameters

    peak = np.max(np.abs(np.asarray(mtg_parameters(model.subject).tau0)), axis=0)
    return dict(zip(JOINT_NAMES, (float(x) for x in peak)))


def urdf_string(model: Model) -> str:
    """The URDF text of a model. A fixed body (the upper body) is a link on a fixed joint, and its
    parent link carries only its own inertial: URDF readers merge the two back (Pinocchio does)."""
    skeleton = model.skeleton
    own = {body.parent: body.parent_own for body in skeleton.fixed_bodies}
    title = "lbmsk scaled lower-body skeleton: 7 segments, 20 DoF"
    if skeleton.fixed_bodies:
        title += ", upper body (head, arms, trunk) fixed to the pelvis"
    return _environment().get_template(TEMPLATE).render(
        title=title,
        version=__version__,
        subject=model.subject.describe(),
        robot_name="lbmsk_lower_body",
        gravity_y=_num(skeleton.gravity[1]),
        links=[own.get(link.name, link) for link in skeleton.links],
        fixed_bodies=skeleton.fixed_bodies,
        joints=skeleton.joints,
        efforts=joint_efforts(model),
        landmarks=skeleton.landmarks,
    )


def write_urdf(model: Model, path: str | Path) -> Path:
    """Write the URDF of a model atomically; returns the path."""
    from lbmsk.io.atomic import atomic_write_text

    path = Path(path)
    atomic_write_text(path, urdf_string(model))
    return path


def pinocchio_model_from_urdf_string(text: str):
    """Load a URDF string with Pinocchio and set lbmsk's gravity (URDF has none).

    Pinocchio's URDF parser visits sibling joints in name order, so the left limb comes before the
    right: map coordinates by joint name (:func:`urdf_coordinate_order`), not by position."""
    import pinocchio as pin

    from lbmsk.resources import constants

    model = pin.buildModelFromXML(text)
    model.gravity = pin.Motion(np.array([0.0, -constants()["gravity"], 0.0]), np.zeros(3))
    return model


def urdf_coordinate_order(pin_model) -> np.ndarray:
    """Indices ``order`` such that ``q_lbmsk[order]`` is the q of a Pinocchio model built from the
    URDF (its joints matched to lbmsk coordinates by name)."""
    from lbmsk.model.coordinates import COORDINATE_NAMES

    index = {name: i for i, name in enumerate(COORDINATE_NAMES)}
    return np.array([index[pin_model.names[j]] for j in range(1, pin_model.njoints)])
