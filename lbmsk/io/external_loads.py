"""External loads (ground reaction forces) from an OpenSim ExternalLoads XML file or a column mapping.

Units and frames: force in N, point of application in m, torque in N*m, all expressed in the
ground frame as in the data file. OpenSim's ground and lbmsk's share the ISB convention (X anterior,
Y superior, Z right), so no rotation is applied. Nothing is resampled or filtered here (the
inverse-dynamics module does that); each force keeps the data file's own time base.

Body names are mapped onto the lbmsk model's 7 bodies: OpenSim ``calcn_*``, ``talus_*``, ``toes_*``
and ``foot_*`` -> ``foot_*``; ``tibia_*`` -> ``leg_*``; ``femur_*`` -> ``thigh_*``; ``pelvis``.
"""

from __future__ import annotations

import os
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from lbmsk.errors import ExternalLoadsError, ExternalLoadsWarning
from lbmsk.io.body_names import model_body
from lbmsk.io.storage import Storage
from lbmsk.io.storage_reader import read_storage
from lbmsk.model.loads import ExternalForce

__all__ = [
    "ExternalForce",
    "default_grf_mapping",
    "external_forces_from_storage",
    "external_loads_data_file",
    "external_loads_from_files",
    "ground_reaction_columns",
    "model_body",
    "parse_grf_map",
    "read_external_loads",
]

# The common OpenSim GRF column namings: body -> (force, point, torque) identifiers.
# In OpenSim's examples the unprefixed ground_force_* is the right foot and 1_ground_force_* the left.
KNOWN_GRF_NAMINGS: tuple[dict[str, tuple[str, str, str]], ...] = (
    {"foot_r": ("ground_force_v", "ground_force_p", "ground_torque_"),
     "foot_l": ("1_ground_force_v", "1_ground_force_p", "1_ground_torque_")},
    {"foot_r": ("right_foot_force_v", "right_foot_force_p", "right_foot_torque_"),
     "foot_l": ("left_foot_force_v", "left_foot_force_p", "left_foot_torque_")},
    {"foot_r": ("ground_force_r_v", "ground_force_r_p", "ground_torque_r_"),
     "foot_l": ("ground_force_l_v", "ground_force_l_p", "ground_torque_l_")},
)


# Words of a ground-reaction table's column names: every data column of a force file has one.
_GRF_WORDS = ("force", "torque", "moment", "cop", "grf", "plate")


def ground_reaction_columns(column_names: Sequence[str]) -> tuple[str, ...]:
    """The force columns (``<force prefix>x/y/z`` of a naming in :data:`KNOWN_GRF_NAMINGS`) of a
    table that holds ground reactions only, or () for any other table.

    A table holds ground reactions only when it has at least one complete force triple of a known
    naming and every data column names a force, torque, moment, centre of pressure, GRF or plate
    quantity: OpenSim's ``*_grf.mot``, not a motion (whose columns are coordinates)."""
    names = [name for name in column_names if name.lower() not in ("time", "t")]
    present = set(names)
    forces = tuple(f"{force}{axis}" for naming in KNOWN_GRF_NAMINGS for force, _, _ in naming.values()
                   if all(f"{force}{axis}" in present for axis in "xyz") for axis in "xyz")
    if not forces or not all(any(word in name.lower() for word in _GRF_WORDS) for name in names):
        return ()
    return forces


def _body_or_error(where: object, owner: str, name: str) -> str:
    body = model_body(name)
    if body is None:
        raise ExternalLoadsError(
            f"{where}: {owner}: body '{name}' has no counterpart in the lbmsk model "
            "(expected calcn_*, talus_*, toes_*, foot_*, tibia_*, leg_*, femur_*, thigh_* or pelvis)"
        )
    return body


# --------------------------------------------------------------------------------------- XML files


