"""Marker maps: which model place each lab marker sits on (the TOML format of data/markers/README.md).

A map has one ``[markers."NAME"]`` table per marker, NAME as the marker file labels it:

- ``landmark = "r_LFE"``: an anatomical marker on a Table 2 landmark of the model (a landmark frame
  of :mod:`lbmsk.model.skeleton`: ``r_LFE``, ``l_LM``, ``r_CAL``, ...); its place is the model's.
- ``segment = "thigh_r"``: a technical marker on a segment (pelvis, thigh_r/l, leg_r/l, foot_r/l)
  whose place in the segment frame :func:`lbmsk.kinematics.calibrate.calibrate` estimates from a static
  trial. ``position_per_height = [x, y, z]`` (segment frame, fractions of body height) or
  ``position = [x, y, z]`` (m) give it an a-priori place: it then also takes part in the static pose.
- ``weight`` (default 1): its weight in the squared-distance objective.
- ``static = true``: in the static trial only (knee and ankle markers removed before walking); IK
  does not ask for it.

Torso markers sit on segment ``upper_body`` (the lumped head, arms and trunk, which turns about the
LJC by the lumbar angles, :mod:`lbmsk.kinematics.trunk`), in its frame (the pelvis frame at zero lumbar
angles); its landmarks are ``r_AC``/``l_AC`` (acromions) and ``HV`` (head vertex) of
:func:`lbmsk.model.upper_body.upper_body_landmarks`, which depend on the subject's sex (``sex=``).
A subject marker file records the static lumbar angles calibration solved (``[lumbar] static_deg``),
:attr:`MarkerMap.static_lumbar`: commands hold the trunk there when a motion has no lumbar angles.

A subject marker file (what ``lbmsk calibrate`` writes) is a map in which every marker has
``segment`` and ``position`` (m); ``landmark`` stays as a record of where it came from. Its
``[subject]`` table is the subject the markers were registered on (with ``[subject.segment_scale]``
when the segments were scaled from the static trial): the file is also a subject file (``--subject``),
and a model whose segments differ from that subject's is refused, since the marker places (segment
frames) belong to the registered geometry.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lbmsk.errors import MarkerFileError, SubjectError
from lbmsk.io.result_origin import SUBJECT_KEY
from lbmsk.kinematics.trunk import TORSO_SEGMENT
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES
from lbmsk.model.skeleton import Skeleton
from lbmsk.resources import data_dir, read_toml_table

if TYPE_CHECKING:
    from lbmsk.model.subject import Subject

SEGMENTS = ("pelvis", "thigh_r", "leg_r", "foot_r", "thigh_l", "leg_l", "foot_l")  # the model's (Pinocchio) segments
MAP_SEGMENTS = SEGMENTS + (TORSO_SEGMENT,)  # and the upper body, whose markers give the lumbar angles
SHIPPED_MAPS = ("gait2354", "plug_in_gait")
_KEYS = {"landmark", "segment", "position", "position_per_height", "weight", "static"}
# The model of a command may differ from the registered subject by this much at a landmark (m): the
# file's numbers are printed to the micrometre, a different height or segment scale moves them by mm.
GEOMETRY_TOLERANCE_M = 5e-4


@dataclasses.dataclass(frozen=True)
class MarkerSpec:
    """One marker of a map. ``position`` in m in ``segment``'s frame (None: to be estimated)."""

    name: str
    segment: str
    landmark: str | None = None
    position: np.ndarray | None = None
    weight: float = 1.0
    static_only: bool = False

    @property
    def technical(self) -> bool:
        return self.landmark is None


@dataclasses.dataclass(frozen=True)
class MarkerMap:
    markers: tuple[MarkerSpec, ...]
    source: Path | None = None
    # The static lumbar angles (3,) rad that calibration solved ([lumbar] static_deg), or None.
    static_lumbar: np.ndarray | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.markers)

    def subset(self, markers) -> MarkerMap:
        return MarkerMap(tuple(markers), self.source, self.static_lumbar)

    def for_motion(self) -> MarkerMap:
        """The markers IK uses (not the static-only ones)."""
        return self.subset(m for m in self.markers if not m.static_only)

    def placed(self) -> MarkerMap:
        """The markers whose place is known (landmarks and a-priori positions)."""
        return self.subset(m for m in self.markers if m.position is not None)

    def body(self) -> MarkerMap:
        """The markers on the model's segments (pelvis and legs): what the joint fit uses."""
        return self.subset(m for m in self.markers if m.segment != TORSO_SEGMENT)

    def torso(self) -> MarkerMap:
        """The markers on the upper body: what the lumbar fit uses."""
        return self.subset(m for m in self.markers if m.segment == TORSO_SEGMENT)

    def check_complete(self, what: str) -> None:
        missing = [m.name for m in self.markers if m.position is None]
        if missing:
            raise MarkerFileError(self.source or "marker map", f"markers without a position ({', '.join(missing)}): "
                                  f"{what} needs a subject marker file written by 'lbmsk calibrate'")


