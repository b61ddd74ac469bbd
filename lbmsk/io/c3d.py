"""C3D files through ``ezc3d`` (``pip install 'lbmsk[c3d]'``): markers and force plates, in lbmsk's ground.

C3D is a binary format with many vendor variants (integer or float data, Intel/DEC/MIPS processors,
parameter groups beyond 255 labels), so the file is read by the maintained ``ezc3d`` and only the
interpretation is lbmsk's:

- **Markers** (:func:`read_c3d_markers`): POINT data, POINT:UNITS (mm, cm, m) converted to m. A sample
  with residual < 0 (the C3D "invalid" flag), a non-finite coordinate or exactly (0, 0, 0) (older
  software's gap) is NaN; residuals are kept (in m). Labels come from POINT:LABELS (and LABELS2, ...);
  Vicon's model outputs (the labels POINT:ANGLES, FORCES, MOMENTS, POWERS, SCALARS, REACTIONS list)
  are not markers and are left out; a single common ``Subject:`` prefix is removed.
- **Force plates** (:func:`read_c3d_force_plates`): FORCE_PLATFORM types 2 and 4 (:mod:`lbmsk.io.force_plates`
  has the equations); the analog samples come from ezc3d already scaled, ``(value - |OFFSET|) * SCALE *
  GEN_SCALE`` from ANALOG:OFFSET/SCALE/GEN_SCALE. Moment channels are in ANALOG:UNITS when that says
  N*mm or N*m, else N times POINT:UNITS (as ezc3d assumes). The loads are kept at the analog rate: inverse
  dynamics low-passes each load at its own rate and resamples it onto the motion's time base.
- **Times**: frame k of the points is at ``(first_frame + k) / POINT rate`` s (ezc3d's 0-based first
  frame), analog sample j at ``first_frame / POINT rate + j / ANALOG rate``, so both share one clock.
- **Lab -> ground**: an explicit ``ground_R_lab`` (an axis spec such as ``'y,z,x'``, see
  :func:`lbmsk.io.lab_axes.ground_R_lab`, or a 3x3 rotation) or, when None, the file's POINT:X_SCREEN
  and Y_SCREEN: Y_SCREEN (the axis drawn upwards) is ground Y, X_SCREEN ground X, Z their cross product.
  That convention is used only when it is unambiguous and consistent with the data (markers above the
  floor, plate normals vertical); otherwise a :class:`~lbmsk.errors.MarkerFileError` asks for the axes.
  The horizontal heading only moves the pelvis' global coordinates, never the joint moments.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from lbmsk.errors import (
    ArgumentError,
    ExternalLoadsWarning,
    InputError,
    MarkerFileError,
)
from lbmsk.io.body_names import model_body
from lbmsk.io.force_plates import (
    DEFAULT_COP_THRESHOLD_N,
    PlateLoads,
    assign_by_markers,
    foot_marker_labels,
    plate_frame,
    plate_loads,
)
from lbmsk.io.lab_axes import ground_R_lab as rotation_from_spec
from lbmsk.model.loads import ExternalForce
from lbmsk.model.markers import MarkerTrajectories

__all__ = ["parse_plate_map", "read_c3d_force_plates", "read_c3d_markers", "read_c3d_plates"]

LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
SUPPORTED_PLATE_TYPES = (2, 4)
LAB_AXES_OPTION = "give the lab axes (--lab-axes / ground_R_lab, e.g. 'y,z,x' for a Z-up lab walking along +y)"
_MODEL_OUTPUT_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")


def _ezc3d():
    try:
        import ezc3d
    except ImportError:
        raise InputError("reading C3D files needs ezc3d: pip install 'lbmsk[c3d]'") from None
    return ezc3d


def _open(path: Path):
    if not path.is_file():
        raise MarkerFileError(path, "file not found")
    try:
        return _ezc3d().c3d(str(path))
    except (RuntimeError, ValueError, OSError, IndexError) as exc:
        raise MarkerFileError(path, f"not a readable C3D file ({str(exc).strip() or type(exc).__name__})") from None


def _value(c3d, group: str, name: str):
    params = c3d["parameters"]
    if group not in params or name not in params[group]:
        return None
    return params[group][name]["value"]


def _strings(c3d, group: str, name: str) -> list[str]:
    """A string parameter and its continuations (LABELS, LABELS2, LABELS3, ...)."""
    out: list[str] = []
    for suffix in ["", *map(str, range(2, 100))]:
        value = _value(c3d, group, name + suffix)
        if value is None:
            break
        out += [str(item).strip() for item in np.ravel(value)]
    return out


def _length_scale(path: Path, c3d, override: str | None) -> float:
    units = override if override is not None else next(iter(_strings(c3d, "POINT", "UNITS")), "")
    units = units.strip().lower()
    if units not in LENGTH_UNITS:
        if override is not None:
            raise ArgumentError("point_units", f"'{override}' is not one of {', '.join(LENGTH_UNITS)}")
        said = f"POINT:UNITS is '{units}'" if units else "no POINT:UNITS"
        raise MarkerFileError(path, f"{said}; expected mm, cm or m (give point_units)")
    return LENGTH_UNITS[units]


def _point_clock(c3d) -> tuple[float, int]:
    header = c3d["header"]["points"]
    return float(header["frame_rate"]), int(header["first_frame"])


# ----------------------------------------------------------------------------------- lab frame


def _explicit_rotation(ground_R_lab) -> np.ndarray:
    if isinstance(ground_R_lab, str):
        return rotation_from_spec(ground_R_lab, "ground_R_lab")
    rotation = np.asarray(ground_R_lab, dtype=float)
    if rotation.shape != (3, 3) or not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6):
        raise ArgumentError("ground_R_lab", "must be an axis spec such as 'y,z,x' or a 3x3 rotation matrix")
    if np.linalg.det(rotation) < 0:
        raise ArgumentError("ground_R_lab", "is a reflection (it would mirror left and right)")
    return rotation


def _screen_axis(path: Path, name: str, text: str) -> np.ndarray:
    word = text.strip().upper()
    sign = -1.0 if word.startswith("-") else 1.0
    axis = word.lstrip("+-")
    if axis not in ("X", "Y", "Z"):
        raise MarkerFileError(path, f"POINT:{name} is '{text}', not an axis; {LAB_AXES_OPTION}")
    vector = np.zeros(3)
    vector["XYZ".index(axis)] = sign
    return vector


MAX_PLATE_TILT_DEG = 10.0  # a force plate's normal this far off the up axis: the axes are wrong


def _median_height(lab_points: np.ndarray | None, up: np.ndarray) -> float | None:
    """Median height of the finite marker samples along ``up`` (file units), None without markers."""
    if lab_points is None:
        return None
    heights = np.asarray(lab_points).reshape(-1, 3) @ up
    heights = heights[np.isfinite(heights)]
    return float(np.median(heights)) if heights.size else None


def _tilted_plate(plate_corners: Sequence[np.ndarray], up: np.ndarray) -> tuple[int, float] | None:
    """(number from 1, tilt in deg) of the first plate whose normal is more than
    ``MAX_PLATE_TILT_DEG`` off ``up``; None when every plate is horizontal."""
    for number, corners in enumerate(plate_corners, start=1):
        normal = plate_frame(corners)[0][:, 2]
        tilt = float(np.degrees(np.arccos(min(1.0, abs(float(normal @ up))))))
        if tilt > MAX_PLATE_TILT_DEG:
            return number, tilt
    return None


def lab_rotation(path: Path, c3d, ground_R_lab=None, lab_points: np.ndarray | None = None,
                 plate_corners: Sequence[np.ndarray] = ()) -> np.ndarray:
    """ground_R_lab: the explicit one, or the file's screen convention when unambiguous and
    consistent with ``lab_points`` (any shape (..., 3), lab frame) and the plates' corners."""
    if ground_R_lab is not None:
        return _explicit_rotation(ground_R_lab)
    x_text, y_text = (next(iter(_strings(c3d, "POINT", name)), "") for name in ("X_SCREEN", "Y_SCREEN"))
    if not x_text or not y_text:
        raise MarkerFileError(path, f"the file does not say which lab axis is up (no POINT:X_SCREEN/Y_SCREEN); "
                              f"{LAB_AXES_OPTION}")
    x_axis, y_axis = _screen_axis(path, "X_SCREEN", x_text), _screen_axis(path, "Y_SCREEN", y_text)
    if abs(x_axis @ y_axis) > 0:
        raise MarkerFileError(path, f"POINT:X_SCREEN ({x_text}) and Y_SCREEN ({y_text}) name the same axis; "
                              f"{LAB_AXES_OPTION}")
    rotation = np.vstack([x_axis, y_axis, np.cross(x_axis, y_axis)])
    said = f"POINT:Y_SCREEN says {y_text} is up"
    height = _median_height(lab_points, y_axis)
    if height is not None and height < 0:
        raise MarkerFileError(path, f"{said} but the markers lie below the floor in that frame (median height "
                              f"{height:.3g} in file units); {LAB_AXES_OPTION}")
    tilted = _tilted_plate(plate_corners, y_axis)
    if tilted is not None:
        raise MarkerFileError(path, f"{said} but force plate {tilted[0]} is not horizontal in that frame; "
                              f"{LAB_AXES_OPTION}")
    return rotation


