"""Writing a forward simulation (:class:`lbmsk.dynamics.forward.SimulationResult`) as a motion.

:func:`write_simulation` writes Storage v1 (``.sto``/``.mot``) or CSV: time, then the
20 coordinates (named as the model's, so ``lbmsk id`` reads the file as a motion), the 20
``<coordinate>_speed`` columns and, at the activation and excitation levels, the 28 activations
``<coordinate>_pos`` / ``<coordinate>_neg``. Angles are written in **radians** with
``inDegrees=no`` by default (lossless: floats are written in shortest round-trip form);
``in_degrees=True`` writes rotational coordinates in degrees and their speeds in deg/s with
``inDegrees=yes``, as OpenSim motions usually are. Translations stay in m and m/s, activations in
0-1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from lbmsk._version import __version__
from lbmsk.conventions import SPEED_SUFFIX
from lbmsk.dynamics.forward import SimulationResult
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import COORDINATE_NAMES, COORDINATES
from lbmsk.muscle.labels import interleave, mtg_columns


def simulation_columns(with_activations: bool) -> list[str]:
    """Output column labels: the 20 coordinates, ``<coordinate>_speed`` and, optionally, the 28 activations."""
    columns = list(COORDINATE_NAMES) + [name + SPEED_SUFFIX for name in COORDINATE_NAMES]
    return columns + (mtg_columns() if with_activations else [])


def write_simulation(result: SimulationResult, path: str | Path, header: Mapping[str, object] | None = None,
                     in_degrees: bool = False) -> Path:
    """Write the motion (q, qd and a) atomically as Storage v1 (.sto/.mot) or CSV (.csv): columns
    of :func:`simulation_columns`; radians (``inDegrees=no``) unless ``in_degrees`` (rotations in
    deg and deg/s). The file reads back with ``lbmsk id`` as a motion (the extra columns are
    ignored and reported)."""
    scale = np.array([1.0 if c.translational or not in_degrees else 180.0 / math.pi for c in COORDINATES])
    blocks = [result.q * scale, result.qd * scale]
    if result.a is not None:
        blocks.append(interleave(result.a))
    items = {"lbmsk_version": __version__, "level": result.level, "integrator": result.integrator.describe(),
             "passive_torques": "on" if result.passive and result.level != "torque" else "off",
             "contact_model": "none (external loads are prescribed inputs only)" if result.contact_wrenches is None
             else "smooth sphere-floor contact (floor y = 0), data/contact.csv"}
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
