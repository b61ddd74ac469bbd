"""Outputs that must not destroy a user's data: an output is never one of the command's inputs,
and an existing file is replaced only if lbmsk wrote it.

Every command (and ``lbmsk batch``) calls :func:`check_outputs_not_inputs` with the files it is
about to write and the files it reads, before any work; single-file commands call
:func:`check_replaceable` on the files they would replace. Both raise
:class:`~lbmsk.errors.OutputPathError` (one line, exit code 2), so nothing is written.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

from lbmsk._version import __version__
from lbmsk.errors import OutputPathError
from lbmsk.io.atomic import atomic_write_text, staged_path
from lbmsk.io.storage import file_sha256

_HEADER_BYTES = 1 << 16  # lbmsk's provenance header sits in a file's first lines
# Files that carry no provenance of their own (plain CSV tables, C code, serialised CasADi
# functions, untagged figures) are recorded with their SHA-256 in this file of their folder: such
# a file is lbmsk's while its bytes are the ones recorded (a user's edit makes it theirs).
OUTPUTS_RECORD = ".lbmsk-outputs.json"
_TABLE_SUFFIXES = (".sto", ".mot", ".csv")
TOML_STAMP = "# lbmsk_version="  # the first line of a TOML file lbmsk writes


def with_sidecars(paths: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """The paths, each ``.csv`` followed by its JSON sidecar (:mod:`lbmsk.io.tables`): a CSV
    table is written, read and protected together with its sidecar."""
    # deferred for start-up: lbmsk.io.tables 108 ms
    from lbmsk.io.tables import sidecar_path

    out = []
    for path in paths:
        out.append(Path(path))
        if Path(path).suffix.lower() == ".csv":
            out.append(sidecar_path(path))
    return out


def _same(a: Path, b: Path) -> bool:
    """The same file: the same inode when both exist (hard links, symlinks), else the same real path."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_distinct_outputs(outputs: Iterable[tuple[str, str | os.PathLike[str]]]) -> None:
    """Raise OutputPathError if two user-named outputs ((option, path) pairs) are the same file:
    the second would overwrite the first."""
    seen: list[tuple[str, Path]] = []
    for option, path in outputs:
        for other_option, other in seen:
            if _same(Path(path), other):
                raise OutputPathError(f"{path}: given as both {other_option} and {option}; one would overwrite "
                                      "the other (choose distinct outputs)")
        seen.append((option, Path(path)))


def check_outputs_not_inputs(outputs: Iterable[str | os.PathLike[str]],
                             inputs: Iterable[tuple[str, str | os.PathLike[str] | None]]) -> None:
    """Raise OutputPathError if any output file is one of the inputs.

    ``outputs``: the files about to be written (or replaced); ``inputs``: (role, path) of every
    file read, e.g. ("motion", "squat.mot"), ("loads data", "squat_grf.mot"); None paths are skipped.
    Files are compared with :func:`os.path.samefile` when both exist, else by real path. A
    ``.csv`` output or input stands for itself and its JSON sidecar (``<stem>.json``).
    """
    # deferred for start-up: lbmsk.io.tables 108 ms
    from lbmsk.io.tables import sidecar_path

    named = []
    for role, path in inputs:
        if path is None:
            continue
        named.append((role, Path(path)))
        if Path(path).suffix.lower() == ".csv":
            named.append((f"{role} (sidecar of {Path(path).name})", sidecar_path(path)))
    for output in with_sidecars(outputs):
        output = Path(output)
        for role, path in named:
            if _same(output, path):
                raise OutputPathError(f"{output}: is the {role} input of this command; writing there would "
                                      "destroy it (choose another output)")


def loads_inputs(xml: str | os.PathLike[str] | None) -> list[tuple[str, Path]]:
    """("loads", XML) and ("loads data", the force file it names) for an ExternalLoads XML."""
    if xml is None:
        return []
    # deferred for start-up: lbmsk.io.external_loads 129 ms
    from lbmsk.io.external_loads import external_loads_data_file

    inputs = [("loads", Path(xml))]
    datafile = external_loads_data_file(xml)
    if datafile is not None:
        inputs.append(("loads data", datafile))
    return inputs