# ------------------------------------------------------------------------------------- markers


def _marker_arrays(path: Path, c3d, point_units: str | None):
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, m, n), file units
    labels = _strings(c3d, "POINT", "LABELS")[: points.shape[1]]
    if points.shape[1] == 0 or points.shape[2] == 0:
        raise MarkerFileError(path, "no marker (POINT) data")
    if len(labels) < points.shape[1]:
        raise MarkerFileError(path, f"POINT:LABELS names {len(labels)} of the {points.shape[1]} points")
    residual = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)[0].T  # (n, m)
    lab_p = np.transpose(points[:3], (2, 1, 0))  # (n, m, 3)
    gap = (residual < 0) | ~np.isfinite(lab_p).all(axis=2) | (lab_p == 0).all(axis=2)
    lab_p[gap] = np.nan
    residual = np.where(gap, np.nan, residual)
    outputs = {label for group in _MODEL_OUTPUT_GROUPS for label in _strings(c3d, "POINT", group)}
    keep = [i for i, label in enumerate(labels) if label and label not in outputs]
    labels = [labels[i] for i in keep]
    prefixes = {label.rsplit(":", 1)[0] for label in labels if ":" in label}
    if len(prefixes) == 1 and all(":" in label for label in labels):
        stripped = [label.rsplit(":", 1)[1] for label in labels]
        if len(set(stripped)) == len(stripped):
            labels = stripped
    seen: set[str] = set()
    for label in labels:
        if label in seen:
            raise MarkerFileError(path, f"marker label '{label}' appears twice in POINT:LABELS")
        seen.add(label)
    return tuple(labels), lab_p[:, keep], residual[:, keep], _length_scale(path, c3d, point_units)


