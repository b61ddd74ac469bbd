"""Writing an NMPC run (:class:`lbmsk.control.nmpc.NMPCResult`): the outputs written into one
folder (:data:`OUTPUT_NAMES`), every table with lbmsk's provenance header (the reference is read
by :func:`lbmsk.io.motion.read_reference_motion`).

* ``trajectory.sto``: the plant's closed-loop q, q̇ and activations at the control instants;
* ``controls.sto``: the excitations applied over each period (``<coordinate>_pos``/``_neg``), each
  written at the period's end (``excitation_rows = held_over_preceding_step``; the first row repeats
  the second), on the trajectory's times;
* ``reference.sto``: the reference q at the control instants;
* ``steps.csv``: per control step the solve time (s), its constraint-evaluation and QP parts, SQP
  iterations, success (1/0), the largest scaled constraint violation and the QP status code
  (the codes' meanings in the header);
* ``summary.json``: :meth:`lbmsk.control.nmpc.NMPCResult.summary` plus the inputs.

Rotations are written in degrees (``inDegrees=yes``), as OpenSim writes motions.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from lbmsk._version import __version__
from lbmsk.conventions import EXCITATION_ROWS_HELD, EXCITATION_ROWS_KEY
from lbmsk.io.atomic import atomic_write_text, staged_outputs
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import COORDINATE_NAMES, COORDINATES
from lbmsk.muscle.labels import interleave, mtg_columns

OUTPUT_NAMES = ("trajectory.sto", "controls.sto", "reference.sto", "steps.csv", "summary.json")


def _degrees_scale() -> np.ndarray:
    return np.array([1.0 if c.translational else 180.0 / math.pi for c in COORDINATES])


def write_nmpc(result, out_dir: str | Path, header: Mapping[str, str] | None = None,
               inputs: Mapping[str, object] | None = None) -> list[Path]:
    """Write :data:`OUTPUT_NAMES` into ``out_dir``, staged and moved in together
    (:func:`lbmsk.io.atomic.staged_outputs`); returns their paths."""
    out = Path(out_dir)
    items = {"lbmsk_version": __version__, "controller": "NMPC, Eq. 15 under Eq. 16 (lbmsk.control.nmpc)",
             "period_s": f"{result.period:g}", "horizon_s": f"{result.horizon:g}", "nodes": str(result.nodes),
             "tracked": " ".join(result.coordinates), "pelvis": "fixed (no contact model)"}
    items.update({str(k): str(v) for k, v in (header or {}).items()})
    scale = _degrees_scale()
    speeds = [c + "_speed" for c in COORDINATE_NAMES]
    a = result.a.transpose(1, 0, 2)  # (2, K+1, 14)
    with staged_outputs():  # all five or none (a full disk, Ctrl-C)
        write_storage(out / "trajectory.sto", result.time, list(COORDINATE_NAMES) + speeds + mtg_columns(),
                      np.hstack([result.q * scale, result.qd * scale, interleave(a)]), name="lbmsk nmpc trajectory",
                      in_degrees=True, header={**items, "units": "s; m and m/s (pelvis_t*), deg and deg/s; activations 0-1"})
        # Period k's excitation, applied over [t_k, t_(k+1)), is written at the period's end: the rows
        # are then held over the step before each (excitation_rows), as lbmsk so --solver dynamic's,
        # on the trajectory's times; the first row repeats the second.
        u = result.u.transpose(1, 0, 2)
        u = np.concatenate([u[:, :1], u], axis=1)
        write_storage(out / "controls.sto", result.time, mtg_columns(), interleave(u), name="lbmsk nmpc excitations",
                      header={**items, "units": "excitations 0-1, each held over the period that ends at its time",
                              EXCITATION_ROWS_KEY: EXCITATION_ROWS_HELD})
        write_storage(out / "reference.sto", result.time, list(COORDINATE_NAMES), result.q_ref * scale,
                      name="lbmsk nmpc reference", in_degrees=True, header={**items, "units": "s; m (pelvis_t*), deg"})
        codes = sorted(set(result.status))
        steps = np.column_stack([result.solve_s, result.eval_s, result.qp_s, result.iterations, result.success.astype(float),
                                 result.violation, [codes.index(s) for s in result.status]])
        write_storage(out / "steps.csv", result.time[:-1], ["solve_s", "eval_s", "qp_s", "iterations", "success",
                                                            "violation", "status_code"], steps, name="lbmsk nmpc steps",
                      header={**items, "status_codes": "; ".join(f"{i}={s}" for i, s in enumerate(codes))})
        summary = {"lbmsk_version": __version__, **result.summary(), "inputs": dict(inputs or {})}
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=str) + "\n")
    return [out / name for name in OUTPUT_NAMES]
