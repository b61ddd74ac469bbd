"""Batch processing: inverse dynamics (and static optimisation) of many trials, one command.

A batch is a list of :class:`~lbmsk.batch.manifest.Trial` s (from a manifest,
:func:`~lbmsk.batch.manifest.read_manifest`, or a glob of motion files,
:func:`~lbmsk.batch.manifest.trials_from_glob`) run by :func:`run_batch` on local worker processes
(:mod:`lbmsk.batch.local`) or on a Dask distributed cluster (:mod:`lbmsk.batch.dask_engine`). Every
trial goes through :func:`lbmsk.batch.trial.run_trial`, which both engines call:

- Outputs go to ``OUTDIR/<trial>/``: ``id.sto`` (as ``lbmsk id`` writes it) and, with the ``so``
  step, the tables and ``summary.json`` of ``lbmsk so`` (without timings). They are written into a
  staging folder ``OUTDIR/.staging/<trial>-<token>/`` together with a completion marker
  ``.complete.json`` (written last; :mod:`lbmsk.batch.markers`), and the folder is then renamed
  into place. A trial folder is therefore either absent or complete, whatever kills the batch.
- A trial is *complete* (and skipped by ``resume=True``) only when its marker exists, its
  fingerprint equals the one the current inputs and options give, and every output it lists is
  there with the SHA-256 it records. The check runs where the trial runs (the worker).
- Nothing of the user's is replaced (:mod:`lbmsk.batch.outputs`): no output is an input, earlier
  results are replaced only with ``resume`` or ``overwrite`` and only lbmsk's own files in them;
  anything else in the way stops the batch before any work, with
  :class:`~lbmsk.errors.OutputPathError`.
- A bad trial fails alone with the one-line message the single commands print; a trial that
  kills its worker process is retried alone once and then reported as failed.
  ``OUTDIR/summary.csv`` lists every trial in manifest order (:mod:`lbmsk.batch.summary`), and
  the globbed files that were not run (status ``skipped``: force files, whose columns are ground
  reactions), with the reason in the ``error`` column.
- Determinism: outputs hold no timings and no absolute paths (input files are recorded relative to
  the manifest's folder), so the same inputs give byte-identical files whatever the workers.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from lbmsk.batch.manifest import SUMMARY_NAME, Trial, check_names, input_files
from lbmsk.batch.markers import MARKER_NAME, read_marker
from lbmsk.batch.outputs import SIDECAR_NAME, STAGING_NAME, check_staging, clean_staging, plan_outputs
from lbmsk.batch.summary import BatchSummary, write_summary
from lbmsk.batch.trial import FORMATS, SOLVERS, STEPS, TrialResult, TrialTask, output_names, run_trial, shorten
from lbmsk.errors import ArgumentError, OutputPathError

LOCK_NAME = ".lock"

ProgressCallback = Callable[[int, int, int, int], None]  # (done, total, failed, reused)


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM in the CLI) stopped :func:`run_batch`; ``summary`` holds what finished.
    Workers were stopped and no partial file is left."""

    def __init__(self, summary: BatchSummary):
        super().__init__("batch interrupted")
        self.summary = summary


