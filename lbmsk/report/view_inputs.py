"""What ``lbmsk view`` shows, found from its inputs: a motion file, or an ``lbmsk track`` / ``lbmsk ik``
output folder whose files and provenance headers name the rest (the subject, the force file, the
marker file and subject marker file, the tracked reference).

A subject comes from a subject file (or a subject marker file, which is one), else from the
``subject`` description an lbmsk output header records (:meth:`lbmsk.model.subject.Subject.describe`),
checked against the header's ``subject_sha256`` when there is one.
"""

from __future__ import annotations

import dataclasses
import re
import warnings
from collections.abc import Mapping
from pathlib import Path

from lbmsk.errors import ArgumentError, InputError, SubjectError
from lbmsk.io.result_origin import SUBJECT_KEY, subject_sha256
from lbmsk.model.subject import Subject

TRACK_MOTION = "kinematics"  # lbmsk.outputs.tracking.OUTPUT_STEMS
TRACK_REFERENCE = "reference_kinematics"
IK_STORAGE_NAME = "lbmsk_ik"  # the name line of lbmsk ik's motion (lbmsk.outputs.inverse_kinematics)
MOTION_SUFFIXES = (".sto", ".mot", ".csv")

_DESCRIPTION = re.compile(r"^(?P<sex>male|female), (?P<age>[\d.eE+-]+) yr, (?P<height>[\d.eE+-]+) m, "
                          r"(?P<mass>[\d.eE+-]+) kg, dominant (?P<dominant>right|left|unknown), "
                          r"(?P<workouts>[\d.eE+-]+) workouts/week(?P<rest>.*)$")


@dataclasses.dataclass
class ViewInputs:
    """The files of one view (None where not given or not found) and what was inferred, as notes."""

    motion: Path
    subject: Path | None = None  # a subject file (or subject marker file)
    header: dict[str, str] = dataclasses.field(default_factory=dict)  # the motion's header items
    loads: Path | None = None
    grf: Path | None = None
    markers: Path | None = None
    marker_map: str | Path | None = None
    reference: Path | None = None
    notes: list[str] = dataclasses.field(default_factory=list)

    def files(self) -> list[tuple[str, Path]]:
        """(role, path) of every input file, for the output checks and the provenance record."""
        named = [("motion", self.motion), ("subject", self.subject), ("loads", self.loads), ("grf", self.grf),
                 ("markers", self.markers), ("reference", self.reference)]
        if isinstance(self.marker_map, Path):
            named.append(("marker map", self.marker_map))
        return [(role, path) for role, path in named if path is not None]


def subject_from_description(text: str, digest: str | None = None, where: str = "header") -> Subject:
    """The subject an lbmsk header describes (``Subject.describe()``'s line); with ``digest`` (the
    header's subject_sha256) the fields must give it back exactly. SubjectError otherwise."""
    match = _DESCRIPTION.match(text.strip())
    if match is None:
        raise SubjectError(f"{where}: subject '{text}' is not an lbmsk subject description: give the subject file")
    fields: dict[str, object] = {"sex": match["sex"], "age": float(match["age"]), "height": float(match["height"]),
                                 "mass": float(match["mass"]), "dominant": match["dominant"],
                                 "workouts_per_week": float(match["workouts"])}
    rest = match["rest"]
    if skin := re.search(r", skin ([\d.eE+-]+) degC", rest):
        fields["skin_temperature"] = float(skin[1])
    fields["upper_body"] = ", with upper body" in rest
    if scaled := re.search(r", segments scaled (.*)$", rest):
        words = scaled[1].split()
        fields["segment_scale"] = {name: float(value) for name, value in zip(words[::2], words[1::2])}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the range warnings are about strength; the viewer draws geometry
        subject = Subject.from_mapping(fields, source=where)
    if digest and subject_sha256(subject) != digest:
        raise SubjectError(f"{where}: the subject description '{text}' does not give back its {SUBJECT_KEY} "
                           "(rounded fields): give the subject file")
    return subject


def _header(path: Path) -> dict[str, str]:
    # deferred for start-up: lbmsk.io.storage_reader 12 ms
    from lbmsk.io.storage_reader import read_storage

    return {str(k): str(v) for k, v in read_storage(path).header.items()}


