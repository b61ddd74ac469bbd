"""Motions in the model's coordinates, and the mapping from motion-file columns onto them.

A :class:`Motion` holds q(t) for the 20 coordinates in model order, SI units (m, rad), whatever the
file had: degrees are converted here, once. Columns map by name (decision 12). The ``opensim``
profile adds what OpenSim gait models (Gait2354, Gait2392, Rajagopal) need:

- ``subtalar_angle_s`` -> ``ankle_eversion_s`` with the sign flipped (subtalar + is inversion);
- ``ankle_adduction_s`` has no counterpart: zero, reported;
- ``mtp_angle_*``, ``*_beta`` and arm coordinates are reported as ignored;
- ``lumbar_extension``/``_bending``/``_rotation`` (any profile) become ``Motion.lumbar`` when the model has
  the upper body (``Subject(upper_body=True)``; absent ones 0, reported), else they are reported as
  ignored, saying why (the paper's model has no trunk);
- a coordinate beyond Table 4's range by more than 10 deg in more than 5 % of frames, where its
  negation is not, is refused (:func:`check_sign_conventions`): the source model's sign convention
  differs (Rajagopal's knee_angle is + in flexion);
- the pelvis translation is re-referenced from the source model's pelvis origin to ours (the lumbar
  joint centre) by aligning the mid-point of the hip joint centres:
  p_ours = p_source + ground_R_pelvis (hip_mid_source - hip_mid_ours), both hip mid-points in
  their pelvis frames (m). The source offset comes from ``source_hip_offset``, a ``.osim`` file, or
  Gait2392's generic (-0.0707, -0.0661, +-0.0835) m.

With ``source_model`` (a ``.osim`` file or a :class:`lbmsk.model.source_model.SourceModel`) names do
not matter: the source model poses its own segments and lbmsk's coordinates are their relative
rotations (:mod:`lbmsk.model.source_mapping`), whatever the profile.
"""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lbmsk.errors import ArgumentError, CoordinateMappingError, InputError, MotionFileError, PlausibilityWarning
from lbmsk.model.coordinates import BY_NAME, N_COORDINATES
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES
from lbmsk.model.motion import Motion
from lbmsk.model.rotations import zxy_matrix
from lbmsk.model.source_model import SourceModel

if TYPE_CHECKING:
    from lbmsk.model.multibody import Model

PROFILES = ("none", "opensim")
GAIT2392_HIP_OFFSET_M = np.array([-0.0707, -0.0661, 0.0835])  # right hip in Gait2392's pelvis frame
_OPENSIM_IGNORED = re.compile(
    r"^(mtp_angle_[rl]|subtalar_angle_[rl]_.*|lumbar_.*|.*_beta(_[rl])?|arm_(flex|add|rot)_[rl]|elbow_flex_[rl]|"
    r"pro_sup_[rl]|wrist_(flex|dev)_[rl]|knee_angle_[rl]_beta)$"
)


