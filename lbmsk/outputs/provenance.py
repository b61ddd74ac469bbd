"""The provenance header every lbmsk output carries: lbmsk version, subject, and each input file's
path and SHA-256, and the SHA-256 of the subject's fields (so that a result names exactly what it
was computed from, and :mod:`lbmsk.io.result_origin` can tell a result of another trial or subject)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lbmsk._version import __version__
from lbmsk.io.result_origin import SUBJECT_KEY, subject_sha256
from lbmsk.io.storage import file_sha256
from lbmsk.model.multibody import Model


def provenance_header(model: Model, inputs: Sequence[tuple[str, str | Path]] = (), **items) -> dict[str, object]:
    """Header items recording how a result was made: lbmsk version, subject, inputs and their SHA-256."""
    header: dict[str, object] = {"lbmsk_version": __version__, "subject": model.subject.describe(),
                                 SUBJECT_KEY: subject_sha256(model.subject)}
    for role, path in inputs:
        header[f"{role}_file"] = str(path)
        header[f"{role}_sha256"] = file_sha256(path)
    # Numbers stay numbers (JSON sidecars and summaries write them as such; .sto headers as text).
    header.update({key: value if isinstance(value, (bool, int, float)) else str(value)
                   for key, value in items.items() if value is not None})
    return header
