"""``lbmsk track``'s outputs: the tables (OpenSim Storage or CSV) and summary.json.

Files in the output folder (stems in :data:`OUTPUT_STEMS`; a result that did not converge writes
``<stem>_not_converged.<ext>`` and ``summary_not_converged.json`` instead, beside an earlier
converged result, which it never replaces; its summary says ``"status": "not converged"``):

* ``kinematics`` -- the tracked q at the nodes, degrees for rotations and m for the pelvis
  translations, ``inDegrees=yes`` like OpenSim's IK output (columns: lbmsk's coordinate names);
* ``reference_kinematics`` -- the reference it tracked (same layout);
* ``activations``, ``excitations`` (each held over the interval before its node, as ``lbmsk so
  --solver dynamic``'s: ``excitation_rows = held_over_preceding_step``, from Eq. 9's inverse at the
  interval's mean activation and mean rate, clipped to [0, 1]), ``mtg_torques`` (a C,
  N·m) -- columns ``<coordinate>_pos`` / ``_neg``;
* ``joint_torques`` -- Eq. 12 (MTGs plus passive), N·m, ``<coordinate>_moment``;
* ``residuals`` -- the six pelvis residual actuators, ``pelvis_t*_force`` (N) and ``*_moment`` (N·m);
* ``lumbar_moments`` (with the upper body only) -- the torque the prescribed lumbar joint needs,
  ``lumbar_extension_moment`` etc. (N·m), and the upper body's wrench at the LJC in the pelvis frame,
  ``lumbar_force_x`` ... (N) and ``lumbar_moment_x`` ... (N·m); the kinematics tables then end with the
  lumbar angles (``lumbar_extension``, ``lumbar_bending``, ``lumbar_rotation``, degrees), prescribed;
* ``grf.mot`` (``grf.csv``), with contact only -- the feet's contact forces in OpenSim's GRF
  columns (:mod:`lbmsk.outputs.grf`: right foot unprefixed, left ``1_``);
* ``summary.json`` -- tracking RMS per coordinate (degrees, or m for translations), residual RMS and
  peaks (N and % body weight, N·m and % body weight x height), the lumbar joint, solver status,
  iterations, wall time, weights, notes.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk.control.track_summary import summary
from lbmsk.conventions import EXCITATION_ROWS_HELD, EXCITATION_ROWS_KEY, generalized_force_label
from lbmsk.errors import InputError
from lbmsk.io.atomic import atomic_write_text, staged_outputs
from lbmsk.io.output_paths import with_sidecars
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import COORDINATES, JOINT_NAMES
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES
from lbmsk.muscle.labels import interleave, mtg_columns
from lbmsk.outputs.motion_table import motion_table

OUTPUT_STEMS = ("kinematics", "reference_kinematics", "activations", "excitations", "mtg_torques", "joint_torques",
                "residuals", "lumbar_moments")
LUMBAR_STEM = "lumbar_moments"  # written only when the model carries the upper body
LUMBAR_WRENCH_LABELS = [f"lumbar_{kind}_{axis}" for kind in ("force", "moment") for axis in "xyz"]
NOT_CONVERGED_SUFFIX = "_not_converged"
SUMMARY = "summary.json"


GRF_STEM = "grf"


def output_names(fmt: str, converged: bool, lumbar: bool = True, contact: bool = True) -> list[str]:
    """The file names of one result set (``fmt`` "sto" or "csv"; ``lumbar``: with the lumbar moments
    table; ``contact``: with the ground reactions, ``grf.mot`` or ``grf.csv``, before the summary); the
    not-converged set has names of its own throughout, so that it never lands on a converged result."""
    suffix = "" if converged else NOT_CONVERGED_SUFFIX
    stems = [stem for stem in OUTPUT_STEMS if lumbar or stem != LUMBAR_STEM]
    grf = [f"{GRF_STEM}{suffix}.{'mot' if fmt == 'sto' else fmt}"] if contact else []
    return [f"{stem}{suffix}.{fmt}" for stem in stems] + grf + [f"summary{suffix}.json"]


def all_output_names(fmt: str) -> list[str]:
    """Both sets (a converged run removes an earlier run's not-converged files; a run that does not
    converge leaves an earlier converged set as it is)."""
    return list(dict.fromkeys(output_names(fmt, True) + output_names(fmt, False)))


def write_tracking(result: Any, out_dir: str | Path, fmt: str = "sto", header: Mapping[str, object] | None = None) -> list[Path]:
    """Write the tables and summary (module doc) into ``out_dir``: staged in a folder inside it
    (:func:`lbmsk.io.atomic.staged_outputs`), then moved in together, so that a failure (a full
    disk, Ctrl-C) leaves the folder as it was. A converged result removes the not-converged files an
    earlier run left; a result that did not converge touches only its own ``*_not_converged``
    files. Returns the paths."""
    if fmt not in ("sto", "csv"):
        raise InputError(f"output format must be 'sto' or 'csv', got '{fmt}'")
    out = Path(out_dir)
    items = {**dict(header or {}), "solver_status": "converged" if result.success else f"NOT CONVERGED ({result.status})"}
    joint_moments = [generalized_force_label(name, False) for name in JOINT_NAMES]
    lumbar = result.lumbar_moments is not None
    # the prescribed lumbar angles (rad) after the model's coordinates, as lbmsk id reads them back
    angles = result.problem.lumbar[:, :3] if lumbar else None
    pelvis_labels = [generalized_force_label(c.name, c.translational) for c in COORDINATES[:6]]
    tables = {
        "kinematics": (*motion_table(result.q, angles), True, "tracked coordinates: deg, pelvis translations m"
                       + ("; lumbar angles prescribed" if lumbar else "")),
        "reference_kinematics": (*motion_table(result.problem.q_ref, angles), True, "reference coordinates: deg, m"),
        "activations": (mtg_columns(), interleave(result.activations), False, "MTG activations (0-1)"),
        "excitations": (mtg_columns(), interleave(result.held_excitations()), False,
                        "MTG excitations (0-1), each held over the interval before its node (excitation_rows)"),
        "mtg_torques": (mtg_columns(), interleave(result.mtg_torques), False, "MTG torques a C in N*m"),
        "joint_torques": (joint_moments, result.joint_torques, False, "Eq. 12 joint torques (MTGs + passive) in N*m"),
        "residuals": (pelvis_labels, result.residuals, False, "pelvis residual actuators: forces N, moments N*m"),
    }
    if lumbar:
        tables[LUMBAR_STEM] = (
            [generalized_force_label(name, False) for name in LUMBAR_COORDINATE_NAMES] + LUMBAR_WRENCH_LABELS,
            np.hstack([result.lumbar_moments, result.lumbar_wrench]), False,
            "prescribed lumbar joint: torque it needs (N*m); upper body's wrench at the LJC, pelvis frame (N, N*m)")
    contact = getattr(result, "ground_reactions", None) is not None
    names = output_names(fmt, result.success, lumbar, contact)
    finals = [out / name for name in names]
    stems = [stem for stem in OUTPUT_STEMS if lumbar or stem != LUMBAR_STEM]
    with staged_outputs() as staged:
        for stem, final in zip(stems, finals):
            labels, data, degrees, what = tables[stem]
            extra = {EXCITATION_ROWS_KEY: EXCITATION_ROWS_HELD} if stem == "excitations" else {}
            write_storage(final, result.time, labels, data, name=f"lbmsk track {stem}", in_degrees=degrees,
                          header={**items, "contents": what, **extra})
        if contact:
            # deferred for start-up: lbmsk.outputs.grf 3 ms
            from lbmsk.outputs.grf import write_grf

            write_grf(result.time, result.ground_reactions, finals[len(stems)], items)
        text = json.dumps({**summary(result), "inputs": {k: v for k, v in items.items() if k != "solver_status"}}, indent=2)
        atomic_write_text(finals[-1], text + "\n")
        if result.success:
            for stale in with_sidecars(out / name for name in all_output_names(fmt) if name not in names):
                if stale.is_file():
                    staged.remove(stale)  # the other set, an earlier lbmsk run's (check_outputs cleared it)
    return finals
