"""Running one trial of a batch: inverse dynamics (and static optimisation) of one manifest row,
its outputs written into a staging folder and committed whole into ``OUTDIR/<trial>``.

:func:`run_trial` is a plain top-level function that both engines (local processes, Dask) call; it
never raises for a bad trial: the one-line message the single commands print is in the result.
The pipeline is the one ``lbmsk id`` / ``lbmsk so`` run: the same library functions
(:func:`lbmsk.io.motion.motion_from_storage`, :func:`lbmsk.io.external_loads.external_loads_from_files`,
:func:`lbmsk.dynamics.inverse.inverse_dynamics`, :func:`lbmsk.optimisation.static.static_optimization`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import socket
import sys
import time
import warnings
from pathlib import Path
from typing import Any

from lbmsk.batch.manifest import Trial, input_files
from lbmsk.batch.markers import MARKER_NAME, fingerprint, marker_document, marker_matches, relative, sha256
from lbmsk.batch.outputs import commit, new_stage
from lbmsk.conventions import SO_SOLVERS
from lbmsk.errors import ArgumentError, LbmskError, ManifestError, SubjectRangeWarning
from lbmsk.io.atomic import fsync_dir

STEPS = ("id", "so")
FORMATS = ("sto", "csv")
SOLVERS = SO_SOLVERS
ID_STEM = "id"


@dataclasses.dataclass(frozen=True)
class TrialTask:
    """What a worker needs to run one trial (picklable)."""

    trial: Trial
    out_dir: str  # OUTDIR, absolute
    steps: tuple[str, ...] = ("id",)
    solver: str = "exact"
    fmt: str = "sto"
    resume: bool = False
    # Checks of the inputs' physics overruled for every trial: "small_angles" (radians declared as
    # degrees) and the load checks of lbmsk.dynamics.load_plausibility ("cop_off_foot", "grf_vs_weight").
    overrule: tuple[str, ...] = ()


@dataclasses.dataclass
class TrialResult:
    """``status``: "ok", "failed", "not_run" (interrupted before it ran) or "skipped" (a globbed
    force file, not a motion: ``error`` says why). Residuals: max |.| of the
    pelvis forces (N) and moments (N*m); ``max_reserve_Nm`` over all DoFs (the so step only)."""

    trial: str
    status: str
    error: str = ""
    frames: int | None = None
    seconds: float | None = None
    max_pelvis_residual_N: float | None = None
    max_pelvis_residual_Nm: float | None = None
    max_reserve_Nm: float | None = None
    reused: bool = False  # complete from an earlier run (resume), not recomputed
    warnings: tuple[str, ...] = ()
    worker: str = ""  # host:pid that ran it
    peak_rss_mb: float | None = None  # the worker's peak resident memory after the trial
    cpu_seconds: float | None = None  # CPU time of the worker process for this trial

    @property
    def ok(self) -> bool:
        return self.status == "ok"




def error_message(exc: BaseException) -> str:
    """The one-line message ``lbmsk`` prints for ``exc`` (after ``lbmsk: error:``)."""
    if isinstance(exc, LbmskError):
        message = str(exc)
    elif isinstance(exc, FileNotFoundError):
        message = f"{exc.filename}: file not found"
    elif isinstance(exc, OSError):
        message = f"{getattr(exc, 'filename', '') or ''}: {exc.strerror or exc}"
    elif isinstance(exc, MemoryError):
        message = "out of memory"
    else:
        message = f"internal error: {type(exc).__name__}: {exc}"
    return " ".join(message.split())


def shorten(message: str, base: Path) -> str:
    """Paths in a message as the manifest names them (relative to its folder)."""
    return message.replace(f"{base}{os.sep}", "")


def failed(task: TrialTask, message: str) -> TrialResult:
    return TrialResult(task.trial.name, "failed", message)


def subject_of(trial: Trial):
    """The trial's Subject: its subject file, the fields overriding the file's."""
    # deferred for start-up: lbmsk.model.subject 14 ms
    from lbmsk.model.subject import Subject

    fields = dict(trial.subject_fields)
    if trial.subject_file is not None:
        subject = Subject.from_toml(trial.subject_file)
        if fields:
            subject = Subject.from_mapping({**subject.to_dict(), **fields}, source=trial.subject_source)
        return subject
    return Subject.from_mapping(fields, source=trial.subject_source)


def output_names(task: TrialTask) -> list[str]:
    """The files the trial writes into its folder (besides the marker)."""
    # deferred for start-up: lbmsk.outputs.static_optimisation 392 ms
    from lbmsk.outputs.static_optimisation import OUTPUT_STEMS

    stems = [ID_STEM] + (list(OUTPUT_STEMS) if "so" in task.steps else [])
    names = [f"{stem}.{task.fmt}" for stem in stems]
    if task.fmt == "csv":  # each CSV table's JSON sidecar (lbmsk.io.tables)
        names += [f"{stem}.json" for stem in stems]
    return names + (["summary.json"] if "so" in task.steps else [])


def _peak_rss_mb() -> float | None:
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def run_trial(task: TrialTask) -> TrialResult:
    """Run one trial (picklable, top-level: the function both the process pool and Dask call).
    Never raises for a bad trial: the error's one-line message is in the result."""
    trial = task.trial
    start, cpu_start = time.perf_counter(), time.process_time()
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if trial.error:
                raise ManifestError(trial.error)
            result = _run_trial(task)
    except Exception as exc:  # noqa: BLE001 - a bad trial fails alone; KeyboardInterrupt, SystemExit propagate
        result = TrialResult(trial.name, "failed", shorten(error_message(exc), trial.base_dir))
    if not result.reused:
        result.seconds = time.perf_counter() - start
    messages = [" ".join(shorten(str(w.message), trial.base_dir).split()) for w in caught]
    result.warnings = tuple(dict.fromkeys(messages))
    result.worker = f"{socket.gethostname()}:{os.getpid()}"
    result.peak_rss_mb = _peak_rss_mb()
    result.cpu_seconds = time.process_time() - cpu_start
    return result