def read_c3d_markers(path: str | os.PathLike[str], ground_R_lab=None, *, point_units: str | None = None) -> MarkerTrajectories:
    """Marker trajectories of a C3D file in m, in lbmsk's ground (see the module docstring).

    ``ground_R_lab``: lab -> ground as an axis spec ('y,z,x') or a 3x3 rotation; None: the file's
    POINT:X_SCREEN/Y_SCREEN when unambiguous, else MarkerFileError asking for it. ``point_units``
    overrides POINT:UNITS. Raises MarkerFileError (exit 2) naming the file for an unreadable file,
    no markers, bad units or duplicate labels.
    """
    path = Path(path)
    c3d = _open(path)
    labels, lab_p, residual, scale = _marker_arrays(path, c3d, point_units)
    rotation = lab_rotation(path, c3d, ground_R_lab, lab_p)
    rate, first = _point_clock(c3d)
    if rate <= 0:
        raise MarkerFileError(path, f"POINT rate is {rate:g} Hz")
    time = (first + np.arange(lab_p.shape[0])) / rate
    return MarkerTrajectories(time, labels, scale * lab_p @ rotation.T, scale * residual, path)


# -------------------------------------------------------------------------------- force plates


def _plate_count(path: Path, c3d) -> int:
    used = _value(c3d, "FORCE_PLATFORM", "USED")
    count = int(np.ravel(used)[0]) if used is not None and np.size(used) else 0
    if count == 0:
        raise MarkerFileError(path, "no force plates (no FORCE_PLATFORM parameters, or FORCE_PLATFORM:USED is 0)")
    return count


