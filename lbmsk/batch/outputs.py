"""What a batch may write and replace in OUTDIR, and how a trial folder is committed.

Batch replaces only what it made itself, and only when asked:

- ``OUTDIR/<trial>`` is replaced only if it is a folder with lbmsk's completion marker
  (:mod:`lbmsk.batch.markers`) and the run has ``resume`` or ``overwrite``; then only lbmsk's own
  output files go (those the marker lists): every other file in the folder is kept, and one whose
  name the new outputs would take stops the batch. Anything else at a trial's path (a file, a
  folder without the marker) stops the batch.
- ``OUTDIR/summary.csv`` is replaced only if lbmsk wrote it (its SHA-256 is recorded in the
  sidecar ``OUTDIR/.lbmsk-batch.json``) and the run has ``resume`` or ``overwrite``.
- ``OUTDIR/.staging`` (work in progress) carries the file ``.lbmsk-staging``; a ``.staging`` without
  it is not lbmsk's and stops the batch.

:func:`plan_outputs` checks all of this before any trial runs and raises
:class:`~lbmsk.errors.OutputPathError` naming the first path in the way.

Commit (:func:`commit`): the complete staging folder replaces ``OUTDIR/<trial>`` by renames (the
old folder moved aside into the staging area, the new one moved in, the old one deleted), the
user's files hard-linked (or copied) into the new folder first; :func:`clean_staging` finishes or
undoes a commit that a kill interrupted, so a trial folder is always the old complete one or the
new complete one, and a user's file is never only in the staging area.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import re
import shutil
import uuid
from collections.abc import Sequence
from pathlib import Path

from lbmsk.batch.manifest import SUMMARY_NAME
from lbmsk.batch.markers import MARKER_NAME, read_marker, sha256
from lbmsk.errors import OutputPathError
from lbmsk.io.atomic import fsync_dir

STAGING_NAME = ".staging"
STAGING_MARK = ".lbmsk-staging"
SIDECAR_NAME = ".lbmsk-batch.json"  # the SHA-256 of the summaries lbmsk wrote
_STAGE = re.compile(r"^(?P<trial>.+)-[0-9a-f]{12}$")  # a trial's staging folder: <trial>-<token>
_ASIDE_SUFFIX = ".old"


@dataclasses.dataclass
class OutputPlan:
    """What a batch will replace: trial folders holding earlier results (replaced if recomputed),
    and the user's files inside them that are kept."""

    earlier: list[Path]
    kept: list[Path]


def _ensure_mark(staging: Path) -> None:
    with contextlib.suppress(FileExistsError):
        with open(staging / STAGING_MARK, "x", encoding="utf-8") as handle:
            handle.write("lbmsk batch work in progress: removed when the batch ends\n")


def new_stage(out_dir: Path, trial: str) -> Path:
    """A fresh staging folder ``OUTDIR/.staging/<trial>-<token>`` (the staging area made and marked if absent)."""
    staging = out_dir / STAGING_NAME
    staging.mkdir(parents=True, exist_ok=True)
    _ensure_mark(staging)
    stage = staging / f"{trial}-{uuid.uuid4().hex[:12]}"
    stage.mkdir()
    return stage


def check_staging(out_dir: Path) -> None:
    staging = out_dir / STAGING_NAME
    if (staging.exists() or staging.is_symlink()) and (staging.is_symlink() or not staging.is_dir()
                                                       or not (staging / STAGING_MARK).is_file()):
        raise OutputPathError(f"{staging}: not lbmsk's staging folder (no {STAGING_MARK}); lbmsk batch would "
                              "delete what is in it: move it away or choose another OUTDIR")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink()


def clean_staging(out_dir: Path) -> None:
    """Remove what interrupted runs left in OUTDIR/.staging (only lbmsk's marked staging area).
    A commit cut short between its two renames is undone first (the old folder moved back). Each
    leftover is renamed before it is deleted, so a straggling worker cannot commit a folder that
    is being deleted."""
    staging = out_dir / STAGING_NAME
    if not staging.is_dir() or not (staging / STAGING_MARK).is_file():
        return
    for entry in sorted(staging.iterdir()):
        if entry.name.endswith(_ASIDE_SUFFIX):
            match = _STAGE.match(entry.name[: -len(_ASIDE_SUFFIX)])
            final = out_dir / match.group("trial") if match else None
            if final is not None and not (final.exists() or final.is_symlink()):
                with contextlib.suppress(OSError):
                    os.rename(entry, final)  # the new folder never arrived: the old one goes back
                    continue
    for entry in list(staging.iterdir()):
        if entry.name == STAGING_MARK:
            continue
        if entry.name.startswith(".trash-"):
            _remove(entry)
            continue
        trash = staging / f".trash-{uuid.uuid4().hex[:12]}"
        try:
            os.rename(entry, trash)
        except OSError:
            continue
        _remove(trash)
    with contextlib.suppress(OSError):
        (staging / STAGING_MARK).unlink()
    with contextlib.suppress(OSError):
        staging.rmdir()


