"""Batch manifests: a CSV or TOML file (or a glob of motion files) turned into :class:`Trial` s.

Manifest (CSV, ``;`` or tab also accepted; lines starting with ``#`` are comments), one row per
trial, header names case-insensitive, empty cells meaning "not given":

=======================  ================================================================
``trial``                output folder name (default: the motion file's stem): letters,
                         digits, ``.``, ``_``, ``-``
``motion``               the motion file (required): coordinates, or markers (.trc/.c3d) with
``markers``              the subject marker file (``lbmsk calibrate``): IK runs first;
                         ``lab_axes`` the marker file's lab frame, as ``--lab-axes``
``loads`` or ``grf``     an ExternalLoads XML, or a force file (``grf_map`` as ``--grf-map``)
``subject``              a subject TOML file
``sex`` ``age``          subject fields (override the file's); also ``dominant``,
``height`` ``mass``      ``workouts_per_week``, ``skin_temperature``, ``upper_body`` (yes/no)
``lowpass``              Hz (default 6; 0: off); ``filter_loads``: yes (default) or no
``t0`` ``t1``            s, the time range kept
``profile``              ``none`` (default) or ``opensim``, as ``lbmsk id --profile``
``units`` ``missing``    ``deg``/``rad`` and ``error``/``zero``, as ``lbmsk id``
``source_model``         the motion's OpenSim model (.osim), as ``--source-model``, or
``source_hip_offset``    ``X Y Z`` in m (three numbers), as ``--source-hip-offset``
``solver`` ...           the ``so`` step's options, as ``lbmsk so`` names them: ``solver``,
                         ``cocontraction``, ``weights`` and ``mtg_params`` (TOML files),
                         ``excitation_lowpass`` (Hz), ``reserve_weight``
=======================  ================================================================

The old column names ``workouts``, ``skin_temp`` and ``rate_limits`` (yes: ``solver`` dynamic)
still work and warn once (:class:`~lbmsk.errors.DeprecatedNameWarning`).

Relative paths resolve against the manifest's folder. A TOML manifest has the same keys in
``[[trial]]`` tables (``subject`` may also be a table of fields) and an optional ``[defaults]``
table applied to every trial. Command-line defaults fill only what the manifest leaves empty.
Structural problems (unreadable manifest, unknown column, no motion, duplicate trial names) raise
:class:`ManifestError` before anything runs; a bad value in one row makes that trial fail alone.
A failed trial leaves ``OUTDIR/<trial>`` as it was (absent in a new OUTDIR).
"""

from __future__ import annotations

import csv
import dataclasses
import glob as _glob
import os
import re
import string as _string
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from lbmsk._deprecation import warn_renamed
from lbmsk.batch.manifest_values import MANIFEST_KEYS, RENAMED_KEYS, SUBJECT_KEYS
from lbmsk.batch.manifest_values import absolute as _absolute
from lbmsk.batch.manifest_values import convert as _convert
from lbmsk.errors import ManifestError

SUMMARY_NAME = "summary.csv"  # OUTDIR/summary.csv: no trial may take its name
_TRIAL_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,199}$")
_RESERVED_NAMES = {SUMMARY_NAME.lower()}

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
    solver: str | None = None  # the so step's options (None: the batch's --solver)
    cocontraction: float = 0.0
    weights: Path | None = None
    mtg_params: Path | None = None
    excitation_lowpass: float | None = None
    reserve_weight: float | None = None
    markers: Path | None = None  # subject marker file: the motion is a marker file, solved by IK first
    lab_axes: str | None = None
    error: str | None = None
    skipped: str | None = None  # why a globbed file is not run (a force file): reported, not run, not a failure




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
        except ManifestError as exc:
            errors.append(str(exc))
            continue
        if key in RENAMED_KEYS:

            warn_renamed(key, "solver = dynamic" if key == "rate_limits" else RENAMED_KEYS[key], "batch manifest")
            if key == "rate_limits":
                if not converted:
                    continue
                converted = "dynamic"
            key = RENAMED_KEYS[key]
        if key in SUBJECT_KEYS:
            subject_fields[key] = converted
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
    marker_error = _marker_motion_error(motion, fields.get("markers"), where)
    if marker_error:
        errors.append(marker_error)
    fields["subject_fields"] = tuple(sorted(subject_fields.items()))
    if subject_origins:  # name the row if any field is the row's, else where the defaults came from
        fields["subject_source"] = where if where in subject_origins else subject_origins[0]
    if "subject_file" not in fields and not subject_fields:
        errors.append(f"{where}: no subject (give a 'subject' file or the sex, age, height and mass columns, "
                      "or --subject FILE.toml / --sex --age --height --mass on the command line)")
    if errors:
        fields["error"] = errors[0]
    return Trial(**fields)


