"""Writing a static-optimisation result (:class:`lbmsk.optimisation.static.StaticOptimizationResult`):
seven tables (Storage v1 ``.sto`` or CSV + JSON sidecar) and ``summary.json`` in one folder,
replaced as a set."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

from lbmsk.conventions import EXCITATION_ROWS_HELD, EXCITATION_ROWS_INTERPOLATED, EXCITATION_ROWS_KEY, generalized_force_label
from lbmsk.errors import InputError
from lbmsk.io.atomic import atomic_write_text, staged_outputs
from lbmsk.io.storage_writer import write_storage
from lbmsk.io.tables import sidecar_path
from lbmsk.model.coordinates import JOINT_NAMES, PELVIS_NAMES
from lbmsk.muscle.labels import interleave, mtg_columns
from lbmsk.optimisation.static import StaticOptimizationResult, locked_note

OUTPUT_STEMS = ("activations", "mtg_torques", "passive_torques", "reserves", "excitations", "residuals",
                "constraint_torques")


def write_static_optimization(result: StaticOptimizationResult, out_dir: str | Path, fmt: str = "sto",
                              header: Mapping[str, object] | None = None, *, include_timing: bool = True,
                              summary_extra: Mapping[str, object] | None = None) -> list[Path]:
    """Write the seven tables (``.sto`` Storage v1 or ``.csv`` + JSON sidecar) and ``summary.json``
    into ``out_dir``, staged and moved in together (:func:`lbmsk.io.atomic.staged_outputs`);
    returns the paths. ``include_timing=False`` leaves the run-dependent timings out of
    ``summary.json`` (byte-identical files for identical inputs); ``summary_extra`` adds entries to
    it (e.g. the pelvis residuals in % body weight, which need the subject)."""
    if fmt not in ("sto", "csv"):
        raise InputError(f"output format must be 'sto' or 'csv', got '{fmt}'")
    out = Path(out_dir)
    items = dict(header or {})
    assert result.constraint_torques is not None  # StaticOptimizationResult.__post_init__ sets it
    tables = {
        "activations": (mtg_columns(), interleave(result.activations), "activations (0-1)"),
        "mtg_torques": (mtg_columns(), interleave(result.mtg_torques), "MTG torques in N*m"),
        "passive_torques": (list(JOINT_NAMES), result.passive_torques, "passive torques (Eq. 5) in N*m"),
        "reserves": ([f"{name}_reserve" for name in JOINT_NAMES], result.reserves, "reserve torques in N*m"),
        "excitations": (mtg_columns(), interleave(result.excitations), "excitations (Eq. 9 inverted, not clipped; rows read as excitation_rows says)"),
        "residuals": ([f"{name}_force" if name.endswith(("tx", "ty", "tz")) else f"{name}_moment" for name in PELVIS_NAMES],
                      result.residuals, "pelvis residuals: forces in N, moments in N*m"),
        "constraint_torques": ([generalized_force_label(name, False) for name in JOINT_NAMES], result.constraint_torques,
                               "constraint torques of locked coordinates (ID minus passive) in N*m, 0 elsewhere"),
    }
    # How simulate --level excitation reads the rows back: the dynamic solver's u_k is held over
    # (t_(k-1), t_k] (its Eq. 9 transcription); the frame-by-frame solvers' are values at the frames.
    rows = EXCITATION_ROWS_HELD if result.solution.solver == "dynamic" else EXCITATION_ROWS_INTERPOLATED
    if result.locked and "locked" not in items:
        items["locked"] = locked_note(result.locked)
    # Write the whole set into a temporary folder beside the target, then move each file in: a
    # failure anywhere leaves the target as it was (no partial set of results).
    written = []
    with staged_outputs():  # the set appears whole or not at all (a full disk, Ctrl-C, a folder in the way)
        for stem in OUTPUT_STEMS:
            labels, data, what = tables[stem]
            path = out / f"{stem}.{fmt}"
            extra = {EXCITATION_ROWS_KEY: rows} if stem == "excitations" else {}
            write_storage(path, result.time, labels, data, name=f"lbmsk static optimization {stem}",
                          header={**items, "contents": what, "solver": result.solution.solver, **extra})
            if fmt == "csv":  # the CSV's JSON sidecar goes with it (lbmsk.io.tables)
                written.append(sidecar_path(path))
            written.append(path)
        summary = {**result.summary(include_timing=include_timing), EXCITATION_ROWS_KEY: rows, **dict(summary_extra or {}),
                   "inputs": dict(items)}
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
        written.append(out / "summary.json")
    return written
