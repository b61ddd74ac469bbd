"""Batch processing: inverse dynamics (and static optimisation) of many trials, one command.

A batch is a list of :class:`Trial` s (from a manifest, :func:`read_manifest`, or a glob of motion
files, :func:`trials_from_glob`) run by :func:`run_batch` on local worker processes or on a Dask
distributed cluster. Every trial goes through :func:`run_trial`, a plain top-level function that
both engines call:

- Outputs go to ``OUTDIR/<trial>/``: ``id.sto`` (as ``lbmsk id`` writes it) and, with the ``so``
  step, the tables and ``summary.json`` of ``lbmsk so`` (without timings). They are written into a
  staging folder ``OUTDIR/.staging/<trial>-<token>/`` together with a completion marker
  ``.complete.json`` (written last: the fingerprint of the inputs and options, and the SHA-256 of
  every output), and the folder is then renamed into place. A trial folder is therefore either
  absent or complete, whatever kills the batch; nothing half-written is ever in ``OUTDIR/<trial>``.
- A trial is *complete* (and skipped by ``resume=True``) only when its marker exists, its
  fingerprint equals the one the current inputs and options give, and every output it lists is
  there with the SHA-256 it records. The check runs where the trial runs (the worker), so a
  cluster needs no file access from the client beyond the manifest and ``OUTDIR``.
- A bad trial fails alone: :func:`run_trial` turns any exception into a failed
  :class:`TrialResult` with the one-line message the single commands print (without the
  ``lbmsk: error:`` prefix); a trial that kills its worker process is retried alone once and then
  reported as failed. ``OUTDIR/summary.csv`` lists every trial in manifest order.
- Determinism: outputs hold no timings and no absolute paths (input files are recorded relative to
  the manifest's folder), so the same inputs give byte-identical files whatever the workers.

Manifest (CSV, ``;`` or tab also accepted; lines starting with ``#`` are comments), one row per
trial, header names case-insensitive, empty cells meaning "not given":

=======================  ================================================================
``trial``                output folder name (default: the motion file's stem): letters,
                         digits, ``.``, ``_``, ``-``
``motion``               the motion file (required)
``loads`` or ``grf``     an ExternalLoads XML, or a force file (``grf_map`` as ``--grf-map``)
``subject``              a subject TOML file
``sex`` ``age``          subject fields (override the file's); also ``dominant``,
``height`` ``mass``      ``workouts`` (or ``workouts_per_week``), ``skin_temp`` (or
                         ``skin_temperature``)
``lowpass``              Hz (default 6; 0: off); ``filter_loads``: yes (default) or no
``t0`` ``t1``            s, the time range kept
``profile``              ``none`` (default) or ``opensim``, as ``lbmsk id --profile``
``units`` ``missing``    ``deg``/``rad`` and ``error``/``zero``, as ``lbmsk id``
``source_model``         the motion's OpenSim model (.osim), as ``--source-model``, or
``source_hip_offset``    ``X Y Z`` in m (three numbers), as ``--source-hip-offset``
=======================  ================================================================

Relative paths resolve against the manifest's folder. A TOML manifest has the same keys in
``[[trial]]`` tables (``subject`` may also be a table of fields) and an optional ``[defaults]``
table applied to every trial. Command-line defaults fill only what the manifest leaves empty.
Structural problems (unreadable manifest, unknown column, no motion, duplicate trial names) raise
:class:`ManifestError` before anything runs; a bad value in one row makes that trial fail alone.
A failed trial leaves ``OUTDIR/<trial>`` as it was (absent in a new OUTDIR).

On a cluster (``scheduler="tcp://HOST:PORT"``, ``pip install 'lbmsk[cluster]'`` everywhere; the
manifest's files and OUTDIR on a file system that the client and every worker see at the same
paths)::

    dask scheduler --port 8786                                    # on one machine
    dask worker tcp://HOST:8786 --nworkers N --nthreads 1         # on each compute machine
    lbmsk batch manifest.csv -o /shared/out --steps id,so --scheduler tcp://HOST:8786

One thread per worker process: the work holds the GIL, and the warnings of a trial are caught
per process. Interrupting the client cancels the queued trials; the ones already running on a
worker finish, and their folders appear complete or not at all.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import glob as _glob
import hashlib
import io
import json
import math
import os
import re
import shutil
import signal
import socket
import sys
import time
import uuid
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from lbmsk.errors import LbmskError, ManifestError

STEPS = ("id", "so")
FORMATS = ("sto", "csv")
SOLVERS = ("exact", "qp", "qp-batched")
ID_STEM = "id"
MARKER_NAME = ".complete.json"
MARKER_VERSION = 1
STAGING_NAME = ".staging"
LOCK_NAME = ".lock"
SUMMARY_NAME = "summary.csv"
SUMMARY_COLUMNS = ("trial", "status", "error", "frames", "seconds", "max_pelvis_residual_N",
                   "max_pelvis_residual_Nm", "max_reserve_Nm", "reused", "warnings")
WORKER_DIED = "the worker process died while running this trial (killed, or crashed e.g. out of memory)"
DASK_MISSING = "--scheduler needs dask.distributed: install lbmsk[cluster] (pip install 'lbmsk[cluster]')"

_TRIAL_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,199}$")
_RESERVED_NAMES = {SUMMARY_NAME.lower()}
_PATH_KEYS = ("motion", "loads", "grf", "subject", "source_model")
_SUBJECT_KEYS = {"sex": "sex", "age": "age", "height": "height", "mass": "mass", "dominant": "dominant",
                 "workouts": "workouts_per_week", "workouts_per_week": "workouts_per_week",
                 "skin_temp": "skin_temperature", "skin_temperature": "skin_temperature"}
_OPTION_KEYS = ("grf_map", "lowpass", "t0", "t1", "profile", "units", "missing", "filter_loads", "source_hip_offset")
MANIFEST_KEYS = ("trial", *_PATH_KEYS, *_SUBJECT_KEYS, *_OPTION_KEYS)
_CHOICES = {"profile": ("none", "opensim"), "units": ("deg", "rad"), "missing": ("error", "zero")}
_TRUE, _FALSE = ("yes", "true", "1", "y", "on"), ("no", "false", "0", "n", "off")
_SINGLE_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM in the CLI) stopped :func:`run_batch`; ``summary`` holds what finished.
    Workers were stopped and no partial file is left."""

    def __init__(self, summary: BatchSummary):
        super().__init__("batch interrupted")
        self.summary = summary