def _plate_corners(path: Path, c3d, scale: float) -> list[np.ndarray]:
    """(4, 3) lab corners in m of every plate."""
    count = _plate_count(path, c3d)
    corners = _value(c3d, "FORCE_PLATFORM", "CORNERS")
    try:
        array = np.asarray(corners, dtype=float).reshape(3, 4, -1)
        out = [array[:, :, k].T * scale for k in range(count)]
        for item in out:
            plate_frame(item)
        return out
    except (TypeError, ValueError, IndexError):
        raise MarkerFileError(path, f"FORCE_PLATFORM:CORNERS does not hold 4 corners for each of "
                              f"the {count} plates") from None


def _moment_scale(c3d, channel: int, length_scale: float) -> float:
    units = _strings(c3d, "ANALOG", "UNITS")
    unit = units[channel].lower().replace(".", "").replace("*", "").replace(" ", "").replace("·", "") \
        if channel < len(units) else ""
    return {"nmm": 1e-3, "nm": 1.0}.get(unit, length_scale)


def read_c3d_plates(path: str | os.PathLike[str], ground_R_lab=None, *,
                    threshold: float = DEFAULT_COP_THRESHOLD_N, point_units: str | None = None,
                    check_axes: bool = True) -> list[PlateLoads]:
    """Every force plate of a C3D file: force, centre of pressure and free moment in ground, at
    the analog rate (:class:`lbmsk.io.force_plates.PlateLoads`). ``threshold`` N of normal force
    below which the COP is undefined (force and free moment 0, point at the plate centre).
    MarkerFileError (exit 2) naming the file and plate for a file without plates, a plate type
    other than 2 or 4, or channels/parameters that do not fit. An explicit ``ground_R_lab`` is
    checked against the data as the file's own convention is (:func:`check_explicit_axes`) unless
    ``check_axes`` is False."""
    path = Path(path)
    c3d = _open(path)
    scale = _length_scale(path, c3d, point_units)
    corners = _plate_corners(path, c3d, scale)
    count = len(corners)
    types = np.ravel(_value(c3d, "FORCE_PLATFORM", "TYPE") if _value(c3d, "FORCE_PLATFORM", "TYPE") is not None else [])
    origins = _value(c3d, "FORCE_PLATFORM", "ORIGIN")
    channels = _value(c3d, "FORCE_PLATFORM", "CHANNEL")
    analogs = np.asarray(c3d["data"]["analogs"], dtype=float)[0]  # (channels, samples), physical units
    try:
        origins = np.asarray(origins, dtype=float).reshape(3, -1)
        channels = np.asarray(channels, dtype=int)
        if channels.ndim == 1:  # one plate, or a flat array: column-major like every C3D array
            channels = channels.reshape(-1, max(count, 1), order="F")
        if types.size < count or origins.shape[1] < count or channels.shape[0] < 6:
            raise ValueError
    except (TypeError, ValueError):
        raise MarkerFileError(path, f"FORCE_PLATFORM TYPE/ORIGIN/CHANNEL do not describe {count} plates") from None
    points_rate, first = _point_clock(c3d)
    analog_rate = float(c3d["header"]["analogs"]["frame_rate"])
    if analog_rate <= 0 or analogs.shape[1] == 0:
        raise MarkerFileError(path, "force plates but no analog samples")
    start = first / points_rate if points_rate > 0 else int(c3d["header"]["analogs"]["first_frame"]) / analog_rate
    time = start + np.arange(analogs.shape[1]) / analog_rate
    plates = []
    for k in range(count):
        number, plate_type = k + 1, int(types[k])
        if plate_type not in SUPPORTED_PLATE_TYPES:
            raise MarkerFileError(path, f"force plate {number} is of type {plate_type}; types 2 and 4 are supported")
        index = channels[:6, k] - 1
        if index.min() < 0 or index.max() >= analogs.shape[0]:
            raise MarkerFileError(path, f"force plate {number}: FORCE_PLATFORM:CHANNEL {list(index + 1)} is outside "
                                  f"the {analogs.shape[0]} analog channels")
        cal = _cal_matrix(path, c3d, number, k) if plate_type == 4 else None
        plates.append(plate_loads(number, plate_type, time, analogs[index].T, corners[k], origins[:, k] * scale, cal,
                                  threshold, _moment_scale(c3d, int(index[3]), scale)))
    marker_points = None
    if np.asarray(c3d["data"]["points"]).size:
        marker_points = np.transpose(np.asarray(c3d["data"]["points"], dtype=float)[:3], (2, 1, 0))
        marker_points = np.where((marker_points == 0).all(axis=2, keepdims=True), np.nan, marker_points)
    rotation = lab_rotation(path, c3d, ground_R_lab, marker_points, corners)
    rotated = [plate.rotated(rotation) for plate in plates]
    if ground_R_lab is not None and check_axes:
        check_explicit_axes(path, ground_R_lab, rotation, marker_points, corners, rotated)
    return rotated