def _marker_motion_error(motion: Path, markers: Path | None, where: str) -> str | None:
    """A marker motion (.trc/.c3d) needs a subject marker file, and only it takes one."""
    # deferred for start-up: lbmsk.io.markers 141 ms
    from lbmsk.io.markers import is_marker_file

    if is_marker_file(motion) and markers is None:
        return f"{where}: {motion.name} is a marker file: give the subject marker file in a 'markers' column"
    if markers is not None and not is_marker_file(motion):
        return f"{where}: 'markers' is for a .trc/.c3d motion, not {motion.name}"
    return None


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


def check_names(trials: Sequence[Trial]) -> None:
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
    check_names(trials)
    return trials


def _read_csv_manifest(path: Path, text: str, base: Path, defaults) -> list[Trial]:
    numbered = [(number, line) for number, line in enumerate(text.splitlines(keepends=True), 1)
                if line.strip() and not line.lstrip().startswith("#")]
    for number, line in numbered:  # a lone quote would swallow every following row into one cell
        if line.count('"') % 2:
            raise ManifestError(f"{path}, line {number}: unbalanced quote (\")")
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
    # deferred for start-up: lbmsk.resources 9 ms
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
            if key not in SUBJECT_KEYS and RENAMED_KEYS.get(key) not in SUBJECT_KEYS:
                raise ManifestError(f"{where}, key 'subject.{key}': unknown subject field (expected {', '.join(SUBJECT_KEYS)})")
            out[key] = value
    return out


def trial_token(pattern: str, match: str) -> str | None:
    """What the one ``*`` of glob ``pattern`` matched in ``match`` (a path glob returned for it), or
    None when the pattern has no wildcard, or more than one (``?``, ``[...]``, ``**`` and every
    further ``*`` count): ``trial_token('trials/*_ik.mot', 'trials/s01_walk1_ik.mot')`` is
    ``'s01_walk1'``. The text around the ``*`` is literal, so the token is the match less that
    prefix and suffix (by length: a case-insensitive file system's spelling does not matter)."""
    pattern = os.path.expanduser(pattern)
    if pattern.count("*") != 1 or "?" in pattern or "[" in pattern:
        return None
    before, after = pattern.split("*")
    if len(match) < len(before) + len(after):
        return None
    return match[len(before):len(match) - len(after)]


def _pattern_fields(pattern: str, option: str) -> set[str]:
    try:
        fields = {name for _, name, _, _ in _string.Formatter().parse(pattern) if name is not None}
    except ValueError as exc:
        raise ManifestError(f"{option} '{pattern}': {exc}") from None
    unknown = sorted(fields - {"stem", "trial"})
    if unknown:
        raise ManifestError(f"{option} '{pattern}': only {{stem}} and {{trial}} can be replaced, not {{{unknown[0]}}}")
    return fields


def _pattern_path(file_pattern: str, option: str, motion: Path, token: str | None, glob_pattern: str) -> str:
    """The file ``file_pattern`` names for ``motion``: a bare file name beside the motion, a path
    with a folder against the current folder (as the glob itself), an absolute path as it is."""
    if "trial" in _pattern_fields(file_pattern, option) and token is None:
        if _glob.has_magic(glob_pattern):
            reason = f"the glob '{glob_pattern}' has more than one wildcard (* ? [ ] **): use {{stem}}, or a glob with one '*'"
        else:
            reason = (f"'{glob_pattern}' is not a glob (quote it, e.g. 'trials/*_ik.mot', so that lbmsk and not the "
                      "shell expands it), or use {stem}")
        raise ManifestError(f"{option} '{file_pattern}': {{trial}} stands for what the glob's one '*' matched, and {reason}")
    name = os.path.expanduser(file_pattern.format(stem=motion.stem, trial=token))
    if os.path.isabs(name):
        return name
    if os.path.dirname(name):
        return os.path.abspath(name)
    return str(motion.parent / name)


def _force_file_note(motion: Path) -> str | None:
    """Why a globbed file is not a motion (its columns are ground reactions), or None."""
    # deferred for start-up: lbmsk.io.external_loads 6 ms, lbmsk.io.storage 1 ms, lbmsk.io.storage_reader 15 ms
    from lbmsk.io.external_loads import ground_reaction_columns
    from lbmsk.io.storage import CSV_SUFFIXES, STORAGE_SUFFIXES
    from lbmsk.io.storage_reader import read_storage_labels

    if motion.suffix.lower() not in STORAGE_SUFFIXES + CSV_SUFFIXES:
        return None
    labels = read_storage_labels(motion)
    forces = ground_reaction_columns(labels or ())
    if not forces:
        return None
    return f"not a motion: its columns are ground reactions ({', '.join(forces[:3])}, ...), a force file"