def read_external_loads(
    xml_path: str | os.PathLike[str], datafile: str | os.PathLike[str] | None = None
) -> list[ExternalForce]:
    """The enabled ExternalForces of an OpenSim ExternalLoads XML file (OpenSim 3 or 4 format).

    Forces with ``isDisabled`` true (OpenSim 3) or ``appliesForce`` false (OpenSim 4) are skipped.
    The data file is ``<datafile>``, relative to the XML's folder, unless ``datafile`` is given.
    Force and point must be expressed in ``ground``. Identifiers are used as written, as OpenSim
    does; an identifier that names the other side than the body (e.g. ``left_foot_torque_`` on
    ``calcn_r``) gives an :class:`~lbmsk.errors.ExternalLoadsWarning`.
    Raises :class:`~lbmsk.errors.ExternalLoadsError` (one line, naming the file and force) for a
    missing or malformed XML file, an unknown body, a frame other than ground, or missing columns;
    the data file's own errors are :class:`~lbmsk.errors.MotionFileError`.
    """
    xml_path = Path(xml_path)
    try:
        root = ET.parse(xml_path).getroot()
    except FileNotFoundError:
        raise ExternalLoadsError(f"{xml_path}: file not found") from None
    except ET.ParseError as exc:
        raise ExternalLoadsError(f"{xml_path}: malformed XML: {exc}") from None
    except OSError as exc:
        raise ExternalLoadsError(f"{xml_path}: cannot read file: {exc.strerror or exc}") from None
    loads = root if root.tag == "ExternalLoads" else root.find("ExternalLoads")
    if loads is None:
        raise ExternalLoadsError(f"{xml_path}: no <ExternalLoads> element")
    objects = loads.find("objects")  # ExternalForces live in <objects>; never read <defaults>
    elements = (objects if objects is not None else loads).findall("ExternalForce")
    if not elements:
        raise ExternalLoadsError(f"{xml_path}: no <ExternalForce> in <ExternalLoads>")

    if datafile is None:
        data_path = _datafile(xml_path, loads)
        if data_path is None:
            raise ExternalLoadsError(f"{xml_path}: no <datafile> (give the GRF data file explicitly)")
    else:
        data_path = Path(datafile)

    specs = []
    for number, element in enumerate(elements, start=1):
        name = (element.get("name") or "").strip() or f"#{number}"
        owner = f"ExternalForce '{name}'"
        if not _enabled(xml_path, owner, element):
            continue
        applied_to = _text(element, "applied_to_body")
        if not applied_to:
            raise ExternalLoadsError(f"{xml_path}: {owner}: no <applied_to_body>")
        body = _body_or_error(xml_path, owner, applied_to)
        ids = tuple(_text(element, f"{kind}_identifier") or None for kind in ("force", "point", "torque"))
        if ids[0] is None and ids[2] is None:
            raise ExternalLoadsError(f"{xml_path}: {owner}: neither a force nor a torque identifier")
        # OpenSim expresses the torque in the force's frame, so that frame matters for either.
        for field, used in (("force_expressed_in_body", True), ("point_expressed_in_body", ids[1] is not None)):
            frame = _text(element, field) or "ground"
            if used and frame != "ground":
                raise ExternalLoadsError(
                    f"{xml_path}: {owner}: {field} is '{frame}'; only 'ground' is supported"
                )
        _warn_other_side(xml_path, owner, applied_to, ids)
        specs.append((name, body, ids))
    if not specs:
        warnings.warn(f"{xml_path}: every ExternalForce is disabled: no external loads are applied",
                      ExternalLoadsWarning, stacklevel=2)
        return []
    storage = read_storage(data_path)
    return [_make_force(xml_path, f"ExternalForce '{name}'", storage, name, body, ids) for name, body, ids in specs]


def _datafile(xml_path: Path, loads: ET.Element) -> Path | None:
    """The ``<datafile>`` of an ``<ExternalLoads>`` element, relative to the XML's folder; None if unassigned."""
    text = _text(loads, "datafile")
    if not text or text == "Unassigned":
        return None
    if os.sep == "/":
        text = text.replace("\\", "/")  # files written on Windows
    return Path(text) if Path(text).is_absolute() else xml_path.parent / text