def check_explicit_axes(path: Path, spec, rotation: np.ndarray, lab_points: np.ndarray | None,
                        plate_corners: Sequence[np.ndarray], plates: Sequence[PlateLoads]) -> None:
    """MarkerFileError when explicit lab axes contradict the file's data, as the file's own wrong
    convention does (:func:`lab_rotation`): the markers' median height below the floor, a plate whose
    normal is more than 10 deg off the up axis, or a loaded plate whose force does not point up
    (its median vertical component below half its median magnitude over the contact samples)."""
    said = f"--lab-axes {spec!r}" if isinstance(spec, str) else "the given ground_R_lab"
    option = "(--allow-lab-axes-conflict overrules)"
    up = rotation[1]  # the lab axis that is ground Y
    height = _median_height(lab_points, up)
    if height is not None and height < 0:
        raise MarkerFileError(path, f"{said} puts the markers below the floor (median height {height:.3g} "
                              f"in file units, up = lab {_axis_name(up)}) {option}")
    tilted = _tilted_plate(plate_corners, up)
    if tilted is not None:
        raise MarkerFileError(path, f"{said} tilts force plate {tilted[0]} by {tilted[1]:.0f} deg from horizontal "
                              f"(up = lab {_axis_name(up)}) {option}")
    for plate in plates:
        if not plate.contact.any():
            continue
        force = plate.force[plate.contact]
        vertical, size = float(np.median(force[:, 1])), float(np.median(np.linalg.norm(force, axis=1)))
        if vertical < 0.5 * size:
            raise MarkerFileError(path, f"{said}: force plate {plate.number}'s force is not along the up axis "
                                  f"(median vertical {vertical:.4g} N of {size:.4g} N; up = lab {_axis_name(up)}) {option}")


def _axis_name(vector: np.ndarray) -> str:
    i = int(np.argmax(np.abs(vector)))
    return ("-" if vector[i] < 0 else "+") + "xyz"[i]


def _cal_matrix(path: Path, c3d, number: int, k: int) -> np.ndarray:
    value = _value(c3d, "FORCE_PLATFORM", "CAL_MATRIX")
    try:
        matrix = np.asarray(value, dtype=float).reshape(6, 6, -1)[:, :, k]
    except (TypeError, ValueError, IndexError):
        raise MarkerFileError(path, f"force plate {number} is of type 4 but FORCE_PLATFORM:CAL_MATRIX "
                              "has no 6x6 matrix for it") from None
    store = next(iter(_strings(c3d, "FORCE_PLATFORM", "MATRIX_STORE")), "").upper()
    return matrix.T if store == "BYROW" else matrix  # C3D stores by column (first index fastest) by default


# ----------------------------------------------------------------------------- plates -> feet


def parse_plate_map(text: str) -> dict[str, list[int]] | None:
    """The ``--grf-map`` of a C3D file: ``foot_r=1;foot_l=2`` (1-based plate numbers, several as
    ``foot_r=1,3``; OpenSim body names accepted) or ``auto`` (None: assign by foot markers)."""
    if text.strip().lower() == "auto":
        return None
    result: dict[str, list[int]] = {}
    for entry in (e.strip() for e in text.strip().rstrip(";").split(";")):
        body_name, sep, rest = entry.partition("=")
        body = model_body(body_name) if sep else None
        try:
            numbers = [int(item) for item in rest.split(",")]
        except ValueError:
            numbers = []
        if body is None or not numbers or min(numbers) < 1:
            raise ArgumentError("--grf-map", f"'{entry}': for a C3D file expected BODY=PLATE[,PLATE] with 1-based plate "
                                "numbers (e.g. foot_r=1;foot_l=2) or 'auto'")
        result.setdefault(body, []).extend(numbers)
    return result