# ------------------------------------------------------------------------------------------ trials


@dataclasses.dataclass(frozen=True)
class Trial:
    """One trial of a batch; paths absolute. ``where`` names its manifest row for messages;
    ``error`` is set when the row itself is bad (the trial then fails without running)."""

    name: str
    motion: Path
    base_dir: Path  # the manifest's folder: headers record input paths relative to it
    where: str = ""
    loads: Path | None = None
    grf: Path | None = None
    grf_map: str | None = None
    subject_file: Path | None = None
    subject_fields: tuple[tuple[str, Any], ...] = ()  # Subject field name -> value as given
    subject_source: str = "command line"
    lowpass: float = 6.0
    time_range: tuple[float | None, float | None] | None = None
    profile: str = "none"
    units: str | None = None
    missing: str = "error"
    filter_loads: bool = True
    source_model: Path | None = None
    source_hip_offset: tuple[float, float, float] | None = None
    error: str | None = None


@dataclasses.dataclass(frozen=True)
class TrialTask:
    """What a worker needs to run one trial (picklable)."""

    trial: Trial
    out_dir: str  # OUTDIR, absolute
    steps: tuple[str, ...] = ("id",)
    solver: str = "exact"
    fmt: str = "sto"
    resume: bool = False


@dataclasses.dataclass
class TrialResult:
    """``status``: "ok", "failed" or "not_run" (interrupted before it ran). Residuals: max |.| of the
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


@dataclasses.dataclass
class BatchSummary:
    results: list[TrialResult]
    path: Path  # OUTDIR/summary.csv
    seconds: float
    interrupted: bool = False

    def count(self, status: str) -> int:
        return sum(1 for r in self.results if r.status == status)

    @property
    def n_ok(self) -> int:
        return self.count("ok")

    @property
    def n_failed(self) -> int:
        return self.count("failed")

    @property
    def n_reused(self) -> int:
        return sum(1 for r in self.results if r.reused)

    @property
    def failed(self) -> list[TrialResult]:
        return [r for r in self.results if r.status == "failed"]

    @property
    def all_ok(self) -> bool:
        return all(r.ok for r in self.results)


# -------------------------------------------------------------------------------------- manifests


def _absolute(value: str | os.PathLike[str], base: Path) -> Path:
    """``value`` against ``base``, normalised but not resolved (symlinked mounts keep their names)."""
    return Path(os.path.normpath(os.path.join(base, os.path.expanduser(os.fspath(value)))))


def _convert(key: str, value: Any, base: Path, where: str) -> Any:
    """A manifest value as the Trial field wants it; LbmskError naming ``where`` on a bad value."""
    if key in _PATH_KEYS:
        if not isinstance(value, (str, os.PathLike)):
            raise LbmskError(f"{where}: expected a file name, got {value!r}")
        return _absolute(value, base)
    if key in ("lowpass", "t0", "t1"):
        if isinstance(value, bool):
            raise LbmskError(f"{where}: expected a number, got {value!r}")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise LbmskError(f"{where}: expected a number, got {value!r}") from None
        if not math.isfinite(number):
            raise LbmskError(f"{where}: expected a finite number, got {value!r}")
        if key == "lowpass" and number < 0:
            raise LbmskError(f"{where}: the cutoff must be >= 0 Hz (0: off), got {value!r}")
        return number
    if key == "filter_loads":
        if isinstance(value, bool):
            return value
        word = str(value).strip().lower()
        if word in _TRUE or word in _FALSE:
            return word in _TRUE
        raise LbmskError(f"{where}: expected yes or no, got {value!r}")
    if key in _CHOICES:
        word = str(value).strip().lower()
        if word not in _CHOICES[key]:
            raise LbmskError(f"{where}: expected {' or '.join(_CHOICES[key])}, got {value!r}")
        return word
    if key == "grf_map":
        return str(value).strip()
    if key == "source_hip_offset":
        parts = value.replace(",", " ").split() if isinstance(value, str) else value
        try:
            numbers = tuple(float(x) for x in parts)
        except (TypeError, ValueError):
            numbers = ()
        if len(numbers) != 3 or not all(math.isfinite(x) for x in numbers):
            raise LbmskError(f"{where}: expected three numbers X Y Z (m), got {value!r}")
        return numbers
    return value  # subject fields: Subject checks them (in the worker, with the subject file)


def _make_trial(values: Mapping[str, tuple[Any, str]], defaults: Mapping[str, tuple[Any, Path, str]],
                base: Path, where: str, default_name: str | None = None) -> Trial:
    """A Trial from the row's ``values`` (key -> (raw value, location for messages)); ``defaults``
    (key -> (value, folder its paths are relative to, origin)) fill what the row leaves out. Bad
    values give a Trial with ``error`` set; no motion or a bad name raise ManifestError."""
    merged: dict[str, tuple[Any, Path, str, str]] = {  # key -> (value, folder, origin, location)
        key: (value, folder, origin, f"{origin}, {key}") for key, (value, folder, origin) in defaults.items()}
    for key, (value, location) in values.items():
        merged[key] = (value, base, where, location)
    if "motion" not in merged:
        raise ManifestError(f"{where}: no motion file")
    value, folder, _, location = merged["motion"]
    if not isinstance(value, (str, os.PathLike)):
        raise ManifestError(f"{location}: expected a file name, got {value!r}")
    motion = _absolute(value, folder)
    name = str(values["trial"][0]).strip() if "trial" in values else (default_name or motion.stem)
    if not _TRIAL_NAME.match(name) or name.lower() in _RESERVED_NAMES:
        location = values["trial"][1] if "trial" in values else f"{where} (named after its motion file)"
        raise ManifestError(f"{location}: trial name '{name}' must be 1-200 letters, digits, '.', '_' or '-', "
                            f"starting with a letter or digit (and not '{SUMMARY_NAME}')")
    fields: dict[str, Any] = {"name": name, "motion": motion, "base_dir": base, "where": where}
    subject_fields: dict[str, Any] = {}
    subject_origins: list[str] = []
    bounds: dict[str, float] = {}
    errors: list[str] = []
    for key, (value, folder, origin, location) in merged.items():
        if key in ("trial", "motion"):
            continue
        try:
            converted = _convert(key, value, folder, location)
        except LbmskError as exc:
            errors.append(str(exc))
            continue
        if key in _SUBJECT_KEYS:
            subject_fields[_SUBJECT_KEYS[key]] = converted
            subject_origins.append(origin)
        elif key == "subject":
            fields["subject_file"] = converted
        elif key in ("t0", "t1"):
            bounds[key] = converted
        else:
            fields[key] = converted
    if bounds:
        fields["time_range"] = (bounds.get("t0"), bounds.get("t1"))
    if fields.get("loads") is not None and fields.get("grf") is not None:
        errors.append(f"{where}: give loads (an ExternalLoads XML) or grf (a force file), not both")
    if fields.get("grf_map") and fields.get("grf") is None:
        if "grf_map" in values:
            errors.append(f"{where}: grf_map needs a grf force file")
        else:  # a default map applies to the trials that have force files
            del fields["grf_map"]
    if fields.get("source_model") is not None and fields.get("source_hip_offset") is not None:
        errors.append(f"{where}: give source_model or source_hip_offset, not both")
    fields["subject_fields"] = tuple(sorted(subject_fields.items()))
    if subject_origins:  # name the row if any field is the row's, else where the defaults came from
        fields["subject_source"] = where if where in subject_origins else subject_origins[0]
    if "subject_file" not in fields and not subject_fields:
        errors.append(f"{where}: no subject (give a 'subject' file or the sex, age, height and mass columns, "
                      "or --subject FILE.toml / --sex --age --height --mass on the command line)")
    if errors:
        fields["error"] = errors[0]
    return Trial(**fields)


def _defaults(mapping: Mapping[str, Any] | None, base: Path, origin: str) -> dict[str, tuple[Any, Path, str]]:
    out = {}
    for key, value in (mapping or {}).items():
        if value is None or (isinstance(value, str) and not value.strip()):
            continue
        name = key.strip().lower()
        if name not in MANIFEST_KEYS or name == "trial":
            raise ManifestError(f"{origin}: unknown key '{key}' (expected one of {', '.join(k for k in MANIFEST_KEYS if k != 'trial')})")
        out[name] = (value, base, origin)
    return out


def _check_names(trials: Sequence[Trial]) -> None:
    seen: dict[str, Trial] = {}
    for trial in trials:
        key = trial.name.lower()  # case-insensitive file systems (macOS, Windows) would merge them
        if key in seen:
            raise ManifestError(f"{trial.where}: trial name '{trial.name}' is also the name of {seen[key].where} "
                                "(give a unique 'trial' column)")
        seen[key] = trial


def read_manifest(path: str | os.PathLike[str], defaults: Mapping[str, Any] | None = None,
                  defaults_base: str | os.PathLike[str] | None = None) -> list[Trial]:
    """The trials of a CSV or TOML manifest (see the module doc). ``defaults``: manifest keys ->
    values for what the manifest leaves empty (e.g. from the command line), their relative paths
    against ``defaults_base`` (default: the current folder). Raises :class:`ManifestError`."""
    path = Path(path)
    base = Path(os.path.abspath(path)).parent
    cli_defaults = _defaults(defaults, Path(os.path.abspath(defaults_base or os.curdir)), "command line")
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ManifestError(f"{path}: manifest not found") from None
    except IsADirectoryError:
        raise ManifestError(f"{path}: is a folder, not a manifest (quote a glob of motion files: 'DIR/*.mot')") from None
    except OSError as exc:
        raise ManifestError(f"{path}: cannot read manifest: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ManifestError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    if path.suffix.lower() == ".toml":
        trials = _read_toml_manifest(path, text, base, cli_defaults)
    else:
        trials = _read_csv_manifest(path, text, base, cli_defaults)
    if not trials:
        raise ManifestError(f"{path}: no trials")
    _check_names(trials)
    return trials


def _read_csv_manifest(path: Path, text: str, base: Path, defaults) -> list[Trial]:
    numbered = [(number, line) for number, line in enumerate(text.splitlines(keepends=True), 1)
                if line.strip() and not line.lstrip().startswith("#")]
    if not numbered:
        raise ManifestError(f"{path}: no header row")
    header_line = numbered[0][1]
    delimiter = "," if "," in header_line else ";" if ";" in header_line else "\t" if "\t" in header_line else ","
    pulled: list[int] = []

    def lines() -> Iterator[str]:
        for number, line in numbered:
            pulled.append(number)
            yield line

    reader = csv.reader(lines(), delimiter=delimiter)
    try:
        header = next(reader)
    except csv.Error as exc:
        raise ManifestError(f"{path}, line {pulled[-1]}: {exc}") from None
    columns = [cell.strip().lower() for cell in header]
    header_number = numbered[0][0]
    if columns and columns[0] in ("time", "t"):
        raise ManifestError(f"{path}: looks like a motion file, not a manifest (quote a glob of motion files, "
                            f"e.g. 'DIR/*.csv', or list the trials in a manifest)")
    for position, column in enumerate(columns):
        if not column:
            raise ManifestError(f"{path}, line {header_number}: empty column name in position {position + 1}")
        if column not in MANIFEST_KEYS:
            raise ManifestError(f"{path}, line {header_number}, column '{header[position].strip()}': unknown column "
                                f"(expected {', '.join(MANIFEST_KEYS)})")
        if columns.index(column) != position:
            raise ManifestError(f"{path}, line {header_number}, column '{column}': duplicate column")
    if "motion" not in columns and "motion" not in defaults:
        raise ManifestError(f"{path}, line {header_number}: no 'motion' column")
    trials = []
    while True:
        start = len(pulled)
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            raise ManifestError(f"{path}, line {pulled[-1]}: {exc}") from None
        number = pulled[start] if start < len(pulled) else pulled[-1]
        where = f"{path}, line {number}"
        if len(row) > len(columns) and any(cell.strip() for cell in row[len(columns):]):
            raise ManifestError(f"{where}: {len(row)} cells but {len(columns)} columns")
        values = {column: (cell.strip(), f"{where}, column '{column}'")
                  for column, cell in zip(columns, row) if cell.strip()}
        if "motion" not in values and "motion" not in defaults:
            raise ManifestError(f"{where}, column 'motion': empty (every trial needs a motion file)")
        trials.append(_make_trial(values, defaults, base, where))
    return trials


def _read_toml_manifest(path: Path, text: str, base: Path, cli_defaults) -> list[Trial]:
    from lbmsk.resources import tomllib

    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ManifestError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(document) - {"defaults", "trial"})
    if unknown:
        raise ManifestError(f"{path}: unknown table '{unknown[0]}' (expected [defaults] and [[trial]])")
    table = document.get("defaults", {})
    if not isinstance(table, Mapping):
        raise ManifestError(f"{path}: 'defaults' must be a table")
    file_defaults = _defaults(_flatten_subject(table, f"{path}, [defaults]"), base, f"{path}, [defaults]")
    defaults = {**file_defaults, **cli_defaults}  # the command line overrides the file's defaults
    rows = document.get("trial", [])
    if not isinstance(rows, list) or not all(isinstance(row, Mapping) for row in rows):
        raise ManifestError(f"{path}: 'trial' must be an array of tables ([[trial]])")
    trials = []
    for number, row in enumerate(rows, 1):
        where = f"{path}, trial {number}"
        values = {}
        for key, value in _flatten_subject(row, where).items():
            name = "trial" if key.strip().lower() == "name" else key.strip().lower()
            if name not in MANIFEST_KEYS:
                raise ManifestError(f"{where}, key '{key}': unknown key (expected {', '.join(MANIFEST_KEYS)})")
            values[name] = (value, f"{where}, key '{key}'")
        if "motion" not in values and "motion" not in defaults:
            raise ManifestError(f"{where}: no 'motion' key (every trial needs a motion file)")
        trials.append(_make_trial(values, defaults, base, where))
    return trials


def _flatten_subject(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``subject = {sex = ..., age = ...}`` -> the fields as keys; ``subject = "FILE"`` stays."""
    out = dict(table)
    subject = out.get("subject")
    if isinstance(subject, Mapping):
        del out["subject"]
        for key, value in subject.items():
            if key not in _SUBJECT_KEYS:
                raise ManifestError(f"{where}, key 'subject.{key}': unknown subject field (expected {', '.join(_SUBJECT_KEYS)})")
            out[key] = value
    return out


