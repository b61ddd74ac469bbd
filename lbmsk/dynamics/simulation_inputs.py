"""Inputs of a forward simulation from time-series tables (a :class:`lbmsk.io.storage.Storage`, read by
:func:`lbmsk.io.storage_reader.read_storage`): a level's input signal (:func:`inputs_from_storage`,
columns of :func:`input_columns`) and an initial state (:func:`initial_state_from_storage`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from lbmsk.conventions import (
    EXCITATION_ROWS,
    EXCITATION_ROWS_HELD,
    EXCITATION_ROWS_INTERPOLATED,
    EXCITATION_ROWS_KEY,
    SPEED_SUFFIX,
    generalized_force_label,
)
from lbmsk.dynamics.signals import N_MTG, Signal, check_level
from lbmsk.errors import ArgumentError, MotionFileError, refuse_path
from lbmsk.model.coordinates import COORDINATES, N_COORDINATES
from lbmsk.model.multibody import Model
from lbmsk.muscle.labels import deinterleave, mtg_columns

_NQ = N_COORDINATES  # 20




def input_columns(level: str) -> tuple[list[str], list[str]]:
    """(required, optional) input-file columns of a level.

    torque / active: ``<coordinate>_moment`` for the 14 joint coordinates (N·m; at the active level
    the active torques τa), optionally ``pelvis_t*_force`` (N) and ``pelvis_{tilt,list,rotation}_moment``
    (N·m), default 0 -- the columns ``lbmsk id`` writes. The active level also reads ``lbmsk so``'s
    mtg_torques table (28 ``<coordinate>_pos``/``_neg`` MTG torques, summed per coordinate). activation / excitation:
    ``<coordinate>_pos`` and ``<coordinate>_neg`` (0-1) -- the columns of ``lbmsk so``."""
    level = check_level(level)
    if level in ("torque", "active"):
        labels = [generalized_force_label(c.name, c.translational) for c in COORDINATES]
        return labels[6:], labels[:6]
    return mtg_columns(), []


def excitation_rows(storage: Any, override: str | None = None) -> tuple[str, str]:
    """(reading, why) of an excitation table's rows (:data:`lbmsk.conventions.EXCITATION_ROWS`):
    ``override`` when given, else the file's ``excitation_rows`` header item; a file without it
    (lbmsk before 0.4, or another program's) is read as linear interpolation, except the
    excitations of ``lbmsk so --solver dynamic`` (its ``solver=dynamic`` header), which were always
    held over the step before each row. An unknown value is a MotionFileError."""
    if override is not None:
        if override not in EXCITATION_ROWS:
            raise ArgumentError("excitation_rows", f"'{override}' is not one of {', '.join(EXCITATION_ROWS)}")
        return override, "as asked"
    header = {str(k).lower(): str(v).strip() for k, v in storage.header.items()}
    stated = header.get(EXCITATION_ROWS_KEY)
    if stated is not None:
        if stated not in EXCITATION_ROWS:
            raise MotionFileError(storage.path, f"header {EXCITATION_ROWS_KEY}={stated} is not one of {', '.join(EXCITATION_ROWS)}")
        return stated, f"its header's {EXCITATION_ROWS_KEY}"
    if header.get("solver") == "dynamic" and storage.name.strip() == "lbmsk static optimization excitations":
        return EXCITATION_ROWS_HELD, f"no {EXCITATION_ROWS_KEY} in its header: lbmsk so --solver dynamic's, whose rows are held"
    return EXCITATION_ROWS_INTERPOLATED, f"no {EXCITATION_ROWS_KEY} in its header: assumed"


def inputs_from_storage(storage: Any, level: str, clip: bool = False,
                        rows: str | None = None) -> tuple[Signal, list[str]]:
    """A level's input Signal from a :class:`lbmsk.io.storage.Storage` (columns of
    :func:`input_columns`; other columns are ignored). Activations/excitations outside [0, 1] are
    an error naming the column and time, or clipped with ``clip`` (reported). Excitation rows are
    read as the file's header says (:func:`excitation_rows`; ``rows`` overrides it): held over the
    step before each row, or linearly interpolated; the notes say which. Returns (signal, notes)."""
    refuse_path(storage, "storage", "inputs_from_storage", "lbmsk.io.storage_reader.read_storage(path)")
    level = check_level(level)
    if rows is not None and level != "excitation":
        raise ArgumentError("excitation_rows", f"applies at the excitation level, not the {level} level")
    required, optional = input_columns(level)
    columns = {name: i for i, name in enumerate(storage.column_names)}
    if level == "active" and not any(name in columns for name in required) and all(c in columns for c in mtg_columns()):
        return _active_from_mtg_torques(storage, columns)
    missing = [name for name in required if name not in columns]
    if missing:
        raise MotionFileError(storage.path, f"missing {level} input column(s) {', '.join(missing)}")
    notes = []
    ignored = [name for name in storage.column_names if name not in required and name not in optional]
    if ignored:
        notes.append(f"ignored input columns: {', '.join(ignored)}")
    n = storage.time.size
    if level in ("torque", "active"):
        values = np.zeros((n, _NQ))
        for i, name in enumerate(optional + required):
            if name in columns:
                values[:, i] = storage.data[:, columns[name]]
        return Signal(storage.time, values), notes
    table = storage.data[:, [columns[name] for name in required]]
    outside = (table < 0.0) | (table > 1.0)
    if outside.any():
        if not clip:
            row, col = (int(i) for i in np.argwhere(outside)[0])
            raise MotionFileError(storage.path, f"{level} {table[row, col]:g} at t = {storage.time[row]:g} s is outside "
                                  "[0, 1] (use --clip to clip)", column=required[col])
        notes.append(f"{int(outside.sum())} {level} value(s) outside [0, 1] clipped")
        table = np.clip(table, 0.0, 1.0)
    per_mtg = deinterleave(table)  # (2, n, 14)
    hold = False
    if level == "excitation":
        reading, why = excitation_rows(storage, rows)
        hold = reading == EXCITATION_ROWS_HELD
        notes.append(f"excitation rows read as {reading} ({why})")
    return Signal(storage.time, per_mtg.transpose(1, 0, 2).reshape(n, N_MTG), hold=hold), notes


def _active_from_mtg_torques(storage: Any, columns: Mapping[str, int]) -> tuple[Signal, list[str]]:
    """The active level from ``lbmsk so``'s mtg_torques table: per joint coordinate the sum of its
    "+" and "-" MTG torques (N·m, signed: the "-" MTG's is <= 0); the pelvis gets none."""
    labels = mtg_columns()
    per_mtg = deinterleave(storage.data[:, [columns[name] for name in labels]])  # (2, n, 14)
    values = np.zeros((storage.time.size, _NQ))
    values[:, 6:] = per_mtg[0] + per_mtg[1]
    ignored = [name for name in storage.column_names if name not in labels]
    notes = ["active torques from MTG torques (<coordinate>_pos + <coordinate>_neg, lbmsk so's mtg_torques); "
             "no pelvis forces (the paper's model has no pelvis actuators)"]
    if ignored:
        notes.append(f"ignored input columns: {', '.join(ignored)}")
    return Signal(storage.time, values), notes


def initial_state_from_storage(storage: Any, model: Model, time: float | None = None,
                               in_degrees: bool | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(q0 (20,), qd0 (20,), a0 (2, 14) or None) from a motion or simulation file, at ``time``
    (s; default the first row; linearly interpolated). Coordinates map as for inverse dynamics
    (degrees converted); ``<coordinate>_speed`` columns give qd0 (0 where absent; deg/s when the
    file is in degrees), ``<coordinate>_pos/_neg`` give a0 (None unless all 28 are present)."""
    # deferred for start-up: lbmsk.io.motion 8 ms
    from lbmsk.io.motion import motion_from_storage

    refuse_path(storage, "storage", "initial_state_from_storage", "lbmsk.io.storage_reader.read_storage(path)")
    degrees = storage.in_degrees if in_degrees is None else in_degrees
    motion = motion_from_storage(storage, model, in_degrees=degrees)
    t = float(storage.time[0] if time is None else time)
    if t < storage.time[0] - 1e-9 or t > storage.time[-1] + 1e-9:
        raise MotionFileError(storage.path, f"initial time {t:g} s is outside the file ({storage.time[0]:g} to {storage.time[-1]:g} s)")

    def at(values: np.ndarray) -> float:
        return float(np.interp(t, storage.time, values))

    q0 = np.array([at(motion.q[:, i]) for i in range(_NQ)])
    columns = {name: i for i, name in enumerate(storage.column_names)}
    qd0 = np.zeros(_NQ)
    for c in COORDINATES:
        label = c.name + SPEED_SUFFIX
        if label in columns:
            scale = math.pi / 180.0 if degrees and not c.translational else 1.0
            qd0[c.index] = scale * at(storage.data[:, columns[label]])
    a0 = None
    if all(name in columns for name in mtg_columns()):
        a0 = deinterleave(np.array([[at(storage.data[:, columns[name]]) for name in mtg_columns()]]))[:, 0]
    return q0, qd0, a0