def _recorded(folder: Path) -> dict[str, str] | None:
    """name -> SHA-256 of the files :func:`record_outputs` recorded in ``folder``; None when the
    folder has no record of lbmsk's (none, or a user's file of that name)."""
    try:
        document = json.loads((folder / OUTPUTS_RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = document.get("files") if isinstance(document, dict) and "lbmsk_version" in document else None
    return {str(k): str(v) for k, v in files.items()} if isinstance(files, dict) else None


def record_outputs(paths: Iterable[str | os.PathLike[str]]) -> None:
    """Record files lbmsk has just written (name and SHA-256) in their folder's :data:`OUTPUTS_RECORD`,
    so that a later run may replace them and never a user's file of the same name."""
    by_folder: dict[Path, list[Path]] = {}
    for path in paths:
        path = Path(path)
        by_folder.setdefault(path.parent, []).append(path)
    for folder, files in by_folder.items():
        recorded = _recorded(folder)
        if recorded is None and (folder / OUTPUTS_RECORD).exists():
            continue  # a user's file of that name: kept (the outputs are then not replaceable)
        recorded = dict(recorded or {})
        # inside a staged_outputs block the files are still in their staging folder: hashed there
        recorded.update({f.name: file_sha256(staged_path(f)) for f in files if staged_path(f).is_file()})
        document = {"lbmsk_version": __version__, "note": "files lbmsk wrote here, with their SHA-256",
                    "files": dict(sorted(recorded.items()))}
        atomic_write_text(folder / OUTPUTS_RECORD, json.dumps(document, indent=2) + "\n")


def written_by_lbmsk(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` is a file lbmsk wrote: a table (.sto/.mot, or .csv with the older ``#`` header)
    or JSON file (a summary, a CSV's sidecar) whose provenance records ``lbmsk_version``, a TOML file
    (``lbmsk calibrate``'s subject marker file) that starts with :data:`TOML_STAMP`, a CSV whose
    sidecar does, a URDF generated by lbmsk, or a figure (PNG tagged ``Software=lbmsk``) or HTML
    report (``<meta name="generator" content="lbmsk ...">``) of ``lbmsk plot``."""
    path = Path(path)
    try:
        with open(path, "rb") as stream:
            head = stream.read(_HEADER_BYTES).decode("utf-8", errors="replace")
    except OSError:
        return False
    recorded = (_recorded(path.parent) or {}).get(path.name)
    if recorded is not None and path.is_file() and recorded == file_sha256(path):
        return True
    suffix = path.suffix.lower()
    if suffix == ".csv" and _sidecar_by_lbmsk(path):
        return True  # a CSV lbmsk wrote holds only numbers; its sidecar records lbmsk_version
    if suffix in _TABLE_SUFFIXES:
        for line in head.splitlines():
            text = line.lstrip("# ").strip() if suffix == ".csv" else line.strip()
            if text.startswith("lbmsk_version="):
                return True
            if (suffix == ".csv" and not line.startswith("#")) or text == "endheader":
                return False  # past the header
        return False
    if suffix == ".json":
        return '"lbmsk_version"' in head
    if suffix == ".toml":  # a subject marker file of lbmsk calibrate: its first line is the stamp
        return head.startswith(TOML_STAMP)
    if suffix == ".urdf":
        return "Generated by lbmsk" in head
    if suffix == ".png":
        return "tEXtSoftware\x00lbmsk" in head
    if suffix == ".html":
        return '<meta name="generator" content="lbmsk' in head
    return False


def _sidecar_by_lbmsk(path: Path) -> bool:
    # deferred for start-up: lbmsk.io.tables 108 ms
    from lbmsk.io.tables import sidecar_path

    sidecar = sidecar_path(path)
    return sidecar.is_file() and written_by_lbmsk(sidecar)


def check_replaceable(outputs: Iterable[str | os.PathLike[str]]) -> None:
    """Raise OutputPathError if an existing output file would be replaced but lbmsk did not write
    it (or it is a folder): an earlier lbmsk result is replaced, a user's own file never. A ``.csv``
    output brings its sidecar ``<stem>.json``, checked too."""
    for output in with_sidecars(outputs):
        output = Path(output)
        if output.is_dir():
            raise OutputPathError(f"{output}: is a folder, cannot write an output file there")
        if (output.exists() or output.is_symlink()) and not written_by_lbmsk(output):
            raise OutputPathError(f"{output}: exists and was not written by lbmsk; move it away or choose another output")
