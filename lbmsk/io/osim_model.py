"""Read an OpenSim model file (.osim) into a :class:`lbmsk.model.source_model.SourceModel`.

A pure XML reader (no ``opensim`` package): the joints (OpenSim 4 ``JointSet`` with
PhysicalOffsetFrame parent/child frames, or OpenSim 3 joints nested in their child ``Body`` with
``location_in_parent``/``orientation_in_parent``/``location``/``orientation``), their coordinates
(default, range, locked) and transform functions, and the CoordinateCouplerConstraints. Muscles,
geometry, markers and everything else are skipped. Errors name the file and the element.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from lbmsk.errors import MotionFileError
from lbmsk.model.osim_functions import Constant, Linear, Multiplier, OsimFunction, Polynomial, Spline
from lbmsk.model.source_model import GROUND, SourceBody, SourceCoordinate, SourceCoupler, SourceJoint, SourceModel, TransformAxis, body_fixed_xyz

__all__ = ["read_osim_model"]

JOINT_KINDS = ("CustomJoint", "PinJoint", "WeldJoint", "UniversalJoint", "BallJoint", "GimbalJoint", "FreeJoint",
               "SliderJoint", "PlanarJoint", "EllipsoidJoint")
FUNCTION_KINDS = ("Constant", "LinearFunction", "PolynomialFunction", "SimmSpline", "NaturalCubicSpline",
                  "MultiplierFunction", "PiecewiseLinearFunction", "GCVSpline")
_UNIT = np.eye(3)
# Joint types without a SpatialTransform: their rotation axes (in F, body-fixed order) per coordinate,
# then translation axes, as OpenSim 4 defines them.
_FIXED_AXES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "PinJoint": (("z",), ()), "WeldJoint": ((), ()), "UniversalJoint": (("x", "y"), ()),
    "BallJoint": (("x", "y", "z"), ()), "GimbalJoint": (("x", "y", "z"), ()),
    "FreeJoint": (("x", "y", "z"), ("x", "y", "z")), "SliderJoint": ((), ("x",)), "PlanarJoint": (("z",), ("x", "y")),
}
_AXIS = {"x": _UNIT[0], "y": _UNIT[1], "z": _UNIT[2]}


class _Reader:
    def __init__(self, path: Path):
        self.path = path

    def fail(self, message: str) -> MotionFileError:
        return MotionFileError(self.path, message)

    def numbers(self, text: str | None, what: str, count: int | None = None) -> np.ndarray:
        try:
            values = np.array([float(x) for x in (text or "").split()])
        except ValueError:
            values = np.array([np.nan])
        if (count is not None and values.shape != (count,)) or not np.all(np.isfinite(values)):
            raise self.fail(f"{what} is not {count or 'a list of'} finite numbers ({(text or '').strip()!r})")
        return values

    def function(self, element: ET.Element, what: str) -> OsimFunction:
        kind = element.tag
        if kind == "Constant":
            return Constant(float(self.numbers(element.findtext("value"), f"{what} Constant value", 1)[0]))
        if kind == "LinearFunction":
            slope, intercept = self.numbers(element.findtext("coefficients"), f"{what} LinearFunction coefficients", 2)
            return Linear(float(slope), float(intercept))
        if kind == "PolynomialFunction":
            return Polynomial(tuple(float(c) for c in self.numbers(element.findtext("coefficients"),
                                                                      f"{what} PolynomialFunction coefficients")))
        if kind in ("SimmSpline", "NaturalCubicSpline", "GCVSpline", "PiecewiseLinearFunction"):
            x = self.numbers(element.findtext("x"), f"{what} {kind} x")
            y = self.numbers(element.findtext("y"), f"{what} {kind} y", x.size)
            if np.any(np.diff(x) <= 0):
                raise self.fail(f"{what} {kind} x does not increase")
            if kind == "PiecewiseLinearFunction":
                slopes = np.diff(y) / np.diff(x) if x.size > 1 else np.zeros(1)
                b = np.append(slopes, slopes[-1])
                return Spline(x, y, b, np.zeros(x.size), np.zeros(x.size), True)
            return Spline.natural(x, y) if kind == "NaturalCubicSpline" else Spline.simm(x, y)
        if kind == "MultiplierFunction":
            inner = self.function_in(element, f"{what} MultiplierFunction")
            return Multiplier(inner, float(self.numbers(element.findtext("scale") or "1", f"{what} scale", 1)[0]))
        raise self.fail(f"{what}: unsupported function {kind}")

    def function_in(self, element: ET.Element, what: str) -> OsimFunction:
        """The function held by ``element`` (directly, or in a 3.x ``<function>`` wrapper)."""
        for child in element:
            if child.tag in FUNCTION_KINDS:
                return self.function(child, what)
        for wrapper in element.findall("function"):
            for child in wrapper:
                if child.tag in FUNCTION_KINDS:
                    return self.function(child, what)
        raise self.fail(f"{what} has no function")

    def coordinates(self, joint: ET.Element, name: str) -> list[tuple[str, ET.Element]]:
        holder = joint.find("coordinates")
        if holder is None:
            holder = joint.find("CoordinateSet/objects")
        return [(c.get("name") or "", c) for c in (holder if holder is not None else []) if c.tag == "Coordinate"]

    def transform_axes(self, joint: ET.Element, kind: str, names: list[str]) -> tuple[TransformAxis, ...]:
        what = f"joint {joint.get('name')}"
        if kind in ("CustomJoint", "EllipsoidJoint") and joint.find("SpatialTransform") is not None:
            axes = []
            for element in joint.find("SpatialTransform") or []:
                if element.tag != "TransformAxis":
                    continue
                label = element.get("name") or ""
                coordinate_names = (element.findtext("coordinates") or "").split()
                if len(coordinate_names) > 1:
                    raise self.fail(f"{what} {label}: a function of {len(coordinate_names)} coordinates is not supported")
                axis = self.numbers(element.findtext("axis"), f"{what} {label} axis", 3)
                norm = float(np.linalg.norm(axis))
                if norm == 0.0:
                    raise self.fail(f"{what} {label} axis is zero")
                function = self.function_in(element, f"{what} {label}")
                axes.append(TransformAxis(label.startswith("rotation"), axis / norm,
                                          coordinate_names[0] if coordinate_names else None, function))
            axes.sort(key=lambda a: not a.rotation)  # rotations first, order kept (stable sort)
            return tuple(axes)
        if kind not in _FIXED_AXES:
            raise self.fail(f"{what}: unsupported joint type {kind}")
        rotations, translations = _FIXED_AXES[kind]
        if len(names) != len(rotations) + len(translations):
            raise self.fail(f"{what}: a {kind} has {len(rotations) + len(translations)} coordinates, found {len(names)}")
        identity = Linear(1.0, 0.0)
        out = [TransformAxis(True, _AXIS[a], names[i], identity) for i, a in enumerate(rotations)]
        out += [TransformAxis(False, _AXIS[a], names[len(rotations) + i], identity) for i, a in enumerate(translations)]
        return tuple(out)

    def frame(self, joint: ET.Element, socket: str, what: str) -> tuple[str, np.ndarray, np.ndarray]:
        """(body, body_R_frame, body_p_frame) of an OpenSim 4 joint's parent or child socket."""
        target = (joint.findtext(socket) or "").strip()
        if not target:
            raise self.fail(f"joint {joint.get('name')} has no {socket}")
        for frame in joint.iter("PhysicalOffsetFrame"):
            if frame.get("name") == target.split("/")[-1]:
                body = _body_name(frame.findtext("socket_parent") or "")
                p = self.numbers(frame.findtext("translation") or "0 0 0", f"joint {joint.get('name')} {what} translation", 3)
                angles = self.numbers(frame.findtext("orientation") or "0 0 0", f"joint {joint.get('name')} {what} orientation", 3)
                return body, body_fixed_xyz(angles), p
        return _body_name(target), np.eye(3), np.zeros(3)