def _recorded(items: Mapping[str, str], key: str, where: Path) -> Path | None:
    """A file the header records, if still there (as written, or beside the motion)."""
    text = items.get(key)
    if not text:
        return None
    for candidate in (Path(text), where.parent / text, where.parent / Path(text).name):
        if candidate.is_file():
            return candidate
    return None


def _folder_motion(folder: Path) -> tuple[Path, Path | None, str]:
    """(motion, default reference, kind) of an lbmsk track or ik output folder."""
    for suffix in MOTION_SUFFIXES:
        tracked = folder / f"{TRACK_MOTION}{suffix}"
        if tracked.is_file():
            reference = folder / f"{TRACK_REFERENCE}{suffix}"
            return tracked, reference if reference.is_file() else None, "track"
    # deferred for start-up: lbmsk.io.storage_reader 12 ms
    from lbmsk.io.storage_reader import read_storage

    found = []
    for path in sorted(folder.iterdir()):
        if path.suffix.lower() in (".mot", ".sto") and path.is_file() and not path.stem.endswith("_marker_errors"):
            try:
                storage = read_storage(path)
            except InputError:
                continue
            if storage.name == IK_STORAGE_NAME or "subject_markers_file" in storage.header:
                found.append(path)
    if len(found) == 1:
        return found[0], None, "ik"
    if len(found) > 1:
        raise ArgumentError("MOTION", f"{folder}: holds {len(found)} lbmsk ik motions ({', '.join(p.name for p in found)}): "
                            "give one of them")
    raise ArgumentError("MOTION", f"{folder}: holds no lbmsk track output ({TRACK_MOTION}.sto) nor lbmsk ik motion "
                        "(.mot written by lbmsk ik)")


def view_inputs(motion: Path, subject: Path | None = None, *, loads: Path | None = None, grf: Path | None = None,
                markers: Path | None = None, marker_map: str | Path | None = None, reference: Path | None = None,
                use_recorded: bool = True) -> ViewInputs:
    """The files of a view: those given, and (``use_recorded``) what a track/ik folder or the
    motion's header records for the others. ArgumentError naming MOTION for a folder with no lbmsk motion."""
    motion = Path(motion)
    notes: list[str] = []
    default_reference = None
    if motion.is_dir():
        motion, default_reference, kind = _folder_motion(motion)
        notes.append(f"lbmsk {kind} folder: motion {motion.name}")
    elif not motion.is_file():
        raise ArgumentError("MOTION", f"{motion}: no such file or folder")
    header = _header(motion)
    found = ViewInputs(motion, subject, header, loads, grf, markers, marker_map, reference, notes)
    if not use_recorded:
        return found
    if found.reference is None and default_reference is not None:
        found.reference = default_reference
        notes.append(f"reference {default_reference.name}: the motion lbmsk track tracked")
    if found.loads is None and found.grf is None:
        found.loads = _recorded(header, "loads_file", motion)
        found.grf = None if found.loads is not None else _recorded(header, "grf_file", motion)
        if found.loads is not None or found.grf is not None:
            notes.append(f"ground reactions {(found.loads or found.grf).name} (from the header)")  # type: ignore[union-attr]
    if found.markers is None:
        found.markers = _recorded(header, "markers_file", motion)
        if found.markers is not None:
            notes.append(f"markers {found.markers.name} (from the header)")
    subject_markers = _recorded(header, "subject_markers_file", motion)
    if found.marker_map is None and subject_markers is not None and found.markers is not None:
        found.marker_map = subject_markers
        notes.append(f"model markers of {subject_markers.name} (from the header)")
    if found.subject is None and subject_markers is not None:
        found.subject = subject_markers  # a subject marker file is a subject file
        notes.append(f"subject of {subject_markers.name} (from the header)")
    return found


def view_subject(found: ViewInputs) -> Subject:
    """The subject of a view: its subject file, else the motion header's description."""
    if found.subject is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # strength range warnings: the viewer draws geometry only
            return Subject.from_toml(found.subject)
    text = found.header.get("subject")
    if not text:
        raise ArgumentError("SUBJECT", f"{found.motion} records no subject: give the subject file (SUBJECT)")
    subject = subject_from_description(text, found.header.get(SUBJECT_KEY), str(found.motion))
    found.notes.append(f"subject '{text}' (from the header)")
    return subject


__all__ = ["ViewInputs", "subject_from_description", "view_inputs", "view_subject"]
