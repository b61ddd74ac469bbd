"""What ``lbmsk plot`` draws for one trial, read from lbmsk's outputs: joint moments (``lbmsk id``),
joint powers (moment x angular velocity of the motion), activations (``lbmsk so``), gait events
(from the ground reaction forces) and an optional reference (e.g. OpenSim's ID ``.sto``).

The motion and the force file default to the ones the ID (or SO) header records
(``motion_file``, ``loads_file`` / ``grf_file``) when those files exist; body mass comes from the
header's ``subject`` item (``..., 72.6 kg, ...``), a JSON sidecar (``<name>.json``) or ``mass``.
All series are SI: moments N*m, powers W, activations 0-1, time s.
"""

from __future__ import annotations

import dataclasses
import json
import re
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from lbmsk.conventions import mtg_labels
from lbmsk.errors import ArgumentError, MotionFileError, refuse_path
from lbmsk.model.coordinates import COORDINATES
from lbmsk.report.cycles import covers
from lbmsk.report.gait_events import DEFAULT_MIN_DURATION_S, DEFAULT_THRESHOLD_N, GaitEvents, gait_events_from_loads

JOINTS = tuple(c for c in COORDINATES if c.joint != "pelvis")  # the 14 joint coordinates, model order
_MASS = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?)\s*kg\b")


@dataclasses.dataclass
class Series:
    """Signals over time: ``time`` (s, (n,)), ``values`` ((n, k)) labelled ``labels``, unit ``unit``."""

    time: np.ndarray
    values: np.ndarray
    labels: tuple[str, ...]
    unit: str

    def column(self, label: str) -> np.ndarray | None:
        return self.values[:, self.labels.index(label)] if label in self.labels else None


@dataclasses.dataclass
class TrialData:
    """One trial's plottable series (None where the inputs do not give them) and what was done."""

    name: str
    moments: Series | None = None  # per joint coordinate, N*m
    powers: Series | None = None  # per joint coordinate, W
    activations: Series | None = None  # per MTG (<coordinate>_pos / _neg), 0-1
    reference: Series | None = None  # reference moments, N*m, per joint coordinate it has
    reference_name: str = ""
    mass_kg: float | None = None
    events: dict[str, GaitEvents] = dataclasses.field(default_factory=dict)
    inputs: list[tuple[str, Path]] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)


