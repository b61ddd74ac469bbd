"""Which trials ``lbmsk plot``'s inputs hold: an ID table (``lbmsk id -o X.sto``), a trial folder
(``lbmsk so -o DIR``: ``activations.*``; a batch trial folder: ``id.*`` and perhaps
``activations.*``) or a batch output folder (one trial folder per sub-folder)."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path

from lbmsk.errors import ArgumentError

TABLE_SUFFIXES = (".sto", ".mot", ".csv")
ID_STEM = "id"  # the ID table of a batch trial folder (lbmsk.batch.trial.ID_STEM)


@dataclasses.dataclass(frozen=True)
class TrialInput:
    name: str
    id_path: Path | None
    so_dir: Path | None


def _first(folder: Path, stem: str, suffixes: Sequence[str]) -> Path | None:
    return next((folder / f"{stem}{s}" for s in suffixes if (folder / f"{stem}{s}").is_file()), None)


def trial_folder(folder: Path, name: str) -> TrialInput | None:
    """The trial a folder holds (``id.*`` and/or ``activations.*``), or None."""
    id_path = _first(folder, ID_STEM, TABLE_SUFFIXES)
    so = folder if _first(folder, "activations", (".sto", ".csv")) is not None else None
    return TrialInput(name, id_path, so) if (id_path or so) else None


def discover(inputs: Sequence[str | os.PathLike[str]]) -> list[TrialInput]:
    """The trials of the inputs, in order; raises ArgumentError naming an input that holds none."""
    trials: list[TrialInput] = []
    for raw in inputs:
        path = Path(raw)
        if path.is_file():
            if path.suffix.lower() not in TABLE_SUFFIXES:
                raise ArgumentError("INPUT", f"{path}: not a table (.sto, .mot or .csv of lbmsk id)")
            trials.append(TrialInput(path.stem, path, None))
        elif path.is_dir():
            own = trial_folder(path, path.name)
            if own is not None:
                trials.append(own)
                continue
            found = [t for sub in sorted(p for p in path.iterdir() if p.is_dir())
                     if (t := trial_folder(sub, sub.name)) is not None]
            if not found:
                raise ArgumentError("INPUT", f"{path}: holds no lbmsk output (activations.sto of lbmsk so, or trial "
                                             "folders with id.sto of lbmsk batch)")
            trials.extend(found)
        else:
            raise ArgumentError("INPUT", f"{path}: no such file or folder")
    names = [t.name for t in trials]
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate is not None:
        raise ArgumentError("INPUT", f"two trials are named '{duplicate}' (give inputs with distinct names)")
    return trials


__all__ = ["TrialInput", "discover", "trial_folder"]
