"""``lbmsk track``'s outputs: the tables (OpenSim Storage or CSV) and summary.json.

Files in the output folder (stems in :data:`OUTPUT_STEMS`; a result that did not converge writes
``<stem>_not_converged.<ext>`` instead, and summary.json says ``"status": "not converged"``):

* ``kinematics`` -- the tracked q at the nodes, degrees for rotations and m for the pelvis
  translations, ``inDegrees=yes`` like OpenSim's IK output (columns: lbmsk's coordinate names);
* ``reference_kinematics`` -- the reference it tracked (same layout);
* ``activations``, ``excitations`` (Eq. 9's exact inverse at the nodes), ``mtg_torques`` (a C,
  N·m) -- columns ``<coordinate>_pos`` / ``_neg``;
* ``joint_torques`` -- Eq. 12 (MTGs plus passive), N·m, ``<coordinate>_moment``;
* ``residuals`` -- the six pelvis residual actuators, ``pelvis_t*_force`` (N) and ``*_moment`` (N·m);
* ``summary.json`` -- tracking RMS per coordinate (degrees, or m for translations), residual RMS and
  peaks (N, N·m and % body weight), solver status, iterations, wall time, weights, notes.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk.control.track_summary import summary
from lbmsk.conventions import generalized_force_label
from lbmsk.errors import InputError
from lbmsk.io.atomic import atomic_write_text
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import COORDINATE_NAMES, COORDINATES, JOINT_NAMES
from lbmsk.muscle.labels import interleave, mtg_columns

OUTPUT_STEMS = ("kinematics", "reference_kinematics", "activations", "excitations", "mtg_torques", "joint_torques",
                "residuals")
NOT_CONVERGED_SUFFIX = "_not_converged"
SUMMARY = "summary.json"


def output_names(fmt: str, converged: bool) -> list[str]:
    """The file names of one result set (``fmt`` "sto" or "csv")."""
    suffix = "" if converged else NOT_CONVERGED_SUFFIX
    return [f"{stem}{suffix}.{fmt}" for stem in OUTPUT_STEMS] + [SUMMARY]


def all_output_names(fmt: str) -> list[str]:
    """Both sets (a converged run removes an earlier run's not-converged files, and the reverse)."""
    return list(dict.fromkeys(output_names(fmt, True) + output_names(fmt, False)))


def _degrees(q: np.ndarray) -> np.ndarray:
    out = q.copy()
    rotations = [not c.translational for c in COORDINATES]
    out[:, rotations] = np.degrees(out[:, rotations])
    return out




def write_tracking(result: Any, out_dir: str | Path, fmt: str = "sto", header: Mapping[str, object] | None = None) -> list[Path]:
    """Write the tables and summary.json (module doc) into ``out_dir``: staged in a temporary
    folder beside it, then moved in, so that a failure leaves the folder as it was. Files of the
    other set (converged / not converged) that an earlier run left are removed. Returns the paths."""
    if fmt not in ("sto", "csv"):
        raise InputError(f"output format must be 'sto' or 'csv', got '{fmt}'")
    out = Path(out_dir)
    items = {**dict(header or {}), "solver_status": "converged" if result.success else f"NOT CONVERGED ({result.status})"}
    suffix = "" if result.success else NOT_CONVERGED_SUFFIX
    joint_moments = [generalized_force_label(name, False) for name in JOINT_NAMES]
    pelvis_labels = [generalized_force_label(c.name, c.translational) for c in COORDINATES[:6]]
    tables = {
        "kinematics": (list(COORDINATE_NAMES), _degrees(result.q), True, "tracked coordinates: deg, pelvis translations m"),
        "reference_kinematics": (list(COORDINATE_NAMES), _degrees(result.problem.q_ref), True, "reference coordinates: deg, m"),
        "activations": (mtg_columns(), interleave(result.activations), False, "MTG activations (0-1)"),
        "excitations": (mtg_columns(), interleave(result.excitations), False,
                        "MTG excitations (0-1), Eq. 9 inverted at the nodes"),
        "mtg_torques": (mtg_columns(), interleave(result.mtg_torques), False, "MTG torques a C in N*m"),
        "joint_torques": (joint_moments, result.joint_torques, False, "Eq. 12 joint torques (MTGs + passive) in N*m"),
        "residuals": (pelvis_labels, result.residuals, False, "pelvis residual actuators: forces N, moments N*m"),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        staged = []
        for stem in OUTPUT_STEMS:
            labels, data, degrees, what = tables[stem]
            path = staging / f"{stem}{suffix}.{fmt}"
            write_storage(path, result.time, labels, data, name=f"lbmsk track {stem}", in_degrees=degrees,
                          header={**items, "contents": what})
            staged.append(path)
        text = json.dumps({**summary(result), "inputs": {k: v for k, v in items.items() if k != "solver_status"}}, indent=2)
        atomic_write_text(staging / SUMMARY, text + "\n")
        staged.append(staging / SUMMARY)
        out.mkdir(parents=True, exist_ok=True)
        blocked = [str(out / p.name) for p in staged if (out / p.name).is_dir()]
        if blocked:
            raise InputError(f"{blocked[0]}: is a folder, cannot write an output file there")
        for path in staged:
            os.replace(path, out / path.name)
        for name in set(all_output_names(fmt)) - {p.name for p in staged}:
            stale = out / name
            if stale.is_file():
                stale.unlink()  # the other set, an earlier lbmsk run's (check_outputs cleared it)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out / p.name for p in staged]
