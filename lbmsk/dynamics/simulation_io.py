"""Forward-simulation results and files: :class:`SimulationResult`, the output columns, writing a
motion (:func:`write_simulation`), and reading inputs and initial states from Storage files.

:func:`write_simulation` writes a motion as Storage v1 (``.sto``/``.mot``) or CSV: time, then the
20 coordinates (named as the model's, so ``lbmsk id`` reads the file as a motion), the 20
``<coordinate>_speed`` columns and, at the activation and excitation levels, the 28 activations
``<coordinate>_pos`` / ``<coordinate>_neg``. Angles are written in **radians** with
``inDegrees=no`` by default (lossless: floats are written in shortest round-trip form);
``in_degrees=True`` writes rotational coordinates in degrees and their speeds in deg/s with
``inDegrees=yes``, as OpenSim motions usually are. Translations stay in m and m/s, activations in
0-1.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk.conventions import MTG_SUFFIXES, SPEED_SUFFIX, generalized_force_label
from lbmsk.dynamics.integrators import Integrator
from lbmsk.dynamics.signals import N_JOINTS, N_MTG, Signal, check_level
from lbmsk.errors import MotionFileError
from lbmsk.model.coordinates import BY_NAME, COORDINATE_NAMES, COORDINATES, JOINT_NAMES, N_COORDINATES
from lbmsk.model.multibody import Model
from lbmsk.muscle.labels import deinterleave as _deinterleave
from lbmsk.muscle.labels import interleave as _interleave
from lbmsk.muscle.labels import mtg_columns as activation_columns

_NQ = N_COORDINATES  # 20


@dataclasses.dataclass
class SimulationResult:
    """A forward simulation sampled at ``time`` (s, (n,)).

    ``q``, ``qd``, ``qdd`` (n, 20): m, m/s, m/s² for ``pelvis_t*`` and rad, rad/s, rad/s² otherwise;
    ``generalized_forces`` (n, 20): the actuators' forces (N) and torques (N·m) that acted (joint
    torques incl. passive, the input τ, plus any extra torque; external loads not included);
    ``a`` (2, n, 14): activations (the input at the activation level, the state at the excitation
    level; None below); ``u`` (2, n, 14): the excitations (excitation level only)."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    generalized_forces: np.ndarray
    a: np.ndarray | None
    u: np.ndarray | None
    level: str
    integrator: Integrator
    locked: tuple[str, ...] = ()
    passive: bool = True
    nfev: int = 0
    wall_time_s: float = 0.0
    kernel: str = "none"
    notes: list[str] = dataclasses.field(default_factory=list)
    coordinate_names: tuple[str, ...] = COORDINATE_NAMES

    @property
    def n_frames(self) -> int:
        return self.time.size

    @property
    def real_time_factor(self) -> float:
        """Simulated time over wall-clock time."""
        span = float(self.time[-1] - self.time[0])
        return span / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def column(self, name: str) -> np.ndarray:
        """q of a coordinate, its ``_speed``, or an activation ``<coordinate>_pos``/``_neg``."""
        if name in BY_NAME:
            return self.q[:, BY_NAME[name].index]
        if name.endswith(SPEED_SUFFIX) and name.removesuffix(SPEED_SUFFIX) in BY_NAME:
            return self.qd[:, BY_NAME[name.removesuffix(SPEED_SUFFIX)].index]
        for row, suffix in enumerate(MTG_SUFFIXES):
            if name.endswith(suffix) and name.removesuffix(suffix) in JOINT_NAMES and self.a is not None:
                return self.a[row, :, JOINT_NAMES.index(name.removesuffix(suffix))]
        raise KeyError(name)


def simulation_columns(with_activations: bool) -> list[str]:
    """Output column labels: the 20 coordinates, ``<coordinate>_speed`` and, optionally, the 28 activations."""
    columns = list(COORDINATE_NAMES) + [name + SPEED_SUFFIX for name in COORDINATE_NAMES]
    return columns + (activation_columns() if with_activations else [])


def write_simulation(result: SimulationResult, path: str | Path, header: Mapping[str, str] | None = None,
                     in_degrees: bool = False) -> Path:
    """Write the motion (q, qd and a) atomically as Storage v1 (.sto/.mot) or CSV (.csv): columns
    of :func:`simulation_columns`; radians (``inDegrees=no``) unless ``in_degrees`` (rotations in
    deg and deg/s). The file reads back with ``lbmsk id`` as a motion (the extra columns are
    ignored and reported)."""
    from lbmsk._version import __version__
    from lbmsk.io.storage import write_storage

    scale = np.array([1.0 if c.translational or not in_degrees else 180.0 / math.pi for c in COORDINATES])
    blocks = [result.q * scale, result.qd * scale]
    if result.a is not None:
        blocks.append(_interleave(result.a))
    items = {"lbmsk_version": __version__, "level": result.level, "integrator": result.integrator.describe(),
             "passive_torques": "on" if result.passive and result.level != "torque" else "off",
             "contact_model": "none (external loads are prescribed inputs only)"}
    if result.locked:
        items["locked"] = " ".join(result.locked)
    items.update({str(k): str(v) for k, v in (header or {}).items()})
    unit = "deg and deg/s" if in_degrees else "rad and rad/s"
    items["units"] = f"time in s; pelvis_t* in m and m/s; rotations in {unit}; activations 0-1"
    for i, note in enumerate(result.notes, 1):
        items[f"note_{i}"] = note
    write_storage(path, result.time, simulation_columns(result.a is not None), np.hstack(blocks),
                  name="lbmsk forward simulation", in_degrees=in_degrees, header=items)
    return Path(path)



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
    return activation_columns(), []


def inputs_from_storage(storage: Any, level: str, clip: bool = False) -> tuple[Signal, list[str]]:
    """A level's input Signal from a :class:`lbmsk.io.storage.Storage` (columns of
    :func:`input_columns`; other columns are ignored). Activations/excitations outside [0, 1] are
    an error naming the column and time, or clipped with ``clip`` (reported). Returns
    (signal, notes)."""
    level = check_level(level)
    required, optional = input_columns(level)
    columns = {name: i for i, name in enumerate(storage.column_names)}
    if level == "active" and not any(name in columns for name in required) and all(c in columns for c in activation_columns()):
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
    per_mtg = _deinterleave(table)  # (2, n, 14)
    return Signal(storage.time, per_mtg.transpose(1, 0, 2).reshape(n, N_MTG)), notes


def _active_from_mtg_torques(storage: Any, columns: Mapping[str, int]) -> tuple[Signal, list[str]]:
    """The active level from ``lbmsk so``'s mtg_torques table: per joint coordinate the sum of its
    "+" and "-" MTG torques (N·m, signed: the "-" MTG's is <= 0); the pelvis gets none."""
    labels = activation_columns()
    per_mtg = _deinterleave(storage.data[:, [columns[name] for name in labels]])  # (2, n, 14)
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
    from lbmsk.io.motion import motion_from_storage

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
    if all(name in columns for name in activation_columns()):
        a0 = _deinterleave(np.array([[at(storage.data[:, columns[name]]) for name in activation_columns()]]))[:, 0]
    return q0, qd0, a0