def hip_offset_from_osim(path: str | Path) -> np.ndarray:
    """The right hip joint centre in the source model's pelvis frame (m), read from an OpenSim
    model file (OpenSim 4 PhysicalOffsetFrame or OpenSim 3 location_in_parent)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise MotionFileError(path, "source model not found") from None
    except ET.ParseError as exc:
        raise MotionFileError(path, f"not a readable OpenSim model ({exc})") from None
    for joint in root.iter():
        if joint.get("name") != "hip_r":
            continue
        parent_frame = (joint.findtext("socket_parent_frame") or "").strip()
        for frame in joint.iter("PhysicalOffsetFrame"):
            if frame.get("name") == parent_frame and "pelvis" in (frame.findtext("socket_parent") or ""):
                return _vector(frame.findtext("translation"), path, "hip_r parent offset translation")
        location = joint.findtext("location_in_parent")
        if location is not None:
            return _vector(location, path, "hip_r location_in_parent")
    raise MotionFileError(path, "no hip_r joint with a pelvis offset found")


def _vector(text: str | None, path: Path, what: str) -> np.ndarray:
    try:
        values = np.array([float(x) for x in (text or "").split()])
    except ValueError:
        values = np.array([])
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise MotionFileError(path, f"{what} is not three finite numbers ({text!r})")
    return values


def pelvis_rotation_matrices(tilt: np.ndarray, list_: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """ground_R_pelvis, shape (n, 3, 3), for body-fixed rotations Z (tilt), X (list), Y (rotation)."""
    return zxy_matrix(np.stack([tilt, list_, rotation], axis=-1))


def motion_from_storage(storage, model: Model, *, profile: str = "none", missing: str = "error",
                        in_degrees: bool | None = None, source_hip_offset: Sequence[float] | None = None,
                        source_model: str | Path | None = None, allow_small_angles: bool = False) -> Motion:
    """Map a :class:`lbmsk.io.storage.Storage` onto the model's coordinates (see the module doc).

    ``missing``: "error" (a missing coordinate lists them all) or "zero". ``in_degrees`` overrides
    the file's header; a file that states no unit and no override is an error. Angles in degrees
    that all stay within +-3.2 deg while the pelvis moves are radians declared as degrees: a
    MotionFileError unless ``allow_small_angles`` (then noted in the motion).
    """
    if profile not in PROFILES:
        raise ArgumentError("profile", f"unknown profile '{profile}' (expected one of {', '.join(PROFILES)})")
    if missing not in ("error", "zero"):
        raise ArgumentError("missing", f"must be 'error' or 'zero', got '{missing}'")
    path = storage.path
    # deferred for start-up: lbmsk.io.external_loads 6 ms
    from lbmsk.io.external_loads import ground_reaction_columns

    forces = ground_reaction_columns(storage.column_names)
    if forces:  # before the missing-coordinate message, whose --missing zero would turn it into a still motion
        raise MotionFileError(path, f"its columns are ground reactions ({', '.join(forces[:3])}, ...): a force file, "
                              "not a motion (give it as --grf, or name it in an ExternalLoads XML)")
    stated = storage.units_stated
    if in_degrees is not None and stated is not None and bool(in_degrees) != stated:
        given, says = ("deg", "no") if in_degrees else ("rad", "yes")
        statement = f"inDegrees={says}" if storage.units_line else f"angles are in {'degrees' if stated else 'radians'}"
        raise MotionFileError(path, f"--units {given} contradicts the file's header ({statement}): "
                              "drop --units (it is for files that do not state their unit)", line=storage.units_line)
    degrees = storage.in_degrees if in_degrees is None else in_degrees
    if degrees is None:
        raise MotionFileError(path, "the file does not say whether angles are in degrees or radians: pass --units deg or --units rad")
    if source_model is not None:
        if source_hip_offset is not None:
            raise ArgumentError("source_hip_offset", "give source_model or source_hip_offset, not both")
        return motion_from_source_model(storage, model, source_model, degrees, missing, allow_small_angles)
    columns = {name: i for i, name in enumerate(storage.column_names)}
    n = storage.time.size
    q = np.zeros((n, N_COORDINATES))
    notes: list[str] = []
    absent: list[str] = []
    used: set[str] = set()
    unmeasured: list[str] = []
    angle_scale = math.pi / 180.0 if degrees else 1.0
    mapped_angles: list[str] = []
    for coord in BY_NAME.values():
        source, sign = coord.name, 1.0
        if not coord.translational and coord.name in columns:
            mapped_angles.append(coord.name)
        if coord.name not in columns and profile == "opensim":
            if coord.dof == "AEI" and f"subtalar_angle_{coord.side}" in columns:
                source, sign = f"subtalar_angle_{coord.side}", -1.0
                notes.append(f"{coord.name} = -{source} (subtalar + is inversion)")
            elif coord.dof == "AAA":
                notes.append(f"{coord.name}: no counterpart in OpenSim gait models, set to 0")
                unmeasured.append(coord.name)
                used.add(coord.name)
                continue
        if source not in columns:
            absent.append(coord.name)
            continue
        if source != coord.name and not coord.translational:
            mapped_angles.append(coord.name)
        used.add(source)
        values = storage.data[:, columns[source]]
        q[:, coord.index] = sign * values * (1.0 if coord.translational else angle_scale)
    if absent:
        if missing == "error":
            raise CoordinateMappingError(f"{path}: missing coordinate column(s) {', '.join(absent)} "
                                         "(use --missing zero to set them to 0, or --profile opensim for OpenSim gait models)")
        notes.append(f"missing, set to 0: {', '.join(absent)}")
    lumbar = _lumbar_columns(storage, columns, model, angle_scale, used, notes)
    ignored = [name for name in storage.column_names if name not in used]
    if ignored:
        unexpected = [name for name in ignored if profile != "opensim" or not _OPENSIM_IGNORED.match(name)]
        unexpected = [name for name in unexpected if name not in LUMBAR_COORDINATE_NAMES]  # reported with the reason
        notes.append(f"ignored columns: {', '.join(ignored)}")
        if unexpected and profile == "opensim":
            notes.append(f"unrecognised columns (ignored): {', '.join(unexpected)}")
    if profile == "opensim" or source_hip_offset is not None:
        if source_hip_offset is not None:
            hip_source = np.asarray(source_hip_offset, dtype=float)
            if hip_source.shape != (3,) or not np.all(np.isfinite(hip_source)):
                raise ArgumentError("source_hip_offset", f"must be three finite numbers (m), got {source_hip_offset!r}")
            origin = "given offset"
        else:
            hip_source, origin = GAIT2392_HIP_OFFSET_M, "Gait2392 generic"
        q[:, :3] = rereference_pelvis(q, hip_source, model.anthropometry.hip_joint_centre("r"))
        notes.append(f"pelvis translation re-referenced to the lumbar joint centre (source right hip at "
                     f"{hip_source[0]:.4f} {hip_source[1]:.4f} {hip_source[2]:.4f} m, {origin})")
    if degrees:
        note = check_angles_not_radians(q, mapped_angles, storage, allow_small_angles)
        if note:
            notes.append(note)
    if profile == "opensim":
        check_sign_conventions(q, storage.time, model, path, unmeasured)
    check_plausible_angles(q, storage.time, model, path)
    return Motion(storage.time.copy(), q, source=path, notes=notes, unmeasured=tuple(unmeasured), lumbar=lumbar,
                  lumbar_origin="" if lumbar is None else LUMBAR_FROM_COLUMNS)


LUMBAR_FROM_COLUMNS = "motion columns (lumbar_extension, lumbar_bending, lumbar_rotation)"
LUMBAR_FROM_SOURCE = "source model (its torso orientation relative to lbmsk's pelvis)"
NO_UPPER_BODY = "the model has no upper body to pose (the --upper-body model uses them)"


def _lumbar_columns(storage, columns: dict[str, int], model: Model, angle_scale: float, used: set[str],
                    notes: list[str]) -> np.ndarray | None:
    """The lumbar angles (n, 3) rad from the file's lumbar_* columns when the model has the upper body
    (marking them used; absent ones 0, noted); None otherwise (noting why a lumbar column is ignored)."""
    present = [name for name in LUMBAR_COORDINATE_NAMES if name in columns]
    if not present:
        return None
    if model.anthropometry.upper_body is None:
        notes.append(f"{', '.join(present)} ignored: {NO_UPPER_BODY}")
        return None
    lumbar = np.zeros((storage.time.size, len(LUMBAR_COORDINATE_NAMES)))
    for k, name in enumerate(LUMBAR_COORDINATE_NAMES):
        if name in columns:
            lumbar[:, k] = storage.data[:, columns[name]] * angle_scale
            used.add(name)
    absent = [name for name in LUMBAR_COORDINATE_NAMES if name not in columns]
    absent_note = f"; absent, set to 0: {', '.join(absent)}" if absent else ""
    notes.append(f"lumbar angles from the motion's columns ({', '.join(present)}){absent_note}")
    wild = np.argwhere(np.abs(lumbar) > IMPOSSIBLE_ANGLE_RAD)
    if wild.size:
        k, j = (int(i) for i in wild[0])
        raise MotionFileError(storage.path, f"{LUMBAR_COORDINATE_NAMES[j]} = {math.degrees(lumbar[k, j]):.4g} deg at frame {k} "
                              f"(t = {storage.time[k]:g} s) is beyond any joint's reach (|angle| > 360 deg): "
                              "are degrees labelled as radians, or is the frame corrupt?", column=LUMBAR_COORDINATE_NAMES[j])
    return lumbar


def motion_from_source_model(storage, model: Model, source_model: str | Path | SourceModel, in_degrees: bool,
                             missing: str = "error", allow_small_angles: bool = False) -> Motion:
    """Map a storage of a source model's coordinates onto lbmsk's through the source model's
    segments (:mod:`lbmsk.model.source_mapping`): whatever the names and sign conventions."""
    # deferred for start-up: lbmsk.io.osim_model 20 ms, lbmsk.model.source_mapping 5 ms
    from lbmsk.io.osim_model import read_osim_model
    from lbmsk.model.source_mapping import map_source_coordinates

    source = source_model if isinstance(source_model, SourceModel) else read_osim_model(source_model)
    angle_scale = math.pi / 180.0 if in_degrees else 1.0
    values = {}
    for i, name in enumerate(storage.column_names):
        coord = source.coordinates.get(name)
        if coord is not None:
            values[name] = storage.data[:, i] * (angle_scale if coord.rotational else 1.0)
    for name, value in values.items():  # before posing: rotation matrices wrap angles, hiding the unit
        if not source.coordinates[name].rotational:
            continue
        wild = np.flatnonzero(np.abs(value) > IMPOSSIBLE_ANGLE_RAD)
        if wild.size:
            k = int(wild[0])
            raise MotionFileError(storage.path, f"{name} = {math.degrees(value[k]):.4g} deg at frame {k} "
                                  f"(t = {storage.time[k]:g} s) is beyond any joint's reach (|angle| > 360 deg): "
                                  "are degrees labelled as radians, or is the frame corrupt?", column=name)
    if not values:
        raise CoordinateMappingError(f"{storage.path}: no column names a coordinate of the source model {source.source} "
                                     f"(columns: {', '.join(storage.column_names[:8])}{', ...' if len(storage.column_names) > 8 else ''})")
    anthropometry = model.anthropometry
    mapping = map_source_coordinates(source, values, {s: anthropometry.hip_joint_centre(s) for s in ("r", "l")}, missing,
                                     upper_body=anthropometry.upper_body is not None)
    ignored = [name for name in storage.column_names if name not in values]
    notes = list(mapping.notes)
    if ignored:
        notes.append(f"columns that are not coordinates of the source model (ignored): {', '.join(ignored)}")
    unused = sorted(set(values) - set(mapping.counterparts) - set(mapping.constant) - set(mapping.lumbar_coordinates))
    trunk = [name for name in unused if name in LUMBAR_COORDINATE_NAMES and anthropometry.upper_body is None]
    unused = [name for name in unused if name not in trunk]
    if unused:
        notes.append(f"source coordinates that move no segment lbmsk maps (ignored): {', '.join(unused)}")
    if trunk:
        notes.append(f"{', '.join(trunk)} ignored: {NO_UPPER_BODY}")
    counterparts = {target: (name, gain) for name, (target, gain) in mapping.counterparts.items()}
    if in_degrees:  # the same unit check as the name mapping, on the angles the source model moves
        angles = [target for target in counterparts if not BY_NAME[target].translational]
        note = check_angles_not_radians(mapping.q, angles, storage, allow_small_angles)
        if note:
            notes.append(note)
    check_plausible_angles(mapping.q, storage.time, model, storage.path)
    return Motion(storage.time.copy(), mapping.q, source=storage.path, notes=notes, unmeasured=mapping.unmeasured,
                  counterparts=counterparts, lumbar=mapping.lumbar,
                  lumbar_origin="" if mapping.lumbar is None else LUMBAR_FROM_SOURCE)


# An angle beyond any joint's reach: the data are in degrees labelled radians, or corrupt.
IMPOSSIBLE_ANGLE_RAD = 2.0 * math.pi
# How far beyond Table 4's range of motion an angle may go before it is reported (measurement
# error and soft-tissue artefact put real data a little outside the population ROM).
ROM_MARGIN_RAD = math.radians(30.0)


# Radians read as degrees: a walk's or squat's joints swing by 0.3-2 rad, which read as degrees are
# 0.3-2 "deg"; no real movement keeps every joint within 3.2 deg (pi rad as degrees) while the pelvis travels.
SMALL_ANGLE_LIMIT_DEG = 3.2
MOVING_PELVIS_M = 0.05  # range of the pelvis translation above which the body is moving, not posed


def check_angles_not_radians(q: np.ndarray, angles: Sequence[str], storage, allow: bool = False) -> str | None:
    """MotionFileError (naming file, header line, the largest angle's column and value) when every
    rotational coordinate mapped from a degrees file (``angles``, q in rad) stays within
    +-``SMALL_ANGLE_LIMIT_DEG`` while the pelvis translates by more than ``MOVING_PELVIS_M``:
    radians declared as degrees. With ``allow`` the same text is returned as a note instead."""
    if len(angles) < 3 or q.shape[0] < 2:
        return None
    index = [BY_NAME[name].index for name in angles]
    values = np.degrees(np.abs(q[:, index]))
    largest = float(values.max())
    travel = float(np.linalg.norm(np.ptp(q[:, :3], axis=0)))
    if largest > SMALL_ANGLE_LIMIT_DEG or travel <= MOVING_PELVIS_M:
        return None
    frame, column = np.unravel_index(int(np.argmax(values)), values.shape)
    name = angles[int(column)]
    statement = "inDegrees=yes" if storage.units_line else "the angles are in degrees"
    message = (f"every angle stays within {SMALL_ANGLE_LIMIT_DEG:g} deg (largest {name} = {largest:.3g} deg at frame "
               f"{int(frame)}) while the pelvis moves {travel:.3g} m: are radians declared as degrees ({statement})?")
    if not allow:
        raise MotionFileError(storage.path, f"{message} (--allow-small-angles overrules)", line=storage.units_line,
                              column=name)
    return f"check overruled, --allow-small-angles: {message}"


def check_plausible_angles(q: np.ndarray, time: np.ndarray, model: Model, source: object = None) -> None:
    """MotionFileError for a rotational coordinate beyond +-2 pi rad (naming coordinate, frame and
    value); a :class:`PlausibilityWarning` for one beyond Table 4's range of motion by more than
    ``ROM_MARGIN_RAD`` (30 deg). Pelvis rotations have no range of motion and are checked only for 2 pi."""
    where = source or "motion"
    lower, upper = model.pin_model.lowerPositionLimit, model.pin_model.upperPositionLimit
    for coord in BY_NAME.values():
        if coord.translational:
            continue
        values = q[:, coord.index]
        wild = np.flatnonzero(np.abs(values) > IMPOSSIBLE_ANGLE_RAD)
        if wild.size:
            k = int(wild[0])
            raise MotionFileError(where, f"{coord.name} = {math.degrees(values[k]):.4g} deg at frame {k} "
                                  f"(t = {time[k]:g} s) is beyond any joint's reach (|angle| > 360 deg): "
                                  "are degrees labelled as radians, or is the frame corrupt?", column=coord.name)
        if coord.joint == "pelvis":
            continue
        lo, hi = lower[coord.index] - ROM_MARGIN_RAD, upper[coord.index] + ROM_MARGIN_RAD
        outside = np.flatnonzero((values < lo) | (values > hi))
        if outside.size:
            k = int(outside[0])
            warnings.warn(f"{where}: {coord.name} = {math.degrees(values[k]):.1f} deg at frame {k} (t = {time[k]:g} s) "
                          f"is more than 30 deg outside the range of motion [{math.degrees(lower[coord.index]):.0f}, "
                          f"{math.degrees(upper[coord.index]):.0f}] deg ({outside.size} frames in all)",
                          PlausibilityWarning, stacklevel=3)


# A name-mapped coordinate this far beyond Table 4's range in more than this share of frames is an
# error, not measurement noise: the source model's sign convention differs (Rajagopal's knee_angle is
# + in flexion, lbmsk's + in extension). Real walks stay within a few degrees of the range.
SIGN_MARGIN_RAD = math.radians(10.0)
SIGN_SHARE = 0.05


def check_sign_conventions(q: np.ndarray, time: np.ndarray, model: Model, source: object = None,
                           skip: Sequence[str] = ()) -> None:
    """CoordinateMappingError when a name-mapped joint coordinate is beyond its Table 4 range by
    more than ``SIGN_MARGIN_RAD`` (10 deg) in more than ``SIGN_SHARE`` (5 %) of the frames while its
    negation is not (a reversed sign convention), naming the coordinate, how far, how often and the
    likely convention (the remedy: --source-model)."""
    # deferred for start-up: lbmsk.resources 1 ms
    from lbmsk.resources import read_table

    lower, upper = model.pin_model.lowerPositionLimit, model.pin_model.upperPositionLimit
    words = {(row["dof"], row["direction_sign"]): row["direction_name"].lower() for row in read_table("joints.csv")}
    found = []
    for coord in BY_NAME.values():
        if coord.translational or coord.joint == "pelvis" or coord.name in skip:
            continue
        lo, hi = lower[coord.index], upper[coord.index]

        def beyond(values: np.ndarray) -> np.ndarray:
            return np.maximum(np.maximum(lo - values, values - hi), 0.0)  # noqa: B023 (called at once)

        values = q[:, coord.index]
        out = beyond(values)
        share = float(np.mean(out > SIGN_MARGIN_RAD)) if values.size else 0.0
        # Only a reversed sign convention is an error: with the sign flipped the values fit the range.
        # A motion beyond the population range the other way (running hips pass Table 4's -18 deg of
        # extension) keeps check_plausible_angles' warning.
        if share > SIGN_SHARE and float(np.mean(beyond(-values) > SIGN_MARGIN_RAD)) <= SIGN_SHARE:
            found.append((coord, float(np.max(out)), share, lo, hi))
    if not found:
        return
    coord, worst, share, lo, hi = found[0]
    joint = coord.name.rsplit("_", 1)[0].replace("_angle", "").replace("_", " ")
    hint = (f"the source model's {joint} is probably + in {words.get((coord.dof, '-'), 'the other direction')} "
            f"(lbmsk: + in {words.get((coord.dof, '+'), '?')})")
    others = "".join(f"; also {c.name} ({math.degrees(w):.0f} deg, {s:.0%})" for c, w, s, *_ in found[1:])
    raise CoordinateMappingError(
        f"{source or 'motion'}: {coord.name} is {math.degrees(worst):.0f} deg beyond its range "
        f"[{math.degrees(lo):.0f}, {math.degrees(hi):.0f}] deg in {share:.0%} of frames: {hint}; "
        f"give --source-model MODEL.osim{others}")


def rereference_pelvis(q: np.ndarray, hip_source_right: np.ndarray, hip_ours_right: np.ndarray) -> np.ndarray:
    """New pelvis translations (n, 3) so that the hip mid-points coincide (module doc)."""
    offset = np.array([hip_source_right[0] - hip_ours_right[0], hip_source_right[1] - hip_ours_right[1], 0.0])
    rotations = pelvis_rotation_matrices(q[:, 3], q[:, 4], q[:, 5])
    return q[:, :3] + rotations @ offset


def read_motion(path: str | Path, model: Model, **options) -> Motion:
    """Read a motion file (.mot, .sto, .csv) and map it (options as :func:`motion_from_storage`)."""
    # deferred for start-up: lbmsk.io.storage_reader 15 ms
    from lbmsk.io.storage_reader import read_storage

    return motion_from_storage(read_storage(path), model, **options)


def check_reference_columns(columns: Sequence[str], coordinates: Sequence[str], source: object) -> None:
    """InputError naming the file when a tracked coordinate has no column in the reference."""
    missing = [c for c in coordinates if c not in columns]
    if missing:
        raise InputError(f"{source}: the reference has no column for {', '.join(missing)} (tracked coordinates "
                         f"need one each; columns: {', '.join(columns) or 'none'})")


def read_reference_motion(path: str | Path, model: Model, coordinates: Sequence[str], units: str | None = None) -> Motion:
    """The reference motion of a tracking controller from a motion file (.mot/.sto/.csv; angles in
    the unit its header states, or ``units`` "deg"/"rad"). Every tracked coordinate needs a column
    (InputError naming the file and the missing columns); absent others are 0 (held)."""
    # deferred for start-up: lbmsk.io.storage 5 ms, lbmsk.io.storage_reader 15 ms
    from lbmsk.io.storage import normalise_label
    from lbmsk.io.storage_reader import read_storage

    storage = read_storage(path)
    check_reference_columns([normalise_label(c) for c in storage.column_names], coordinates, path)
    return motion_from_storage(storage, model, missing="zero", in_degrees=None if units is None else units == "deg")