def shipped_map_path(name: str) -> Path:

    return data_dir() / "markers" / f"{name}.toml"


def read_marker_map(path: str | os.PathLike[str], skeleton: Skeleton, height: float, *,
                    check_subject: bool = True, sex: str | None = None) -> MarkerMap:
    """Read a marker map (or a shipped one by name: 'gait2354', 'plug_in_gait'), resolved for a
    subject: landmarks become (segment, position in m), ``position_per_height`` is scaled by
    ``height`` (m); the upper body's landmarks need the subject's ``sex`` ('male'/'female') unless the
    file gives their position (a subject marker file). Raises :class:`~lbmsk.errors.MarkerFileError`
    naming the file and marker, and (``check_subject``) when the file records the subject it was
    registered on ([subject]) and the ``skeleton``'s segments are not that subject's (a different
    height or segment scale)."""

    text = os.fspath(path)
    path = shipped_map_path(text) if text in SHIPPED_MAPS and not Path(text).exists() else Path(text)
    document = read_toml_table(path, "marker map", error=_toml_error)
    table = document.get("markers")
    if not isinstance(table, dict) or not table:
        raise MarkerFileError(path, "no [markers.\"NAME\"] tables (see data/markers/README.md)")
    landmarks: dict[str, tuple[str, np.ndarray | None]] = {
        lm.name: (lm.parent, np.array(lm.position, dtype=float)) for lm in skeleton.landmarks}
    landmarks.update(_torso_landmarks(height, sex))
    if check_subject and isinstance(document.get("subject"), dict):
        check_registered_geometry(path, document["subject"], skeleton)
    specs = []
    for name, entry in table.items():
        specs.append(_spec(path, name, entry, landmarks, height))
    return MarkerMap(tuple(specs), path, _static_lumbar(path, document.get("lumbar")))


def _torso_landmarks(height: float, sex: str | None) -> dict[str, tuple[str, np.ndarray | None]]:
    """The upper body's landmarks (segment, position m; None without the sex)."""
    # deferred for start-up: lbmsk.model.upper_body 1 ms
    from lbmsk.model.upper_body import upper_body_landmark_names, upper_body_landmarks

    if sex is None:
        return {name: (TORSO_SEGMENT, None) for name in upper_body_landmark_names("male")}
    return {name: (TORSO_SEGMENT, np.array(p)) for name, p in upper_body_landmarks(sex, height).items()}


def read_static_lumbar(path: str | os.PathLike[str]) -> np.ndarray | None:
    """The static lumbar angles (3,) rad of a subject marker file (its [lumbar] table), None for a file
    without them (a subject file, a marker map)."""
    document = read_toml_table(Path(path), "subject marker file", error=_toml_error)
    return _static_lumbar(Path(path), document.get("lumbar"))


def _static_lumbar(path: Path, table: object) -> np.ndarray | None:
    """The [lumbar] table of a subject marker file: static_deg = [extension, bending, rotation]."""
    if table is None:
        return None
    value = table.get("static_deg") if isinstance(table, dict) else None
    if not isinstance(value, list) or len(value) != 3 or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and abs(x) <= 90 for x in value):
        raise MarkerFileError(path, f"[lumbar] static_deg must be three angles within +-90 deg "
                              f"({', '.join(LUMBAR_COORDINATE_NAMES)}), got {value!r}")
    return np.radians(np.array(value, dtype=float))


def registered_subject(path: str | os.PathLike[str], table: dict) -> Subject:
    """The subject of a subject marker file's [subject] table (MarkerFileError when it is not one)."""
    # deferred for start-up: lbmsk.model.subject 37 ms
    from lbmsk.model.subject import Subject

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # range warnings are for the subject a command is given
        try:
            return Subject.from_mapping(table, source=f"{path} [subject]")
        except SubjectError as exc:
            raise MarkerFileError(path, f"[subject]: {exc}") from None


def check_registered_geometry(path: str | os.PathLike[str], table: dict, skeleton: Skeleton) -> None:
    """Refuse a model whose landmarks are not those of the subject the markers were registered on."""
    # deferred for start-up: lbmsk.model.anthropometry 40 ms (pure Python: no numpy model is built)
    from lbmsk.model.anthropometry import segment_points

    subject = registered_subject(path, table)
    frames = {lm.name: lm for lm in skeleton.landmarks}
    for segment in segment_points(subject).values():
        for name, position in segment.landmarks.items():
            label = name if segment.side is None else f"{segment.side}_{name}"
            frame = frames.get(label)
            if frame is None:
                continue
            distance = float(np.linalg.norm(np.asarray(frame.position) - np.asarray(position)))
            if distance > GEOMETRY_TOLERANCE_M:
                scale = subject.segment_factor(segment.name)
                raise MarkerFileError(path, f"its markers are registered on a model of height {subject.height:g} m with "
                                      f"{segment.name} scaled {scale:.4f}, but this command's model puts {label} "
                                      f"{1000 * distance:.1f} mm from there: give the subject they were calibrated for "
                                      f"(--subject {path})")


