"""Completion markers: what makes a trial folder complete, and whether ``--resume`` may reuse it.

Every committed trial folder holds ``.complete.json``, written last in the staging folder: the
fingerprint of the inputs and options (:func:`fingerprint`), and the SHA-256 of every output. A
folder is *complete* for a fingerprint (:func:`marker_matches`) when its marker has that
fingerprint and every output it lists is there with the SHA-256 it records. The marker is also
what tells lbmsk's own trial folders from a user's (:func:`read_marker`): batch replaces no folder
without one.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from lbmsk._version import __version__
from lbmsk.batch.manifest import input_files

if TYPE_CHECKING:  # pragma: no cover
    from lbmsk.batch.trial import TrialTask

MARKER_NAME = ".complete.json"
MARKER_VERSION = 1


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for chunk in iter(lambda: stream.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def relative(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path, base)).as_posix()


def fingerprint(task: TrialTask, subject) -> tuple[str, dict]:
    """SHA-256 over everything the outputs depend on: lbmsk version, steps and options, the subject
    and the inputs' bytes (incl. the loads' data file and the source model); and the document hashed."""
    # deferred for start-up: lbmsk.io.external_loads 210 ms, lbmsk.io.storage 183 ms
    from lbmsk.io.external_loads import external_loads_data_file
    from lbmsk.io.storage import file_sha256

    trial = task.trial
    files = list(input_files(trial))
    if trial.loads is not None:
        datafile = external_loads_data_file(trial.loads)
        if datafile is not None and datafile.is_file():
            files.append(("loads_data", datafile))
    if trial.source_model is not None:
        files.append(("source_model", trial.source_model))
    so = "so" in task.steps
    if so:
        files += [(role, path) for role, path in (("weights", trial.weights), ("mtg_params", trial.mtg_params)) if path is not None]
    document = {
        "lbmsk_version": __version__,
        "trial": trial.name,
        "steps": list(task.steps),
        "solver": (trial.solver or task.solver) if so else None,
        "format": task.fmt,
        "subject": subject.to_dict(),
        "options": {"lowpass": trial.lowpass, "time_range": list(trial.time_range) if trial.time_range else None,
                    "profile": trial.profile, "units": trial.units, "missing": trial.missing,
                    "filter_loads": trial.filter_loads, "grf_map": trial.grf_map,
                    "source_hip_offset": list(trial.source_hip_offset) if trial.source_hip_offset else None,
                    **({"cocontraction": trial.cocontraction, "excitation_lowpass": trial.excitation_lowpass,
                        "reserve_weight": trial.reserve_weight} if so else {}),
                    **({"lab_axes": trial.lab_axes} if trial.lab_axes else {}),
                    **({"overrule": list(task.overrule)} if task.overrule else {})},
        "inputs": {role: {"file": relative(path, trial.base_dir), "sha256": file_sha256(path)} for role, path in files},
    }
    digest = hashlib.sha256(json.dumps(document, sort_keys=True).encode()).hexdigest()
    return digest, document


def marker_document(name: str, digest: str, document: dict, outputs: dict[str, str], metrics: dict) -> dict:
    """The marker written into a trial folder (outputs: file name -> SHA-256)."""
    return {"marker_version": MARKER_VERSION, "trial": name, "fingerprint": digest,
            "inputs": document["inputs"], "options": {**document["options"], "steps": document["steps"],
                                                      "solver": document["solver"], "format": document["format"]},
            "subject": document["subject"], "lbmsk_version": document["lbmsk_version"],
            "outputs": outputs, "metrics": metrics}


def read_marker(trial_dir: str | os.PathLike[str]) -> dict | None:
    """The completion marker of a trial folder (a dict with this marker version and an ``outputs``
    table), or None if absent, unreadable or not lbmsk's."""
    try:
        marker = json.loads((Path(trial_dir) / MARKER_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(marker, dict) or marker.get("marker_version") != MARKER_VERSION:
        return None
    outputs = marker.get("outputs")
    if not isinstance(outputs, dict) or not all(isinstance(name, str) and "/" not in name and os.sep not in name
                                                 and name not in ("", ".", "..") for name in outputs):
        return None
    return marker


def marker_matches(trial_dir: str | os.PathLike[str], digest: str, expected_outputs: Sequence[str]) -> dict | None:
    """The marker if the trial folder is complete for fingerprint ``digest``: marker present, same
    fingerprint, and every expected output present with the SHA-256 the marker records."""
    marker = read_marker(trial_dir)
    if marker is None or marker.get("fingerprint") != digest:
        return None
    outputs = marker["outputs"]
    if sorted(outputs) != sorted(expected_outputs):
        return None
    for name, recorded in outputs.items():
        try:
            if sha256(Path(trial_dir) / name) != recorded:
                return None
        except OSError:
            return None
    return marker