def external_loads_data_file(xml_path: str | os.PathLike[str]) -> Path | None:
    """The force data file an ExternalLoads XML names, resolved as :func:`read_external_loads`
    resolves it; None when the XML cannot be read or names none (reading it then says why)."""
    xml_path = Path(xml_path)
    try:
        root = ET.parse(xml_path).getroot()
    except (OSError, ET.ParseError):
        return None
    loads = root if root.tag == "ExternalLoads" else root.find("ExternalLoads")
    return None if loads is None else _datafile(xml_path, loads)


def external_loads_from_files(loads: str | os.PathLike[str] | None = None, grf: str | os.PathLike[str] | None = None,
                              grf_map: str | None = None, lab_axes: str | None = None,
                              check_lab_axes: bool = True) -> list[ExternalForce] | None:
    """The external loads of a trial, as ``lbmsk id`` and ``lbmsk batch`` choose them: an
    ExternalLoads XML (``loads``, with the data file it names), or a force file (``grf``) applied
    with ``grf_map`` (the ``--grf-map`` text, :func:`parse_grf_map`) or, without one, the mapping
    :func:`default_grf_mapping` detects; None when neither file is given (no external loads).
    A ``.c3d`` force file's plates are read by :func:`lbmsk.io.c3d.read_c3d_force_plates`: ``grf_map``
    is then ``foot_r=1;foot_l=2`` (plate numbers) or ``auto`` (the default: by foot markers) and
    ``lab_axes`` the lab frame (default: the file's screen convention, when unambiguous), checked
    against the file's data unless ``check_lab_axes`` is False.
    Raises :class:`~lbmsk.errors.ExternalLoadsError` for both files, or a map without a force file."""
    if loads is not None and grf is not None:
        raise ExternalLoadsError(f"give an ExternalLoads XML ({loads}) or a force file ({grf}), not both")
    if loads is not None:
        return read_external_loads(loads)
    if grf is not None and Path(grf).suffix.lower() == ".c3d":
        # deferred for start-up: lbmsk.io.c3d 9 ms
        from lbmsk.io.c3d import read_c3d_force_plates

        return read_c3d_force_plates(grf, lab_axes, grf_map, check_axes=check_lab_axes)
    if grf is not None:
        storage = read_storage(grf)
        mapping = parse_grf_map(grf_map) if grf_map else default_grf_mapping(storage)
        forces = external_forces_from_storage(storage, mapping)
        _warn_unmapped(storage, mapping, forces)
        return forces
    if grf_map:
        raise ExternalLoadsError("a GRF map needs a force file to apply it to (--grf FILE)")
    return None


def _text(element: ET.Element, tag: str) -> str:
    child = element.find(tag)
    return (child.text or "").strip() if child is not None else ""


def _enabled(xml_path: Path, owner: str, element: ET.Element) -> bool:
    flags = {}
    for tag in ("isDisabled", "appliesForce"):
        text = _text(element, tag)
        if not text:
            continue
        word = text.lower()
        if word not in ("true", "false", "1", "0"):
            raise ExternalLoadsError(f"{xml_path}: {owner}: <{tag}> is '{text}', expected true or false")
        flags[tag] = word in ("true", "1")
    return flags.get("appliesForce", True) and not flags.get("isDisabled", False)


def _identifier_side(identifier: str) -> str | None:
    words = set(re.split(r"[^a-z]+", identifier.lower()))
    right, left = bool(words & {"right", "r"}), bool(words & {"left", "l"})
    return "r" if right and not left else "l" if left and not right else None


