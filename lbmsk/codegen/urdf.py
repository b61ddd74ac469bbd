"""URDF emitter: writes the scaled skeleton from the Jinja2 template in ``urdf_templates/``.

The URDF is a description for other tools (viewers, planners, simulators); lbmsk itself builds its
Pinocchio model in memory from the same :class:`lbmsk.model.skeleton.Skeleton`, so both agree by
construction (checked in the tests). Numbers are written with 17 significant digits so they
round-trip exactly.

Loading it elsewhere, unmodified:

- Every link has an ``<inertial>``: the massless links between the DoFs of one joint (``pelvis_tx_link``,
  ``hip_flexion_r_link``, ...), ``ground`` and the landmark frames carry :data:`PLACEHOLDER_MASS` kg
  and :data:`PLACEHOLDER_INERTIA` kg*m^2, because MuJoCo refuses moving bodies without mass and
  PyBullet gives a link without ``<inertial>`` 1 kg. Together they change the mass matrix and the
  gravity torques by less than 1e-12 (tested).
- A ``<mujoco><compiler .../></mujoco>`` element keeps MuJoCo's defaults from altering the model:
  inertias from the file (``inertiafromgeom="false"``, no ``balanceinertia``, no ``boundmass`` or
  ``boundinertia``), static bodies (landmarks, the upper body) not fused away, visuals kept, angles in
  radians; its ``<option gravity="0 -9.80665 0"/>`` sets MuJoCo's gravity along -Y (MuJoCo's default is -Z).
- Gravity is (0, -g, 0) in ground (Y up), which URDF cannot say: set it in every consumer
  (Pinocchio: ``model.gravity``; PyBullet: ``setGravity(0, -9.80665, 0)``).
- PyBullet: ``loadURDF(path, useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)``; without
  that flag PyBullet recomputes the inertia tensors from the collision shapes (there are none).
- ``<visual>`` shapes (capsules as a cylinder and two spheres, boxes for the pelvis and feet) are
  sized from Table 2's segment lengths and landmarks so that a viewer shows a recognisable
  skeleton; they carry no mass and there are no ``<collision>`` shapes.
"""

from __future__ import annotations

import functools

import jinja2
import numpy as np

from lbmsk._version import __version__
from lbmsk.model.coordinates import COORDINATE_NAMES, JOINT_NAMES
from lbmsk.model.multibody import Model
from lbmsk.resources import constants, templates_dir

TEMPLATE = "lbmsk.urdf.j2"
PLACEHOLDER_MASS = 1e-14  # kg: above MuJoCo's mjMINVAL (1e-15), at the round-off of the mass matrix
PLACEHOLDER_INERTIA = 1e-14  # kg*m^2, on each principal axis
# Capsule radius of each drawn segment as a fraction of its length (a recognisable shape, no more).
_RADIUS_FRACTION = {"thigh": 0.12, "leg": 0.09, "torso": 0.3, "arm": 0.15, "forearm": 0.12, "hand": 0.35}
_HALF_PI = float(np.pi / 2)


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
    # deferred for start-up: lbmsk.muscle.parameters 18 ms
    from lbmsk.muscle.parameters import mtg_parameters

    peak = np.max(np.abs(np.asarray(mtg_parameters(model.subject).tau0)), axis=0)
    return dict(zip(JOINT_NAMES, (float(x) for x in peak)))


def _capsule(top: np.ndarray, length: float, radius: float) -> list[dict]:
    """A vertical capsule from ``top`` down ``length`` m (up when length < 0): a cylinder (URDF's
    axis is z, turned onto Y) and two spheres."""
    bottom = top - np.array([0.0, length, 0.0])
    cylinder = {"kind": "cylinder", "xyz": 0.5 * (top + bottom), "rpy": (_HALF_PI, 0.0, 0.0),
                "radius": radius, "length": abs(length)}
    return [cylinder] + [{"kind": "sphere", "xyz": end, "rpy": (0.0, 0.0, 0.0), "radius": radius} for end in (top, bottom)]


def _box(low: np.ndarray, high: np.ndarray) -> dict:
    return {"kind": "box", "xyz": 0.5 * (low + high), "rpy": (0.0, 0.0, 0.0), "size": np.abs(high - low)}


def segment_visuals(model: Model) -> dict[str, list[dict]]:
    """link name -> its ``<visual>`` shapes, sized from the segment lengths and Table 2's landmarks."""
    segments = model.anthropometry.segments
    marks = {landmark.name: landmark.position for landmark in model.skeleton.landmarks}
    visuals: dict[str, list[dict]] = {}
    hip = np.abs(marks["r_HJC"])
    thigh_radius = _RADIUS_FRACTION["thigh"] * segments["thigh_r"].length
    visuals["pelvis"] = [_box(np.array([-0.2 * hip[0], -hip[1] - 0.5 * thigh_radius, -hip[2] - thigh_radius]),
                              np.array([2.0 * hip[0], max(segments["pelvis"].length - hip[1], 0.5 * hip[1]),
                                        hip[2] + thigh_radius]))]
    for side in ("r", "l"):
        for stem in ("thigh", "leg"):
            length = segments[f"{stem}_{side}"].length
            visuals[f"{stem}_{side}"] = _capsule(np.zeros(3), length, _RADIUS_FRACTION[stem] * length)
        heel, toe = marks[f"{side}_CAL"], marks[f"{side}_TTII"]
        widths = [marks[f"{side}_MHI"][2], marks[f"{side}_MHV"][2]]
        visuals[f"foot_{side}"] = [_box(np.array([heel[0], heel[1], min(widths)]),
                                        np.array([toe[0], -0.5 * heel[1] + 0.02, max(widths)]))]
    hat = model.anthropometry.upper_body
    if hat is not None and model.skeleton.fixed_bodies:
        shapes = []
        for part in hat.parts:
            stem = part.name.rsplit("_", 1)[0] if part.name.endswith(("_r", "_l")) else part.name
            if stem == "head_neck":  # a head above the neck joint
                shapes.append({"kind": "sphere", "xyz": part.com, "rpy": (0.0, 0.0, 0.0), "radius": 0.45 * part.length})
            else:
                shapes += _capsule(part.origin, part.length, _RADIUS_FRACTION[stem] * part.length)
        visuals[model.skeleton.fixed_bodies[0].link.name] = shapes
    return visuals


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
        visuals=segment_visuals(model),
        placeholder_mass=_num(PLACEHOLDER_MASS),
        placeholder_inertia=_num(PLACEHOLDER_INERTIA),
    )


def pinocchio_model_from_urdf_string(text: str):
    """Load a URDF string with Pinocchio and set lbmsk's gravity (URDF has none).

    Pinocchio's URDF parser visits sibling joints in name order, so the left limb comes before the
    right: map coordinates by joint name (:func:`urdf_coordinate_order`), not by position."""
    import pinocchio as pin


    model = pin.buildModelFromXML(text)
    model.gravity = pin.Motion(np.array([0.0, -constants()["gravity"], 0.0]), np.zeros(3))
    return model


def urdf_coordinate_order(pin_model) -> np.ndarray:
    """Indices ``order`` such that ``q_lbmsk[order]`` is the q of a Pinocchio model built from the
    URDF (its joints matched to lbmsk coordinates by name)."""

    index = {name: i for i, name in enumerate(COORDINATE_NAMES)}
    return np.array([index[pin_model.names[j]] for j in range(1, pin_model.njoints)])