def _run_trial(task: TrialTask) -> TrialResult:
    import numpy as np

    # deferred for start-up: lbmsk.io.atomic 3 ms, lbmsk.model.multibody 267 ms, lbmsk.outputs.inverse_dynamics 270 ms
    # deferred for start-up: lbmsk.outputs.provenance 231 ms
    from lbmsk.io.atomic import atomic_write_text
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.inverse_dynamics import write_inverse_dynamics
    from lbmsk.outputs.provenance import provenance_header

    trial = task.trial
    out_dir = Path(task.out_dir)
    final = out_dir / trial.name
    with warnings.catch_warnings():
        if "so" not in task.steps:  # inverse dynamics never evaluates the strength regression

            warnings.filterwarnings("ignore", category=SubjectRangeWarning)
        subject = subject_of(trial)
    expected = output_names(task)
    fingerprinted = None
    if task.resume:
        try:  # an unreadable input: no match; the run below words the error
            fingerprinted = fingerprint(task, subject)
        except (LbmskError, OSError):
            pass
        marker = marker_matches(final, fingerprinted[0], expected) if fingerprinted else None
        if marker is not None:
            marked = marker.get("metrics", {})
            return TrialResult(trial.name, "ok", frames=marked.get("frames"), seconds=0.0,
                               max_pelvis_residual_N=marked.get("max_pelvis_residual_N"),
                               max_pelvis_residual_Nm=marked.get("max_pelvis_residual_Nm"),
                               max_reserve_Nm=marked.get("max_reserve_Nm"), reused=True)

    model = build_model(subject)
    id_result = _inverse_dynamics(trial, model, task.overrule)
    inputs = input_files(trial)
    relative_inputs = {f"{role}_file": relative(path, trial.base_dir) for role, path in inputs}
    residual = np.abs(id_result.pelvis_residuals)
    metrics: dict[str, Any] = {"frames": int(id_result.time.size),
                               "max_pelvis_residual_N": float(residual[:, :3].max(initial=0.0)),
                               "max_pelvis_residual_Nm": float(residual[:, 3:].max(initial=0.0)),
                               "max_reserve_Nm": None}
    so_result = None
    if "so" in task.steps:
        so_result, time_constants = _static_optimization(task, subject, id_result)
        metrics["max_reserve_Nm"] = max(so_result.summary(include_timing=False)["max_reserve_Nm"].values(), default=0.0)

    digest, document = fingerprinted or fingerprint(task, subject)
    stage = new_stage(out_dir, trial.name)
    try:
        overruled = " ".join(OVERRULE_OPTIONS[name] for name in task.overrule) or None
        header = {**provenance_header(model, inputs, profile=trial.profile, overruled=overruled), **relative_inputs}
        write_inverse_dynamics(id_result, stage / f"{ID_STEM}.{task.fmt}", header)
        if so_result is not None:
            # deferred for start-up: lbmsk.optimisation.static 467 ms, lbmsk.outputs.static_optimisation 392 ms
            from lbmsk.optimisation.static import UNMEASURED_REASON, locked_note
            from lbmsk.outputs.static_optimisation import write_static_optimization

            so_header = {**provenance_header(model, inputs, profile=trial.profile, lowpass_hz=trial.lowpass or "none",
                                             overruled=overruled, activation_time_constants=time_constants),
                         **relative_inputs}
            if so_result.locked:  # the line `lbmsk so` writes for its default lock
                so_header["locked"] = locked_note(so_result.locked, UNMEASURED_REASON)
            write_static_optimization(so_result, stage, task.fmt, so_header, include_timing=False)
        marker = marker_document(trial.name, digest, document, {name: sha256(stage / name) for name in expected}, metrics)
        atomic_write_text(stage / MARKER_NAME, json.dumps(marker, indent=2, sort_keys=True) + "\n")
        fsync_dir(stage)
        commit(stage, final)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return TrialResult(trial.name, "ok", frames=metrics["frames"], max_pelvis_residual_N=metrics["max_pelvis_residual_N"],
                       max_pelvis_residual_Nm=metrics["max_pelvis_residual_Nm"], max_reserve_Nm=metrics["max_reserve_Nm"])