def read_c3d_force_plates(path: str | os.PathLike[str], ground_R_lab=None,
                          plate_map: Mapping[str, int | Sequence[int]] | str | None = None, *,
                          threshold: float = DEFAULT_COP_THRESHOLD_N, max_distance: float = 0.25,
                          point_units: str | None = None, check_axes: bool = True) -> list[ExternalForce]:
    """The force plates of a C3D file as external loads on the feet (what ``lbmsk id --grf`` applies).

    ``plate_map``: body -> plate number(s) (1-based), or its ``--grf-map`` text; None or 'auto':
    each contact (normal force above ``threshold``) goes to the foot whose markers (named as in
    :func:`lbmsk.io.force_plates.foot_marker_labels`) stand nearest the centre of pressure, within
    ``max_distance`` m, so one plate stepped on by both feet is split between them. Force N, point
    (COP) m, torque (free moment) N*m, all in ground, at the analog rate. ``check_axes``: as
    :func:`read_c3d_plates`."""
    path = Path(path)
    plates = read_c3d_plates(path, ground_R_lab, threshold=threshold, point_units=point_units, check_axes=check_axes)
    if isinstance(plate_map, str):
        plate_map = parse_plate_map(plate_map)
    if plate_map is not None:
        return _mapped(path, plates, plate_map)
    try:
        markers = read_c3d_markers(path, ground_R_lab, point_units=point_units)
    except MarkerFileError as exc:
        raise MarkerFileError(path, str(exc).removeprefix(f"{path}: ") + "; assigning plates to feet needs foot markers, or give the plate map "
                              "(--grf-map foot_r=1;foot_l=2)") from None
    feet = foot_marker_labels(markers.labels)
    if not all(feet.values()):
        raise MarkerFileError(path, f"cannot tell the feet's markers apart (found right: {', '.join(feet['foot_r']) or 'none'}; "
                              f"left: {', '.join(feet['foot_l']) or 'none'}); give the plate map (--grf-map foot_r=1;foot_l=2)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN frames: the mean is NaN, skipped below
        positions = {body: np.nanmean(np.stack([markers.marker(label) for label in labels]), axis=0)
                     for body, labels in feet.items()}
    assignment = assign_by_markers(plates, markers.time, positions, path, max_distance)
    forces = []
    for plate in plates:
        for body in sorted({b for (n, _, _), b in assignment.items() if n == plate.number}):
            keep = np.zeros(plate.time.size, dtype=bool)
            for (n, start, stop), b in assignment.items():
                if n == plate.number and b == body:
                    keep[start:stop] = True
            forces.append(_external_force(plate, body, keep, path))
    return forces


def _mapped(path: Path, plates: list[PlateLoads], plate_map: Mapping[str, int | Sequence[int]]) -> list[ExternalForce]:
    forces, used = [], set()
    for body_name, numbers in plate_map.items():
        body = model_body(str(body_name))
        if body is None:
            raise ArgumentError("plate_map", f"body '{body_name}' has no counterpart in the lbmsk model")
        for number in [numbers] if isinstance(numbers, int) else numbers:
            if not 1 <= int(number) <= len(plates):
                raise MarkerFileError(path, f"the plate map names plate {number}; the file has {len(plates)} plate(s)")
            if int(number) in used:
                raise ArgumentError("plate_map", f"plate {number} is given to two bodies")
            used.add(int(number))
            plate = plates[int(number) - 1]
            forces.append(_external_force(plate, body, np.ones(plate.time.size, dtype=bool), path))
    for plate in plates:
        if plate.number not in used and plate.contact.any():
            warnings.warn(f"{path}: force plate {plate.number} is loaded but not in the plate map; it is not applied",
                          ExternalLoadsWarning, stacklevel=3)
    return forces


def _external_force(plate: PlateLoads, body: str, keep: np.ndarray, path: Path | None = None) -> ExternalForce:
    """The plate's loads on ``body`` where ``keep`` (zero force and free moment, centre point elsewhere)."""
    keep = keep & plate.contact
    force = np.where(keep[:, None], plate.force, 0.0)
    torque = np.where(keep[:, None], plate.free_moment, 0.0)
    point = np.where(keep[:, None], plate.cop, plate.centre)
    name = f"plate{plate.number}_{body}"
    return ExternalForce(name, body, plate.time.copy(), force, point, torque,
                         f"plate{plate.number}_force", f"plate{plate.number}_cop", f"plate{plate.number}_free_moment",
                         None if path is None else str(path))