def _warn_other_side(where: object, owner: str, applied_to: str, ids: Sequence[str | None]) -> None:
    suffix = applied_to.strip()[-2:]
    body_side = suffix[1] if suffix in ("_r", "_l") else None
    for kind, identifier in zip(("force", "point", "torque"), ids):
        side = _identifier_side(identifier) if identifier else None
        if body_side and side and side != body_side:
            warnings.warn(
                f"{where}: {owner} on {applied_to} takes its {kind} from '{identifier}', which names the "
                "other side; read as written (as OpenSim does)",
                ExternalLoadsWarning,
                stacklevel=3,
            )


def _warn_unmapped(storage: Storage, mapping: Mapping[str, Sequence[str | None]], forces: Sequence[ExternalForce]) -> None:
    """ExternalLoadsWarning when the file holds ground-reaction forces (of a known naming) that the
    mapping leaves out, saying which and that the foot without a load carries none."""
    columns = set(storage.column_names)
    used = {spec[0] for spec in mapping.values() if spec}
    unused = [force for naming in KNOWN_GRF_NAMINGS for force, _, _ in naming.values()
              if force not in used and all(f"{force}{axis}" in columns for axis in "xyz")]
    if not unused:
        return
    loaded = sorted({force.body for force in forces})
    unloaded = [foot for foot in ("foot_r", "foot_l") if foot not in loaded]
    where = storage.path if storage.path is not None else f"storage '{storage.name}'"
    feet = f"; {' and '.join(unloaded)} carr{'y' if len(unloaded) > 1 else 'ies'} no load" if unloaded else ""
    warnings.warn(f"{where}: the GRF map applies loads to {', '.join(loaded)} only: the file's "
                  f"{', '.join(f'{force}x/y/z' for force in unused)} are not applied{feet} (map them to apply them)",
                  ExternalLoadsWarning, stacklevel=3)


def _vector(storage: Storage, prefix: str) -> tuple[np.ndarray | None, list[str]]:
    """Columns ``prefix`` + x, y, z as an (n, 3) array, or None and the missing column names."""
    names = [f"{prefix}{axis}" for axis in "xyz"]
    missing = [name for name in names if name not in storage.column_names and name not in storage.source_labels]
    if missing:
        return None, missing
    return np.column_stack([storage.column(name) for name in names]), []


def _make_force(
    where: object, owner: str, storage: Storage, name: str, body: str, ids: Sequence[str | None]
) -> ExternalForce:
    arrays: list[np.ndarray | None] = []
    missing: list[str] = []
    for identifier in ids:
        if identifier is None:
            arrays.append(None)
            continue
        array, lacking = _vector(storage, identifier)
        arrays.append(array)
        missing += lacking
    if missing:
        raise ExternalLoadsError(
            f"{where}: {owner}: data file {storage.path or storage.name} has no column(s) {', '.join(missing)}"
        )
    force = arrays[0] if arrays[0] is not None else np.zeros((storage.n_rows, 3))
    return ExternalForce(
        name=name,
        body=body,
        time=storage.time.copy(),
        force=force,
        point=arrays[1],
        torque=arrays[2],
        force_identifier=ids[0],
        point_identifier=ids[1],
        torque_identifier=ids[2],
        source=str(storage.path) if storage.path is not None else None,
    )


# ------------------------------------------------------------------------------ mappings without XML


def external_forces_from_storage(
    storage: Storage, mapping: Mapping[str, Sequence[str | None]]
) -> list[ExternalForce]:
    """External forces from a storage's columns, without an XML file.

    ``mapping``: body (lbmsk or OpenSim name) -> (force_prefix, point_prefix or None, torque_prefix
    or None); shorter tuples mean no point/torque. Columns are ``<prefix>x``, ``y``, ``z``; all
    quantities in ground (N, m, N*m). Each force is named after its lbmsk body.
    Raises :class:`~lbmsk.errors.ExternalLoadsError` for an unknown body or missing columns.
    """
    where = storage.path if storage.path is not None else f"storage '{storage.name}'"
    forces = []
    for body_name, spec in mapping.items():
        body = _body_or_error(where, "GRF mapping", body_name)
        ids = _spec(where, body_name, spec)
        forces.append(_make_force(where, f"force on {body_name}", storage, body, body, ids))
    return forces