OVERRULE_OPTIONS = {"small_angles": "--allow-small-angles", "cop_off_foot": "--allow-cop-off-foot",
                    "grf_vs_weight": "--allow-grf-vs-weight"}


def _inverse_dynamics(trial: Trial, model, overrule: tuple[str, ...] = ()):
    """As ``lbmsk id`` runs it (the same library calls), without progress output."""
    # deferred for start-up: lbmsk.dynamics.inverse 268 ms, lbmsk.io.external_loads 201 ms, lbmsk.io.motion 158 ms
    # deferred for start-up: lbmsk.io.storage_reader 130 ms
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.io.external_loads import external_loads_from_files
    from lbmsk.io.motion import motion_from_storage
    from lbmsk.io.storage_reader import read_storage

    in_degrees = None if trial.units is None else trial.units == "deg"
    if trial.markers is not None:  # a marker file: inverse kinematics first (as lbmsk id --markers)
        # deferred for start-up: lbmsk.kinematics.ik 271 ms
        from lbmsk.kinematics.ik import motion_from_marker_file

        motion = motion_from_marker_file(model, trial.motion, trial.markers, lab_axes=trial.lab_axes)
    else:
        motion = motion_from_storage(read_storage(trial.motion), model, profile=trial.profile, missing=trial.missing,
                                     in_degrees=in_degrees, source_hip_offset=trial.source_hip_offset,
                                     source_model=trial.source_model, allow_small_angles="small_angles" in overrule)
    loads = external_loads_from_files(trial.loads, trial.grf, trial.grf_map)
    return inverse_dynamics(model, motion, loads, trial.lowpass, filter_loads=trial.filter_loads,
                            time_range=trial.time_range, accept_loads=[n for n in overrule if n != "small_angles"])


def solver_of(task: TrialTask) -> str:
    """The trial's own solver (its manifest column) or the batch's."""
    return task.trial.solver or task.solver


def check_so_options(solver: str, cocontraction: float, reserve_weight: float | None, where: str = "") -> None:
    """The option combinations ``lbmsk so`` refuses, refused alike for a batch (ArgumentError)."""
    prefix = f"{where}: " if where else ""
    if cocontraction and solver not in ("qp", "qp-batched"):
        raise ArgumentError(f"{prefix}cocontraction", f"needs solver qp or qp-batched (got {solver})")
    if reserve_weight is not None and solver != "dynamic":
        raise ArgumentError(f"{prefix}reserve_weight", "applies with solver dynamic only (otherwise reserves are the exact shortfall)")


def _static_optimization(task: TrialTask, subject, id_result):
    """The so step with the trial's options, as ``lbmsk so`` runs it (the same library calls)."""
    # deferred for start-up: lbmsk.muscle.overrides 110 ms, lbmsk.muscle.parameters 128 ms, lbmsk.optimisation.static 467 ms
    # deferred for start-up: lbmsk.resources 9 ms, lbmsk.muscle.activation 5 ms
    from lbmsk.muscle.activation import time_constants_note
    from lbmsk.muscle.overrides import load_overrides
    from lbmsk.muscle.parameters import mtg_parameters
    from lbmsk.optimisation.static import static_optimization
    from lbmsk.resources import read_toml_table

    trial, solver = task.trial, solver_of(task)
    check_so_options(solver, trial.cocontraction, trial.reserve_weight)
    params = mtg_parameters(subject, load_overrides(trial.mtg_params) if trial.mtg_params else None)
    weights = 1.0 if trial.weights is None else read_toml_table(trial.weights, "weights file", "weights")
    result = static_optimization(params, id_result.time, id_result.q, id_result.qd, id_result.generalized_forces,
                                 solver=solver, weights=weights, cocontraction=trial.cocontraction,
                                 reserve_weight=trial.reserve_weight, excitation_lowpass_hz=trial.excitation_lowpass,
                                 locked=id_result.unmeasured)  # as `lbmsk so` locks them by default
    return result, time_constants_note(params, mtg_params=trial.mtg_params)  # the header line `lbmsk so` writes