@contextlib.contextmanager
def _lock(out_dir: Path) -> Iterator[None]:
    """One batch at a time per OUTDIR (an flock, released when the process ends, however it ends)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    with open(out_dir / LOCK_NAME, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise OutputPathError(f"{out_dir}: another lbmsk batch is writing to this folder") from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def batch_inputs(trials: Sequence[Trial]) -> list[tuple[str, Path]]:
    """(role, path) of every file the trials read: motion, loads and the data file it names, force
    file, subject file and source model."""
    # deferred for start-up: lbmsk.io.output_paths 3 ms
    from lbmsk.io.output_paths import loads_inputs

    inputs: list[tuple[str, Path]] = []
    for trial in trials:
        for role, path in input_files(trial):
            inputs += loads_inputs(path) if role == "loads" else [(role, path)]
        inputs += [(role, path) for role, path in (("subject", trial.subject_file), ("source model", trial.source_model),
                                                   ("weights", trial.weights), ("mtg-params", trial.mtg_params))
                   if path is not None]
    return inputs


def _check_outputs(tasks: Sequence[TrialTask], out: Path, inputs: Sequence[tuple[str, Path]]) -> None:
    """No file the batch writes or replaces is one of its inputs (before anything is touched)."""
    # deferred for start-up: lbmsk.io.output_paths 3 ms
    from lbmsk.io.output_paths import check_outputs_not_inputs

    outputs = [out / SUMMARY_NAME, out / SIDECAR_NAME, out / LOCK_NAME, out / STAGING_NAME]
    for task in tasks:
        final = out / task.trial.name
        outputs += [final, final / MARKER_NAME] + [final / name for name in output_names(task)]
        marker = read_marker(final) if final.is_dir() else None
        if marker is not None:  # earlier outputs that a re-run replaces
            outputs += [final / name for name in marker["outputs"]]
    check_outputs_not_inputs(outputs, inputs)


def run_batch(trials: Sequence[Trial], out_dir: str | os.PathLike[str], *, steps: Sequence[str] = ("id",),
              solver: str = "exact", fmt: str = "sto", workers: int | None = None, resume: bool = False,
              overwrite: bool = False, scheduler: str | None = None, progress: ProgressCallback | None = None,
              inputs: Sequence[tuple[str, str | os.PathLike[str]]] = (), overrule: Sequence[str] = (),
              trial_function: Callable[[TrialTask], TrialResult] = run_trial) -> BatchSummary:
    """Run ``trials`` and write ``OUTDIR/<trial>/`` and ``OUTDIR/summary.csv``; returns the summary.

    ``steps``: ("id",) or ("id", "so"). ``workers``: local worker processes (default: the cores; 0
    runs in this process, for debugging). ``scheduler``: a Dask scheduler address
    (``tcp://HOST:PORT``) to run on a cluster instead (files are read and written where the workers
    see them: the same paths on every machine). ``resume``: skip trials whose outputs are complete
    (and recompute the others). ``overwrite``: recompute every trial, replacing earlier results.
    Without either, earlier results in OUTDIR are an :class:`~lbmsk.errors.OutputPathError`; with
    either, only lbmsk's own files are replaced (see :mod:`lbmsk.batch.outputs`). ``inputs``:
    further (role, path) input files (the manifest) that no output may be. ``overrule``: the checks
    of the inputs' physics to overrule in every trial (:class:`~lbmsk.batch.trial.TrialTask`).
    ``progress(done, total, failed, reused)`` is called after each trial. ``trial_function``:
    a picklable top-level replacement for :func:`~lbmsk.batch.trial.run_trial` (tests, instrumentation).
    Ctrl-C stops the workers, removes partial files, writes the summary and raises
    :class:`BatchInterrupted`. Local workers import the caller's ``__main__``: call this from under
    ``if __name__ == "__main__":`` in a script.
    """
    # deferred for start-up: lbmsk.batch.local 7 ms
    from lbmsk.batch.local import default_workers, run_local

    steps = tuple(steps)
    if steps not in (("id",), ("id", "so")):
        raise ArgumentError("steps", f"must be 'id' or 'id,so' (steps: {', '.join(STEPS)}), got '{','.join(steps)}'")
    if fmt not in FORMATS:
        raise ArgumentError("fmt", f"output format must be one of {', '.join(FORMATS)}, got '{fmt}'")
    if solver not in SOLVERS:
        raise ArgumentError("solver", f"unknown solver '{solver}' (expected one of {', '.join(SOLVERS)})")
    if workers is not None and workers < 0:
        raise ArgumentError("--workers", f"must be >= 0, got {workers}")
    check_names(trials)
    out = Path(os.path.abspath(out_dir))
    if out.exists() and not out.is_dir():
        raise OutputPathError(f"{out}: exists and is not a folder")
    if scheduler is not None:
        # deferred for start-up: lbmsk.batch.dask_engine 8 ms
        from lbmsk.batch.dask_engine import check_scheduler, import_dask

        import_dask()  # a missing dask, or no scheduler at the address, is a bad-input error before anything is touched
        check_scheduler(scheduler)
    tasks = [TrialTask(t, str(out), steps, solver, fmt, resume, tuple(overrule)) for t in trials if not t.skipped]
    _check_outputs(tasks, out, [*[(role, Path(path)) for role, path in inputs], *batch_inputs(trials)])
    if out.is_dir():  # checked before the lock file is made: a refused batch leaves OUTDIR as it was
        check_staging(out)
        plan_outputs(out, [(t.trial.name, output_names(t)) for t in tasks], resume=resume, overwrite=overwrite)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    results: dict[str, TrialResult] = {}
    counts = {"failed": 0, "reused": 0}

    def record(result: TrialResult) -> None:
        results[result.trial] = result
        counts["failed"] += result.status == "failed"
        counts["reused"] += result.reused
        if progress is not None:
            progress(len(results), len(tasks), counts["failed"], counts["reused"])

    interrupted = False
    with _lock(out):
        check_staging(out)
        clean_staging(out)  # what a killed run left (a commit cut short is undone)
        plan = plan_outputs(out, [(t.trial.name, output_names(t)) for t in tasks], resume=resume, overwrite=overwrite)
        try:
            runnable = []
            for task in tasks:
                if task.trial.error:  # bad manifest row: fails without a worker
                    record(TrialResult(task.trial.name, "failed", shorten(task.trial.error, task.trial.base_dir)))
                else:
                    runnable.append(task)
            if scheduler is not None:
                # deferred for start-up: lbmsk.batch.dask_engine 8 ms
                from lbmsk.batch.dask_engine import run_dask

                run_dask(runnable, scheduler, trial_function, record)
            elif workers == 0 or not runnable:
                for task in runnable:
                    record(trial_function(task))
            else:
                run_local(runnable, min(workers or default_workers(), len(runnable)), trial_function, record)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            clean_staging(out)
        ordered = [TrialResult(t.name, "skipped", t.skipped) if t.skipped else results.get(t.name) or TrialResult(t.name, "not_run")
                   for t in trials]
        summary = BatchSummary(ordered, out / SUMMARY_NAME, time.perf_counter() - start, interrupted, plan.kept)
        write_summary(summary)
    if interrupted:
        raise BatchInterrupted(summary)
    return summary