def trials_from_glob(patterns: Sequence[str], defaults: Mapping[str, Any] | None = None, *,
                     loads_pattern: str | None = None, grf_pattern: str | None = None) -> list[Trial]:
    """One trial per motion file matching ``patterns`` (globs or file names, ``**`` recursive),
    sorted; the subject and options come from ``defaults`` (manifest keys -> values, relative paths
    against the current folder). ``loads_pattern`` / ``grf_pattern``: the loads file of each motion,
    ``{stem}`` replaced by the motion file's stem, relative to the motion's folder (e.g.
    ``'{stem}_loads.xml'``). Trials are named after the motion files' paths relative to the
    folder they share (folders joined with ``_``)."""
    files: list[Path] = []
    for pattern in patterns:
        matches = sorted(_glob.glob(os.path.expanduser(pattern), recursive=True)) if _glob.has_magic(pattern) else [pattern]
        matches = [m for m in matches if not os.path.isdir(m)]
        if not matches:
            raise ManifestError(f"{pattern}: no motion files match")
        files += [Path(os.path.abspath(m)) for m in matches]
    files = list(dict.fromkeys(files))  # a file named by two patterns runs once
    base = Path(os.path.commonpath([str(f.parent) for f in files]))
    cli_defaults = _defaults(defaults, Path(os.path.abspath(os.curdir)), "command line")
    trials = []
    for motion in files:
        relative = motion.relative_to(base)
        name = "_".join((*relative.parent.parts, relative.stem))
        values: dict[str, tuple[Any, str]] = {"motion": (str(motion), str(motion))}
        for key, pattern in (("loads", loads_pattern), ("grf", grf_pattern)):
            if pattern:
                try:
                    values[key] = (str(motion.parent / pattern.format(stem=motion.stem)), f"--{key}-pattern")
                except (KeyError, IndexError, ValueError) as exc:
                    raise ManifestError(f"--{key}-pattern '{pattern}': only {{stem}} can be replaced ({exc})") from None
        trials.append(_make_trial(values, cli_defaults, motion.parent, str(motion), default_name=name))
    trials = [dataclasses.replace(t, base_dir=base, where=str(t.motion.relative_to(base))) for t in trials]
    _check_names(trials)
    return trials