def _body_name(path: str) -> str:
    name = [part for part in path.strip().split("/") if part and part != ".."]
    return name[-1] if name else GROUND


def read_osim_model(path: str | Path) -> SourceModel:
    """The kinematic tree of an OpenSim model file (module doc)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise MotionFileError(path, "source model not found") from None
    except (ET.ParseError, IsADirectoryError) as exc:
        raise MotionFileError(path, f"not a readable OpenSim model ({exc})") from None
    reader = _Reader(path)
    model = root.find("Model")
    if model is None:
        raise reader.fail("no <Model> element: not an OpenSim model file")
    joints: dict[str, SourceJoint] = {}
    coordinates: dict[str, SourceCoordinate] = {}
    joint_set = model.find("JointSet/objects")
    elements: list[tuple[ET.Element, str | None]]
    if joint_set is not None:  # OpenSim 4
        elements = [(j, None) for j in joint_set if j.tag in JOINT_KINDS]
    else:  # OpenSim 3: <Body><Joint><CustomJoint> under the BodySet
        elements = [(j, body.get("name")) for body in model.iterfind("BodySet/objects/Body")
                    for holder in body.findall("Joint") for j in holder if j.tag in JOINT_KINDS]
    for element, child_body in elements:
        name = element.get("name") or ""
        names_elements = reader.coordinates(element, name)
        names = [n for n, _ in names_elements]
        axes = reader.transform_axes(element, element.tag, names)
        if child_body is None:
            parent, parent_R, parent_p = reader.frame(element, "socket_parent_frame", "parent frame")
            child, child_R, child_p = reader.frame(element, "socket_child_frame", "child frame")
        else:
            parent = _body_name(element.findtext("parent_body") or GROUND)
            child = child_body
            parent_p = reader.numbers(element.findtext("location_in_parent") or "0 0 0", f"joint {name} location_in_parent", 3)
            parent_R = body_fixed_xyz(reader.numbers(element.findtext("orientation_in_parent") or "0 0 0",
                                                     f"joint {name} orientation_in_parent", 3))
            child_p = reader.numbers(element.findtext("location") or "0 0 0", f"joint {name} location", 3)
            child_R = body_fixed_xyz(reader.numbers(element.findtext("orientation") or "0 0 0", f"joint {name} orientation", 3))
        joints[child] = SourceJoint(name, element.tag, parent, child, parent_R, parent_p, child_R, child_p, axes)
        rotational = {a.coordinate for a in axes if a.rotation}
        for coord_name, coord in names_elements:
            default = float(reader.numbers(coord.findtext("default_value") or "0", f"coordinate {coord_name} default_value", 1)[0])
            lower, upper = reader.numbers(coord.findtext("range") or "-1e9 1e9", f"coordinate {coord_name} range", 2)
            motion = (coord.findtext("motion_type") or "").strip()
            coordinates[coord_name] = SourceCoordinate(
                coord_name, name, default, float(lower), float(upper),
                (coord.findtext("locked") or "false").strip().lower() == "true",
                motion == "rotational" if motion else coord_name in rotational)
    couplers = []
    for constraint in model.iter("CoordinateCouplerConstraint"):
        independent = (constraint.findtext("independent_coordinate_names") or "").split()
        dependent = (constraint.findtext("dependent_coordinate_name") or "").strip()
        holder = constraint.find("coupled_coordinates_function")
        if len(independent) != 1 or not dependent or holder is None:
            continue  # a coupling of several coordinates: its dependent takes its default (noted by the mapping)
        scale = float(reader.numbers(constraint.findtext("scale_factor") or "1", f"constraint {constraint.get('name')} scale_factor", 1)[0])
        couplers.append(SourceCoupler(dependent, independent[0], reader.function_in(holder, f"constraint {constraint.get('name')}"), scale))
    if not joints:
        raise reader.fail("no joints found")
    bodies = {body.name: body for body in (_body(reader, element) for element in model.iterfind("BodySet/objects/Body"))
              if body is not None}
    return SourceModel(model.get("name") or path.stem, str(path), joints, coordinates, tuple(couplers), bodies)


def _body(reader: _Reader, element: ET.Element) -> SourceBody | None:
    """A Body's mass, mass centre and inertia (OpenSim 4: ``<inertia>`` xx yy zz xy xz yz; OpenSim 3:
    ``inertia_xx`` ...); None for a body without a mass."""
    name = element.get("name") or ""
    if element.findtext("mass") is None:
        return None
    mass = float(reader.numbers(element.findtext("mass"), f"body {name} mass", 1)[0])
    com = reader.numbers(element.findtext("mass_center") or "0 0 0", f"body {name} mass_center", 3)
    if element.findtext("inertia") is not None:
        xx, yy, zz, xy, xz, yz = reader.numbers(element.findtext("inertia"), f"body {name} inertia", 6)
    else:
        xx, yy, zz, xy, xz, yz = (float(reader.numbers(element.findtext(f"inertia_{k}") or "0", f"body {name} inertia_{k}", 1)[0])
                                  for k in ("xx", "yy", "zz", "xy", "xz", "yz"))
    inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    return SourceBody(name, mass, com, inertia)