def trials_from_glob(patterns: Sequence[str], defaults: Mapping[str, Any] | None = None, *,
                     loads_pattern: str | None = None, grf_pattern: str | None = None) -> list[Trial]:
    """One trial per motion file matching ``patterns`` (globs or file names, ``**`` recursive),
    sorted; the subject and options come from ``defaults`` (manifest keys -> values, relative paths
    against the current folder). ``loads_pattern`` / ``grf_pattern``: the loads file of each motion,
    with ``{stem}`` replaced by the motion file's stem and ``{trial}`` by what the glob's ``*``
    matched (:func:`trial_token`; a glob with several wildcards, or a plain file name, has no
    ``{trial}``: a :class:`ManifestError`). A pattern that is a bare file name is beside the
    motion (``'{stem}_loads.xml'``); one with a folder resolves against the current folder, as
    the glob does (``'trials/{trial}_grf.mot'`` for ``'trials/*_ik.mot'``). A file whose columns
    are ground reactions (:func:`lbmsk.io.external_loads.ground_reaction_columns`) is never taken as
    a motion: it comes back with ``skipped`` set (reported in the summary, not run). Trials are
    named after the motion files' paths relative to the folder they share (folders joined with ``_``)."""
    files: list[Path] = []
    tokens: dict[Path, tuple[str | None, str]] = {}  # file -> ({trial}, the pattern that matched it)
    for pattern in patterns:
        expanded = os.path.expanduser(pattern)
        matches = sorted(_glob.glob(expanded, recursive=True)) if _glob.has_magic(pattern) else [pattern]
        matches = [m for m in matches if not os.path.isdir(m)]
        if not matches:
            raise ManifestError(f"{pattern}: no motion files match")
        for match in matches:
            path = Path(os.path.abspath(match))
            files.append(path)
            tokens.setdefault(path, (trial_token(expanded, match) if _glob.has_magic(pattern) else None, pattern))
    files = list(dict.fromkeys(files))  # a file named by two patterns runs once
    for key, file_pattern in (("loads", loads_pattern), ("grf", grf_pattern)):
        if file_pattern:
            _pattern_fields(file_pattern, f"--{key}-pattern")
    given = dict(defaults or {})
    if "subject" not in given and not all(given.get(k) is not None for k in ("sex", "age", "height", "mass")):
        raise ManifestError("a glob has no subject: give --subject FILE.toml or --sex, --age, --height and --mass")
    base = Path(os.path.commonpath([str(f.parent) for f in files]))
    cli_defaults = _defaults(defaults, Path(os.path.abspath(os.curdir)), "command line")
    trials = []
    for motion in files:
        relative = motion.relative_to(base)
        name = "_".join((*relative.parent.parts, relative.stem))
        note = _force_file_note(motion)
        if note is not None:
            trials.append(Trial(name, motion, base, str(relative), skipped=note))
            continue
        values: dict[str, tuple[Any, str]] = {"motion": (str(motion), str(motion))}
        token, glob_pattern = tokens[motion]
        for key, file_pattern in (("loads", loads_pattern), ("grf", grf_pattern)):
            if file_pattern:
                values[key] = (_pattern_path(file_pattern, f"--{key}-pattern", motion, token, glob_pattern), f"--{key}-pattern")
        trials.append(_make_trial(values, cli_defaults, motion.parent, str(motion), default_name=name))
    trials = [dataclasses.replace(t, base_dir=base, where=str(t.motion.relative_to(base))) for t in trials]
    if all(t.skipped for t in trials):
        raise ManifestError(f"{', '.join(patterns)}: no motion files, only force files (their columns are ground "
                            f"reactions: {', '.join(t.where for t in trials[:3])}{', ...' if len(trials) > 3 else ''})")
    check_names(trials)
    return trials


def input_files(trial: Trial) -> list[tuple[str, Path]]:
    """(role, path) of the motion and loads (or force) file of a trial, in header order (as ``lbmsk id``)."""
    inputs = [("motion", trial.motion)]
    if trial.loads is not None:
        inputs.append(("loads", trial.loads))
    elif trial.grf is not None:
        inputs.append(("grf", trial.grf))
    if trial.markers is not None:
        inputs.append(("subject_markers", trial.markers))
    return inputs