# ------------------------------------------------------------------------------------- one trial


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


def _relative(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path, base)).as_posix()


def _shorten(message: str, base: Path) -> str:
    """Paths in a message as the manifest names them (relative to its folder)."""
    return message.replace(f"{base}{os.sep}", "")


def _subject(trial: Trial):
    from lbmsk.model.subject import Subject

    fields = dict(trial.subject_fields)
    if trial.subject_file is not None:
        subject = Subject.from_toml(trial.subject_file)
        if fields:
            subject = Subject.from_mapping({**subject.to_dict(), **fields}, source=trial.subject_source)
        return subject
    return Subject.from_mapping(fields, source=trial.subject_source)


def _loads_datafile(xml: Path) -> Path | None:
    """The data file an ExternalLoads XML names (as read_external_loads resolves it), for the fingerprint."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(xml).getroot()
    except (OSError, ET.ParseError):
        return None
    loads = root if root.tag == "ExternalLoads" else root.find("ExternalLoads")
    text = (loads.findtext("datafile") or "").strip() if loads is not None else ""
    if not text or text == "Unassigned":
        return None
    if os.sep == "/":
        text = text.replace("\\", "/")
    return Path(text) if Path(text).is_absolute() else xml.parent / text


def _input_files(trial: Trial) -> list[tuple[str, Path]]:
    """(role, path) of the files the trial reads, in header order (as ``lbmsk id``)."""
    inputs = [("motion", trial.motion)]
    if trial.loads is not None:
        inputs.append(("loads", trial.loads))
    elif trial.grf is not None:
        inputs.append(("grf", trial.grf))
    return inputs


def _fingerprint(task: TrialTask, subject) -> tuple[str, dict]:
    """SHA-256 over everything the outputs depend on: lbmsk version, steps and options, the subject
    and the inputs' bytes (incl. the loads' data file and the source model); and the document hashed."""
    from lbmsk._version import __version__
    from lbmsk.io.storage import file_sha256

    trial = task.trial
    files = list(_input_files(trial))
    if trial.loads is not None:
        datafile = _loads_datafile(trial.loads)
        if datafile is not None and datafile.is_file():
            files.append(("loads_data", datafile))
    if trial.source_model is not None:
        files.append(("source_model", trial.source_model))
    document = {
        "lbmsk_version": __version__,
        "trial": trial.name,
        "steps": list(task.steps),
        "solver": task.solver if "so" in task.steps else None,
        "format": task.fmt,
        "subject": subject.to_dict(),
        "options": {"lowpass": trial.lowpass, "time_range": list(trial.time_range) if trial.time_range else None,
                    "profile": trial.profile, "units": trial.units, "missing": trial.missing,
                    "filter_loads": trial.filter_loads, "grf_map": trial.grf_map,
                    "source_hip_offset": list(trial.source_hip_offset) if trial.source_hip_offset else None},
        "inputs": {role: {"file": _relative(path, trial.base_dir), "sha256": file_sha256(path)} for role, path in files},
    }
    digest = hashlib.sha256(json.dumps(document, sort_keys=True).encode()).hexdigest()
    return digest, document


def _output_names(task: TrialTask) -> list[str]:
    from lbmsk.optimisation.static import OUTPUT_STEMS

    names = [f"{ID_STEM}.{task.fmt}"]
    if "so" in task.steps:
        names += [f"{stem}.{task.fmt}" for stem in OUTPUT_STEMS] + ["summary.json"]
    return names


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for chunk in iter(lambda: stream.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def read_marker(trial_dir: str | os.PathLike[str]) -> dict | None:
    """The completion marker of a trial folder, or None if absent or unreadable."""
    try:
        marker = json.loads((Path(trial_dir) / MARKER_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return marker if isinstance(marker, dict) else None


def marker_matches(trial_dir: str | os.PathLike[str], fingerprint: str, expected_outputs: Sequence[str]) -> dict | None:
    """The marker if the trial folder is complete for ``fingerprint``: marker present, same
    fingerprint, and every expected output present with the SHA-256 the marker records."""
    marker = read_marker(trial_dir)
    if marker is None or marker.get("marker_version") != MARKER_VERSION or marker.get("fingerprint") != fingerprint:
        return None
    outputs = marker.get("outputs")
    if not isinstance(outputs, dict) or sorted(outputs) != sorted(expected_outputs):
        return None
    for name, digest in outputs.items():
        try:
            if _sha256(Path(trial_dir) / name) != digest:
                return None
        except OSError:
            return None
    return marker


def _fsync_dir(path: Path) -> None:
    if os.name != "posix":
        return
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _commit(stage: Path, final: Path) -> None:
    """Move the complete staging folder to ``final``, replacing what was there (moved aside first,
    then deleted: at no time is a partial folder at ``final``)."""
    old = None
    if final.exists() or final.is_symlink():
        old = stage.parent / f"{stage.name}.old"
        os.rename(final, old)
    os.rename(stage, final)
    _fsync_dir(final.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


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
                raise LbmskError(trial.error)
            result = _run_trial(task)
    except Exception as exc:  # noqa: BLE001 - a bad trial fails alone; KeyboardInterrupt, SystemExit propagate
        result = TrialResult(trial.name, "failed", _shorten(error_message(exc), trial.base_dir))
    if not result.reused:
        result.seconds = time.perf_counter() - start
    messages = [" ".join(_shorten(str(w.message), trial.base_dir).split()) for w in caught]
    result.warnings = tuple(dict.fromkeys(messages))
    result.worker = f"{socket.gethostname()}:{os.getpid()}"
    result.peak_rss_mb = _peak_rss_mb()
    result.cpu_seconds = time.process_time() - cpu_start
    return result


def _run_trial(task: TrialTask) -> TrialResult:
    import numpy as np

    from lbmsk.io.atomic import atomic_write_text
    from lbmsk.dynamics.inverse import provenance_header, write_inverse_dynamics
    from lbmsk.model.multibody import build_model

    trial = task.trial
    out_dir = Path(task.out_dir)
    final = out_dir / trial.name
    subject = _subject(trial)
    expected = _output_names(task)
    fingerprinted = None
    if task.resume:
        with contextlib.suppress(LbmskError):  # an unreadable input: no match; the run below words the error
            fingerprinted = _fingerprint(task, subject)
        marker = marker_matches(final, fingerprinted[0], expected) if fingerprinted else None
        if marker is not None:
            metrics = marker.get("metrics", {})
            return TrialResult(trial.name, "ok", frames=metrics.get("frames"), seconds=0.0,
                               max_pelvis_residual_N=metrics.get("max_pelvis_residual_N"),
                               max_pelvis_residual_Nm=metrics.get("max_pelvis_residual_Nm"),
                               max_reserve_Nm=metrics.get("max_reserve_Nm"), reused=True)

    model = build_model(subject)
    id_result = _inverse_dynamics(trial, model)
    inputs = _input_files(trial)
    relative = {f"{role}_file": _relative(path, trial.base_dir) for role, path in inputs}
    residual = np.abs(id_result.pelvis_residuals)
    metrics: dict[str, Any] = {"frames": int(id_result.time.size),
                               "max_pelvis_residual_N": float(residual[:, :3].max(initial=0.0)),
                               "max_pelvis_residual_Nm": float(residual[:, 3:].max(initial=0.0)),
                               "max_reserve_Nm": None}
    so_result = None
    if "so" in task.steps:
        from lbmsk.muscle.parameters import mtg_parameters
        from lbmsk.optimisation.static import static_optimization

        so_result = static_optimization(mtg_parameters(subject), id_result.time, id_result.q, id_result.qd,
                                        id_result.generalized_forces, solver=task.solver)
        metrics["max_reserve_Nm"] = max(so_result.summary(include_timing=False)["max_reserve_Nm"].values(), default=0.0)

    fingerprint, document = fingerprinted or _fingerprint(task, subject)
    stage = out_dir / STAGING_NAME / f"{trial.name}-{uuid.uuid4().hex[:12]}"
    stage.mkdir(parents=True)
    try:
        header = {**provenance_header(model, inputs, profile=trial.profile), **relative}
        write_inverse_dynamics(id_result, stage / f"{ID_STEM}.{task.fmt}", header)
        if so_result is not None:
            from lbmsk.optimisation.static import write_static_optimization

            so_header = {**provenance_header(model, inputs, profile=trial.profile, lowpass_hz=trial.lowpass or "none"), **relative}
            write_static_optimization(so_result, stage, task.fmt, so_header, include_timing=False)
        marker = {"marker_version": MARKER_VERSION, "trial": trial.name, "fingerprint": fingerprint,
                  "inputs": document["inputs"], "options": {**document["options"], "steps": document["steps"],
                                                            "solver": document["solver"], "format": document["format"]},
                  "subject": document["subject"], "lbmsk_version": document["lbmsk_version"],
                  "outputs": {name: _sha256(stage / name) for name in expected}, "metrics": metrics}
        atomic_write_text(stage / MARKER_NAME, json.dumps(marker, indent=2, sort_keys=True) + "\n")
        _fsync_dir(stage)
        _commit(stage, final)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return TrialResult(trial.name, "ok", frames=metrics["frames"], max_pelvis_residual_N=metrics["max_pelvis_residual_N"],
                       max_pelvis_residual_Nm=metrics["max_pelvis_residual_Nm"], max_reserve_Nm=metrics["max_reserve_Nm"])


def _inverse_dynamics(trial: Trial, model):
    """As ``lbmsk id`` runs it (:func:`lbmsk.cli.main.run_inverse_dynamics_from_args`), without progress output."""
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.io.motion import motion_from_storage
    from lbmsk.io.storage import read_storage

    storage = read_storage(trial.motion)
    in_degrees = None if trial.units is None else trial.units == "deg"
    motion = motion_from_storage(storage, model, profile=trial.profile, missing=trial.missing, in_degrees=in_degrees,
                                 source_hip_offset=trial.source_hip_offset, source_model=trial.source_model)
    loads = None
    if trial.loads is not None:
        from lbmsk.io.external_loads import read_external_loads

        loads = read_external_loads(trial.loads)
    elif trial.grf is not None:
        from lbmsk.io.external_loads import (
            default_grf_mapping,
            external_forces_from_storage,
            parse_grf_map,
        )

        grf = read_storage(trial.grf)
        mapping = parse_grf_map(trial.grf_map) if trial.grf_map else default_grf_mapping(grf)
        loads = external_forces_from_storage(grf, mapping)
    return inverse_dynamics(model, motion, loads, trial.lowpass, filter_loads=trial.filter_loads,
                            time_range=trial.time_range)


# ----------------------------------------------------------------------------------------- batches


def _failed(task: TrialTask, message: str) -> TrialResult:
    return TrialResult(task.trial.name, "failed", message)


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
            raise LbmskError(f"{out_dir}: another lbmsk batch is writing to this folder") from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _clean_staging(out_dir: Path) -> None:
    """Remove what interrupted runs left in OUTDIR/.staging. Each leftover is renamed before it is
    deleted, so a straggling worker cannot commit a folder that is being deleted."""
    staging = out_dir / STAGING_NAME
    if not staging.is_dir():
        return
    for entry in list(staging.iterdir()):
        if entry.name.startswith(".trash-"):
            shutil.rmtree(entry, ignore_errors=True)
            continue
        trash = staging / f".trash-{uuid.uuid4().hex[:12]}"
        try:
            os.rename(entry, trash)
        except OSError:
            continue
        if trash.is_dir():
            shutil.rmtree(trash, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                trash.unlink()
    with contextlib.suppress(OSError):
        staging.rmdir()


def _format(value: Any, digits: str = ".6g") -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else ""
    if isinstance(value, float):
        return format(value, digits)
    return str(value)


def write_summary(summary: BatchSummary) -> Path:
    """OUTDIR/summary.csv, atomically: one row per trial in manifest order (see SUMMARY_COLUMNS)."""
    from lbmsk.io.atomic import atomic_write_text

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(SUMMARY_COLUMNS)
    for r in summary.results:
        writer.writerow([r.trial, r.status, r.error, _format(r.frames), _format(r.seconds, ".3f"),
                         _format(r.max_pelvis_residual_N), _format(r.max_pelvis_residual_Nm), _format(r.max_reserve_Nm),
                         _format(r.reused), " | ".join(r.warnings)])
    atomic_write_text(summary.path, buffer.getvalue())
    return summary.path


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


ProgressCallback = Callable[[int, int, int, int], None]  # (done, total, failed, reused)


def run_batch(trials: Sequence[Trial], out_dir: str | os.PathLike[str], *, steps: Sequence[str] = ("id",),
              solver: str = "exact", fmt: str = "sto", workers: int | None = None, resume: bool = False,
              scheduler: str | None = None, progress: ProgressCallback | None = None,
              trial_function: Callable[[TrialTask], TrialResult] = run_trial) -> BatchSummary:
    """Run ``trials`` and write ``OUTDIR/<trial>/`` and ``OUTDIR/summary.csv``; returns the summary.

    ``steps``: ("id",) or ("id", "so"). ``workers``: local worker processes (default: the cores; 0
    runs in this process, for debugging). ``scheduler``: a Dask scheduler address
    (``tcp://HOST:PORT``) to run on a cluster instead (files are read and written where the workers
    see them: the same paths on every machine). ``resume``: skip trials whose outputs are complete.
    ``progress(done, total, failed, reused)`` is called after each trial. ``trial_function``:
    a picklable top-level replacement for :func:`run_trial` (tests, instrumentation).
    Ctrl-C stops the workers, removes partial files, writes the summary and raises
    :class:`BatchInterrupted`. Local workers import the caller's ``__main__``: call this from under
    ``if __name__ == "__main__":`` in a script.
    """
    steps = tuple(steps)
    if steps not in (("id",), ("id", "so")):
        raise LbmskError(f"steps must be 'id' or 'id,so', got '{','.join(steps)}'")
    if fmt not in FORMATS:
        raise LbmskError(f"output format must be one of {', '.join(FORMATS)}, got '{fmt}'")
    if solver not in SOLVERS:
        raise LbmskError(f"unknown solver '{solver}' (expected one of {', '.join(SOLVERS)})")
    if workers is not None and workers < 0:
        raise LbmskError(f"--workers must be >= 0, got {workers}")
    _check_names(trials)
    out = Path(os.path.abspath(out_dir))
    if out.exists() and not out.is_dir():
        raise LbmskError(f"{out}: exists and is not a folder")
    if scheduler is not None:
        _import_dask()  # a missing dask is a bad-input error before anything is touched
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    tasks = [TrialTask(t, str(out), steps, solver, fmt, resume) for t in trials]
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
        _clean_staging(out)
        try:
            runnable = []
            for task in tasks:
                if task.trial.error:  # bad manifest row: fails without a worker
                    record(TrialResult(task.trial.name, "failed", _shorten(task.trial.error, task.trial.base_dir)))
                else:
                    runnable.append(task)
            if scheduler is not None:
                _run_dask(runnable, scheduler, trial_function, record)
            elif workers == 0 or not runnable:
                for task in runnable:
                    record(trial_function(task))
            else:
                _run_local(runnable, min(workers or default_workers(), len(runnable)), trial_function, record)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            _clean_staging(out)
        ordered = [results.get(t.name) or TrialResult(t.name, "not_run") for t in trials]
        summary = BatchSummary(ordered, out / SUMMARY_NAME, time.perf_counter() - start, interrupted)
        write_summary(summary)
    if interrupted:
        raise BatchInterrupted(summary)
    return summary


def _worker_init() -> None:
    """Worker processes leave Ctrl-C to the parent, which stops them; they import the pipeline
    before the first trial (so that its seconds are its own)."""
    with contextlib.suppress(ValueError, OSError):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(Exception):
        import lbmsk.io.external_loads, lbmsk.dynamics.inverse, lbmsk.io.motion, lbmsk.optimisation.static  # noqa: F401


@contextlib.contextmanager
def _spawning() -> Iterator[None]:
    """Around calls that may start worker processes: the children are born with SIGINT blocked (a
    Ctrl-C on the terminal reaches the whole process group; the parent handles it, and a signal
    arriving meanwhile is delivered to the parent when unblocked) and single-threaded BLAS (the
    workers are the parallelism; Dask's nanny does the same)."""
    saved = {name: os.environ.get(name) for name in _SINGLE_THREAD_ENV}
    for name in _SINGLE_THREAD_ENV:
        os.environ.setdefault(name, "1")
    blocked = False
    if hasattr(signal, "pthread_sigmask"):
        with contextlib.suppress(ValueError, OSError):
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            blocked = True
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
        if blocked:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _stop(executor, terminate: bool) -> None:
    if not terminate:
        executor.shutdown(wait=True)
        return
    processes = list((getattr(executor, "_processes", None) or {}).values())
    if hasattr(executor, "terminate_workers"):  # Python >= 3.14
        with contextlib.suppress(Exception):
            executor.terminate_workers()
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(5.0)
            if process.is_alive():
                process.kill()
                process.join(1.0)


# Imported once by the fork server; its workers start with them loaded (and share their pages).
# Workers still import the caller's __main__ (as with spawn), so a script calling run_batch needs
# the usual ``if __name__ == "__main__":`` guard.
_PRELOAD = ("lbmsk.batch.run", "lbmsk.dynamics.inverse", "lbmsk.optimisation.static",
            "lbmsk.io.external_loads", "lbmsk.io.motion", "lbmsk.muscle.parameters")


def _mp_context():
    """forkserver where there is one (a clean single-threaded server process, started without
    Pinocchio's or BLAS's threads, forks the workers: cheap to restart after a crash), else spawn."""
    import multiprocessing

    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(list(_PRELOAD))
        return context
    return multiprocessing.get_context("spawn")  # pragma: no cover - Windows


def _run_local(tasks: Sequence[TrialTask], workers: int, function, record: Callable[[TrialResult], None]) -> None:
    """A process pool (:func:`_mp_context`) with one trial in flight per worker. If a worker dies, the
    trials that were in flight are retried one at a time in a fresh pool; one that kills its worker
    alone is reported as failed. Pools that keep dying before any trial returns stop the batch."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    context = _mp_context()
    queue: deque[TrialTask] = deque(tasks)
    suspects: deque[TrialTask] = deque()
    healthy = False  # a worker of this batch has returned a trial
    dead_pools = 0  # pools in a row that broke before returning anything
    while queue or suspects:
        alone = bool(suspects)
        source = suspects if alone else queue
        size = 1 if alone else min(workers, len(queue))
        with _spawning():
            executor = ProcessPoolExecutor(size, mp_context=context, initializer=_worker_init)
        in_flight: dict[Any, TrialTask] = {}
        crashed: list[TrialTask] = []
        broken = finished = False
        returned = 0
        try:
            while (source or in_flight) and not broken:
                while source and len(in_flight) < size:
                    task = source.popleft()
                    try:
                        with _spawning():
                            future = executor.submit(function, task)
                    except BrokenProcessPool:  # a worker died since the last wait
                        source.appendleft(task)
                        broken = True
                        break
                    in_flight[future] = task
                if broken or not in_flight:
                    break
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for future in done:
                    task = in_flight.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        crashed.append(task)
                        broken = True
                        continue
                    except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be pickled
                        result = _failed(task, _shorten(error_message(exc), task.trial.base_dir))
                    returned += 1
                    record(result)
            crashed += in_flight.values()  # in flight when the pool broke: each may be the culprit
            in_flight.clear()
            finished = True
        finally:
            _stop(executor, terminate=broken or not finished)
        healthy = healthy or returned > 0
        dead_pools = dead_pools + 1 if broken and not returned else 0
        if dead_pools >= (10 if healthy else 3):
            raise LbmskError("worker processes die as soon as they start (see the messages above; a script that "
                             "calls lbmsk.batch.run.run_batch needs 'if __name__ == \"__main__\":'); "
                             f"{len(crashed) + len(suspects) + len(queue)} trials were not run")
        if alone:
            for task in crashed:
                record(_failed(task, WORKER_DIED))
        else:
            suspects.extend(crashed)


def _import_dask():
    try:
        from dask import distributed
    except ImportError:
        raise LbmskError(DASK_MISSING) from None
    return distributed


def _run_dask(tasks: Sequence[TrialTask], scheduler: str, function, record: Callable[[TrialResult], None]) -> None:
    """The same tasks on a Dask distributed cluster (one Dask task per trial)."""
    distributed = _import_dask()
    try:
        client = distributed.Client(scheduler, timeout="20s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise LbmskError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from None
    futures = []
    try:
        token = uuid.uuid4().hex[:12]
        by_key = {}
        for task in tasks:
            future = client.submit(function, task, key=f"lbmsk-batch-{token}-{task.trial.name}", pure=False)
            futures.append(future)
            by_key[future.key] = task
        for future in distributed.as_completed(futures, loop=client.loop):
            task = by_key[future.key]
            try:
                record(future.result())
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost connection, ...
                name = type(exc).__name__
                message = WORKER_DIED if name == "KilledWorker" else f"{name}: {' '.join(str(exc).split())}"
                record(_failed(task, message))
            future.release()
    except KeyboardInterrupt:
        with contextlib.suppress(Exception):
            client.cancel(futures)
        raise
    finally:
        with contextlib.suppress(Exception):
            client.close()