def metadata(path: Path, storage) -> dict[str, str]:
    """The table's header items, with those of a JSON sidecar ``<name>.json`` (flattened one level)."""
    items = {str(k): str(v) for k, v in storage.header.items()}
    sidecar = path.with_suffix(".json")
    if sidecar.is_file():
        try:
            document = json.loads(sidecar.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return items
        if isinstance(document, dict):
            for key, value in document.items():
                if isinstance(value, dict):
                    items.update({f"{key}.{k}" if k in items else str(k): str(v) for k, v in value.items()
                                  if not isinstance(v, (dict, list))})
                elif not isinstance(value, list):
                    items.setdefault(str(key), str(value))
    return items


def body_mass_from_metadata(items: Mapping[str, str]) -> float | None:
    """Body mass (kg) that a result's header records: ``subject=..., 72.6 kg, ...`` or ``mass``."""
    for key in ("mass", "mass_kg", "subject.mass"):
        try:
            value = float(items[key])
        except (KeyError, ValueError):
            continue
        if value > 0:
            return value
    match = _MASS.search(items.get("subject", ""))
    return float(match.group(1)) if match else None


def joint_moments(storage) -> Series:
    """The 14 joint moments (N*m) of an ID table, lbmsk's or OpenSim's (``subtalar_angle`` -> minus
    ``ankle_eversion``: the opensim mapping of :func:`lbmsk.io.generalized_forces.generalized_forces_from_storage`);
    a coordinate the table lacks (OpenSim's ankle_adduction) is left out."""
    # deferred for start-up: lbmsk.io.generalized_forces 1 ms
    from lbmsk.io.generalized_forces import generalized_forces_from_storage

    forces = generalized_forces_from_storage(storage, storage.time, profile="opensim")
    names = set(storage.column_names)
    keep = [c for c in JOINTS if f"{c.name}_moment" in names or (c.dof == "AEI" and f"subtalar_angle_{c.side}_moment" in names)]
    return Series(storage.time.copy(), forces[:, [c.index for c in keep]], tuple(c.name for c in keep), "N·m")


def activations_table(path: Path) -> Series:
    # deferred for start-up: lbmsk.io.storage_reader 12 ms
    from lbmsk.io.storage_reader import read_storage

    storage = read_storage(path)
    labels = [label for label in mtg_labels([c.name for c in JOINTS]) if label in storage.column_names]
    if not labels:
        raise MotionFileError(path, "has no activation columns (<coordinate>_pos / _neg, as lbmsk so writes)")
    return Series(storage.time.copy(), storage.data[:, [storage.index(k) for k in labels]], tuple(labels), "")


def _recorded(items: Mapping[str, str], key: str, where: Path) -> Path | None:
    """A file the header records, if it is still there (as written, or beside the table)."""
    text = items.get(key)
    if not text:
        return None
    for candidate in (Path(text), where.parent / text):
        if candidate.is_file():
            return candidate
    return None


def read_joint_angles(motion_path: Path, profile: str):
    """The motion of a file mapped onto lbmsk's coordinates (unmapped ones 0), for its joint angles
    only: any subject maps them, so a stock one is used."""
    # deferred for start-up: lbmsk.io.motion 13 ms, lbmsk.model.multibody 106 ms, lbmsk.model.subject 14 ms
    from lbmsk.io.motion import read_motion
    from lbmsk.model.multibody import build_model
    from lbmsk.model.subject import Subject

    with warnings.catch_warnings():  # only joint angles are used: any subject maps them
        warnings.simplefilter("ignore")
        model = build_model(Subject("male", 25.0, 1.80, 78.0))
        return read_motion(motion_path, model, profile=profile, missing="zero")


def _checked_loads(forces, motion, mass_kg: float | None, accept: Sequence[str]) -> list[str]:
    """Notes of the load checks on the plotted trial (a stock subject of the header's mass places the
    feet; without a mass the loads are not judged against body weight)."""
    # deferred for start-up: lbmsk.dynamics.load_plausibility 290 ms, lbmsk.model.multibody 106 ms, lbmsk.model.subject 14 ms
    from lbmsk.dynamics.load_plausibility import check_load_plausibility
    from lbmsk.model.multibody import build_model
    from lbmsk.model.subject import Subject

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(Subject("male", 25.0, 1.80, mass_kg or 78.0))
    if mass_kg is None:
        result = check_load_plausibility(model, motion.time, motion.q, forces, {*accept, "grf_vs_weight"})
        notes = [n for n in result.notes if not n.startswith("check overruled, --allow-grf-vs-weight")]
        return [*notes, "no body mass: ground reactions not checked against body weight"]
    return list(check_load_plausibility(model, motion.time, motion.q, forces, accept).notes)


def joint_powers(moments: Series, motion, lowpass_hz: float | None) -> Series:
    """Moment x angular velocity (W) of each joint coordinate; the velocity from the motion (a
    :class:`lbmsk.model.motion.Motion`, e.g. :func:`read_joint_angles`) filtered and differentiated as
    inverse dynamics does (:func:`lbmsk.dynamics.inverse.kinematics`)."""
    # deferred for start-up: lbmsk.dynamics.inverse 123 ms
    from lbmsk.dynamics.inverse import kinematics

    refuse_path(motion, "motion", "joint_powers", "lbmsk.report.trial_data.read_joint_angles(path, profile)")
    kin = kinematics(motion, lowpass_hz)
    if not covers(kin.time, float(moments.time[0]), float(moments.time[-1])):
        raise MotionFileError(motion.source or "motion", f"covers {kin.time[0]:g} to {kin.time[-1]:g} s, the moments "
                                           f"{moments.time[0]:g} to {moments.time[-1]:g} s")
    index = {c.name: c.index for c in JOINTS}
    speed = np.stack([np.interp(moments.time, kin.time, kin.qd[:, index[k]]) for k in moments.labels], axis=1)
    return Series(moments.time, moments.values * speed, moments.labels, "W")


def _lowpass(items: Mapping[str, str]) -> float | None:
    try:
        return float(items.get("lowpass_hz", "6"))
    except ValueError:
        return None  # "none": not filtered


def load_trial(name: str, id_path: Path | None = None, so_dir: Path | None = None, *, motion: Path | None = None,
               loads: Path | None = None, grf: Path | None = None, grf_map: str | None = None,
               reference: Path | None = None, mass_kg: float | None = None, use_recorded: bool = True,
               threshold_n: float = DEFAULT_THRESHOLD_N, min_duration_s: float = DEFAULT_MIN_DURATION_S,
               accept_loads: Sequence[str] = ()) -> TrialData:
    """Read one trial's series; raises lbmsk's input errors naming the file for anything unusable.
    With both a motion and loads, the loads are checked against them
    (:func:`lbmsk.dynamics.load_plausibility.check_load_plausibility`; ``accept_loads`` overrules, noted)."""
    # deferred for start-up: lbmsk.io.external_loads 20 ms, lbmsk.io.result_origin 1 ms, lbmsk.io.storage_reader 12 ms
    from lbmsk.io.external_loads import external_loads_from_files
    from lbmsk.io.result_origin import origin_differences
    from lbmsk.io.storage_reader import read_storage

    trial = TrialData(name)
    items: dict[str, str] = {}
    where: Path | None = None
    if id_path is not None:
        storage = read_storage(id_path)
        items, where = metadata(id_path, storage), id_path
        trial.moments = joint_moments(storage)
        trial.inputs.append(("moments", id_path))
    if so_dir is not None:
        table = next((so_dir / f"activations{s}" for s in (".sto", ".csv") if (so_dir / f"activations{s}").is_file()), None)
        if table is None:
            raise MotionFileError(so_dir, "has no activations.sto or activations.csv (an lbmsk so output folder)")
        trial.activations = activations_table(table)
        trial.inputs.append(("activations", table))
        so_items = metadata(table, read_storage(table))
        if where is None:
            items, where = so_items, table
        elif differences := origin_differences(items, so_items):
            raise ArgumentError("--so", f"{so_dir} does not go with {id_path}: they come from different trials "
                                f"({'; '.join(differences)})")
    if trial.moments is None and trial.activations is None:
        raise ArgumentError("input", f"trial '{name}': nothing to plot (no ID table, no activations)")
    trial.mass_kg = mass_kg if mass_kg is not None else body_mass_from_metadata(items)
    if trial.mass_kg is not None and not trial.mass_kg > 0:
        raise ArgumentError("--mass", f"must be > 0 kg, got {trial.mass_kg}")
    if trial.moments is not None and trial.mass_kg is None:
        trial.notes.append("no body mass in the header: moments and powers in N·m and W only (give --mass)")
    if motion is None and use_recorded and where is not None:
        motion = _recorded(items, "motion_file", where)
        if motion is None and "motion_file" in items and trial.moments is not None:
            trial.notes.append(f"motion {items['motion_file']} (from the header) not found: no powers (give --motion)")
    angles = None
    if motion is not None and trial.moments is not None:
        angles = read_joint_angles(motion, items.get("profile", "none"))
        trial.powers = joint_powers(trial.moments, angles, _lowpass(items))
        trial.inputs.append(("motion", motion))
    if loads is None and grf is None and use_recorded and where is not None:
        loads = _recorded(items, "loads_file", where)
        grf = None if loads is not None else _recorded(items, "grf_file", where)
        named = items.get("loads_file") or items.get("grf_file")
        if loads is None and grf is None and named:
            trial.notes.append(f"force file {named} (from the header) not found: no gait events (give --grf or --loads)")
    if loads is not None or grf is not None:
        forces = external_loads_from_files(loads, grf, grf_map)
        if angles is not None and forces:
            trial.notes += _checked_loads(forces, angles, trial.mass_kg, accept_loads)
        trial.events = gait_events_from_loads(forces, threshold_n, min_duration_s)
        path = loads if loads is not None else grf
        assert path is not None  # one of the two, by the test above
        trial.inputs.append(("loads" if loads is not None else "grf", path))
        if not trial.events:
            trial.notes.append("the loads hold no force on foot_r or foot_l: no gait events")
    if reference is not None:
        trial.reference = joint_moments(read_storage(reference))
        trial.reference_name = reference.name
        trial.inputs.append(("reference", reference))
    return trial


__all__ = ["JOINTS", "Series", "TrialData", "activations_table", "body_mass_from_metadata", "joint_moments",
           "joint_powers", "load_trial", "metadata", "read_joint_angles"]