def user_files(trial_dir: Path, marker: dict) -> list[Path]:
    """The entries of an lbmsk trial folder that its marker does not list (the user's)."""
    own = set(marker["outputs"]) | {MARKER_NAME}
    return sorted(p for p in trial_dir.iterdir() if p.name not in own)


def _link_into(source: Path, target: Path) -> None:
    """``source`` (a user's file or folder) into ``target`` as hard links, copies where links fail."""
    def link(src: str, dst: str) -> None:
        try:
            os.link(src, dst, follow_symlinks=False)
        except OSError:
            shutil.copy2(src, dst, follow_symlinks=False)

    if source.is_dir() and not source.is_symlink():
        shutil.copytree(source, target, symlinks=True, copy_function=link)
    else:
        link(str(source), str(target))


def commit(stage: Path, final: Path) -> None:
    """Move the complete staging folder to ``final``. An earlier lbmsk trial folder there is
    replaced: its user files are linked into the new folder first, then it is moved aside, the new
    one moved in and the old one deleted. A folder there without lbmsk's marker is never touched."""
    old = None
    if final.exists() or final.is_symlink():
        marker = read_marker(final) if final.is_dir() and not final.is_symlink() else None
        if marker is None:
            raise OutputPathError(f"{final}: exists and is not a trial folder lbmsk wrote (no {MARKER_NAME}); "
                                  "left as it is")
        for entry in user_files(final, marker):
            if (stage / entry.name).exists():
                raise OutputPathError(f"{entry}: not an lbmsk output, but the trial writes a file of that name")
            _link_into(entry, stage / entry.name)
        fsync_dir(stage)
        old = stage.parent / f"{stage.name}{_ASIDE_SUFFIX}"
        os.rename(final, old)
    os.rename(stage, final)
    fsync_dir(final.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def summary_is_lbmsks(out_dir: Path) -> bool:
    """True if OUTDIR/summary.csv is a summary lbmsk wrote (its SHA-256 is in the sidecar)."""
    try:
        known = json.loads((out_dir / SIDECAR_NAME).read_text(encoding="utf-8")).get("summary_sha256", [])
        return sha256(out_dir / SUMMARY_NAME) in known
    except (OSError, ValueError, AttributeError):
        return False


def record_summary(out_dir: Path, digest: str) -> None:
    """Record ``digest`` (the summary about to be written) in the sidecar, keeping the current
    summary's: a kill between the sidecar and the summary leaves a summary the sidecar knows."""
    # deferred for start-up: lbmsk.io.atomic 5 ms
    from lbmsk.io.atomic import atomic_write_text

    known = [digest]
    with contextlib.suppress(OSError):
        known.append(sha256(out_dir / SUMMARY_NAME))
    atomic_write_text(out_dir / SIDECAR_NAME, json.dumps({"summary_sha256": known}, indent=2) + "\n")


def plan_outputs(out_dir: Path, trials: Sequence[tuple[str, Sequence[str]]], *, resume: bool, overwrite: bool) -> OutputPlan:
    """Check OUTDIR before any work (see the module doc); ``trials``: (name, the output file names
    its run writes). Returns the earlier results and the user's files that are kept; raises
    OutputPathError naming the first path that batch may not replace."""
    asked = resume or overwrite
    check_staging(out_dir)
    summary = out_dir / SUMMARY_NAME
    if summary.exists() or summary.is_symlink():
        if summary.is_symlink() or not summary.is_file() or not summary_is_lbmsks(out_dir):
            raise OutputPathError(f"{summary}: exists and is not a summary lbmsk batch wrote; batch writes its summary "
                                  "there: move it away or choose another OUTDIR")
    plan = OutputPlan([], [])
    for name, outputs in trials:
        final = out_dir / name
        if not (final.exists() or final.is_symlink()):
            continue
        marker = read_marker(final) if final.is_dir() and not final.is_symlink() else None
        if marker is None:
            kind = "a folder without lbmsk's completion marker" if final.is_dir() else "a file"
            raise OutputPathError(f"{final}: is {kind}, not a trial folder lbmsk wrote; trial '{name}' would replace "
                                  "it: move it away, rename the trial or choose another OUTDIR")
        if not asked:
            raise OutputPathError(f"{final}: holds an earlier result of trial '{name}'; give --resume to keep complete "
                                  "trials, or --overwrite to replace lbmsk's outputs (your other files stay)")
        kept = user_files(final, marker)
        for entry in kept:
            if entry.name in outputs or entry.name == MARKER_NAME:
                raise OutputPathError(f"{entry}: not an lbmsk output, but trial '{name}' writes a file of that name; "
                                      "move it away")
        plan.earlier.append(final)
        plan.kept += kept
    if (summary.exists() or summary.is_symlink()) and not asked:
        raise OutputPathError(f"{summary}: holds the summary of an earlier batch; give --resume to keep its complete "
                              "trials, or --overwrite to replace lbmsk's outputs")
    return plan