def calibrated_subject(path: str | os.PathLike[str]) -> tuple[str | None, str | None]:
    """(subject description, SHA-256 of its fields) that ``lbmsk calibrate`` wrote in a subject
    marker file's leading comments; (None, None) for a file without them (a marker map)."""
    description = digest = None
    try:
        with open(path, encoding="utf-8") as stream:
            for line in stream:
                if not line.startswith("#"):
                    break
                text = line[1:].strip()
                if text.startswith(f"{SUBJECT_KEY}="):
                    digest = text.partition("=")[2].strip()
                elif text.startswith("subject ") and not text.startswith("subject marker file"):
                    description = text[len("subject "):].strip()
    except (OSError, UnicodeDecodeError):
        return None, None
    return description, digest


def _toml_error(message: str) -> MarkerFileError:
    where, _, what = message.partition(": ")  # read_toml_table's messages are "<path>: <what>"
    return MarkerFileError(where, what)


def _spec(path: Path, name: str, entry: object, landmarks: dict, height: float) -> MarkerSpec:
    def fail(message: str) -> MarkerFileError:
        return MarkerFileError(path, message, column=name)

    if not isinstance(entry, dict):
        raise fail("must be a table with 'landmark' or 'segment'")
    unknown = set(entry) - _KEYS
    if unknown:
        raise fail(f"unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(sorted(_KEYS))})")
    weight = entry.get("weight", 1.0)
    if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not math.isfinite(weight) or weight <= 0:
        raise fail(f"weight {weight!r} must be a positive number")
    static = entry.get("static", False)
    if not isinstance(static, bool):
        raise fail(f"static {static!r} must be true or false")
    position = None
    if "position" in entry and "position_per_height" in entry:
        raise fail("give 'position' (m) or 'position_per_height', not both")
    for key, scale in (("position", 1.0), ("position_per_height", height)):
        if key in entry:
            position = _vector(entry[key], fail, key) * scale
    landmark = entry.get("landmark")
    segment = entry.get("segment")
    if landmark is not None:
        if landmark not in landmarks:
            raise fail(f"landmark '{landmark}' is not one of the model's ({', '.join(sorted(landmarks))})")
        parent, place = landmarks[landmark]
        if segment is not None and segment != parent:
            raise fail(f"landmark '{landmark}' is on {parent}, not on segment '{segment}'")
        segment = parent
        if position is None:
            if place is None:
                raise fail(f"landmark '{landmark}' of the upper body depends on the subject's sex: read the map "
                           "with sex= (read_marker_map(..., sex=subject.sex))")
            position = place.copy()
    if segment is None:
        raise fail("needs 'landmark' (a Table 2 landmark) or 'segment' (a technical marker)")
    if segment not in MAP_SEGMENTS:
        raise fail(f"segment '{segment}' is not one of {', '.join(MAP_SEGMENTS)}")
    return MarkerSpec(name, segment, landmark, position, float(weight), static)


def _vector(value: object, fail, key: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 3 or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value):
        raise fail(f"{key} must be three finite numbers, got {value!r}")
    return np.array(value, dtype=float)


def marker_map_toml(marker_map: MarkerMap, comments: list[str], subject: Subject | None = None) -> str:
    """A subject marker file: every marker with its segment and position (m); with ``subject``, the
    subject they are registered on as its [subject] table (the file is then a subject file too); the
    map's static lumbar angles as its [lumbar] table."""
    lines = [f"# {c}" for c in comments] + [""]
    if subject is not None:
        lines += [subject.to_toml()]
    if marker_map.static_lumbar is not None:
        degrees = ", ".join(f"{math.degrees(float(a)):.4f}" for a in marker_map.static_lumbar)
        lines += ["[lumbar]", f"static_deg = [{degrees}]  # {', '.join(LUMBAR_COORDINATE_NAMES)}: the static posture",
                  ""]
    for spec in marker_map.markers:
        if spec.position is None:
            raise MarkerFileError(marker_map.source or "marker map", "no position to write", column=spec.name)
        lines.append(f'[markers."{spec.name}"]')
        if spec.landmark is not None:
            lines.append(f'landmark = "{spec.landmark}"')
        lines.append(f'segment = "{spec.segment}"')
        lines.append("position = [" + ", ".join(f"{x:.6f}" for x in spec.position) + "]  # m, segment frame")
        lines.append(f"weight = {spec.weight:g}")
        if spec.static_only:
            lines.append("static = true")
        lines.append("")
    return "\n".join(lines)