def _spec(where: object, body_name: str, spec: Sequence[str | None]) -> tuple[str, str | None, str | None]:
    if isinstance(spec, str):
        spec = (spec,)
    items = [item.strip() or None if isinstance(item, str) else item for item in spec]
    if not 1 <= len(items) <= 3 or not items[0]:
        raise ExternalLoadsError(
            f"{where}: GRF mapping for '{body_name}' must be (force_prefix, point_prefix, torque_prefix), got {spec!r}"
        )
    items += [None] * (3 - len(items))
    return items[0], items[1], items[2]


def parse_grf_map(text: str) -> dict[str, tuple[str, str | None, str | None]]:
    """Parse the command-line GRF mapping into ``{lbmsk body: (force, point, torque prefix)}``.

    Grammar: entries separated by ``;``, each ``BODY=FORCE[,POINT[,TORQUE]]``, e.g.
    ``foot_r=ground_force_v,ground_force_p,ground_torque_;foot_l=1_ground_force_v,1_ground_force_p,1_ground_torque_``.
    Spaces around items are ignored, an empty POINT or TORQUE means none, a trailing ``;`` is
    allowed, BODY may be an OpenSim name (``calcn_r``). Raises ExternalLoadsError on bad syntax.
    """
    if not text or not text.strip():
        raise ExternalLoadsError("GRF map is empty; expected BODY=FORCE,POINT,TORQUE;BODY=...")
    result: dict[str, tuple[str, str | None, str | None]] = {}
    entries = [entry.strip() for entry in text.strip().rstrip(";").split(";")]
    for entry in entries:
        where = f"GRF map entry '{entry}'"
        body_name, sep, rest = entry.partition("=")
        if not sep or not body_name.strip() or not rest.strip():
            raise ExternalLoadsError(f"{where}: expected BODY=FORCE,POINT,TORQUE")
        prefixes = [item.strip() for item in rest.split(",")]
        if len(prefixes) > 3 or not prefixes[0]:
            raise ExternalLoadsError(f"{where}: expected 1 to 3 comma-separated prefixes, the first (force) not empty")
        if any(re.search(r"[\s=]", item) for item in prefixes):
            raise ExternalLoadsError(f"{where}: column prefixes may not contain spaces or '='")
        body = _body_or_error(where, "GRF map", body_name.strip())
        if body in result:
            raise ExternalLoadsError(f"{where}: body {body} appears twice in the GRF map")
        prefixes += [""] * (3 - len(prefixes))
        result[body] = (prefixes[0], prefixes[1] or None, prefixes[2] or None)
    return result


def default_grf_mapping(storage: Storage) -> dict[str, tuple[str, str | None, str | None]]:
    """Guess the GRF mapping from a storage's column names (the namings in :data:`KNOWN_GRF_NAMINGS`).

    The first naming with a complete force triple for at least one foot wins; point and torque
    prefixes are included only when all three of their columns exist. Raises ExternalLoadsError,
    listing the file's columns, when no known naming matches.
    """
    columns = set(storage.column_names)

    def has(prefix: str) -> bool:
        return all(f"{prefix}{axis}" in columns for axis in "xyz")

    for naming in KNOWN_GRF_NAMINGS:
        mapping = {
            body: (force, point if has(point) else None, torque if has(torque) else None)
            for body, (force, point, torque) in naming.items()
            if has(force)
        }
        if mapping:
            return mapping
    where = storage.path if storage.path is not None else f"storage '{storage.name}'"
    known = "; ".join(", ".join(f"{force}x/y/z" for force, _, _ in naming.values()) for naming in KNOWN_GRF_NAMINGS)
    raise ExternalLoadsError(
        f"{where}: no ground-reaction columns of a known naming ({known}); "
        f"columns are: {', '.join(storage.column_names) or 'none'}; give the mapping explicitly"
    )
